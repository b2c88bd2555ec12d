"""Input sources of the flight loop: one interface (base.InputSource), any pilot
(DESIGN.md §3; ARCHITECTURE.md "inputs → flight loop")."""

from server.live.inputs.base import InputSource, LinkStatus, PilotInput

__all__ = ["InputSource", "LinkStatus", "PilotInput"]
