"""Sticks from programs and from the dashboard's Gamepad API (``PUT /api/flight/sticks``)."""

from __future__ import annotations

from server.live.inputs.base import StickSource


class ApiSource(StickSource):
    """Stick values pushed over HTTP (input ``api``, DESIGN.md §5).

    The dashboard's gamepad mode (a gamepad, or an RC transmitter in
    USB-joystick mode, read by the browser's Gamepad API) uses it too.
    """

    name = "api"
