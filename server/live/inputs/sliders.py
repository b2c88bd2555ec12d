"""On-screen sticks: three viser GUI sliders (µs), one per stick (DESIGN.md §3)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import viser

from server.live.inputs.base import StickSource
from sim.rc import NEUTRAL_STICKS_US, STICK_MAX_US, STICK_MIN_US

if TYPE_CHECKING:
    from sim import AirshipParams


class SliderSource(StickSource):
    """The viser sliders ``main``, ``tilt``, ``tail`` (µs) as an input source.

    Moving a slider (in the viser panel or through :meth:`set_sticks`) is a
    fresh sample; the stick → command mapping is ``sim.sticks_to_command``.
    """

    name = "sliders"

    def __init__(
        self, server: viser.ViserServer | None = None, params: AirshipParams | None = None
    ) -> None:
        super().__init__(params)
        self._sliders: list[Any] = []
        if server is not None:
            self.attach(server)

    def attach(self, server: viser.ViserServer) -> None:
        """Add the sliders to the viser GUI panel."""
        with server.gui.add_folder("Sticks (µs)"):
            server.gui.add_markdown("fly with these when the dashboard's input is *sliders*")
            for label, value in zip(
                ("main (throttle)", "tilt (elevator)", "tail (rudder)"),
                NEUTRAL_STICKS_US,
                strict=True,
            ):
                slider = server.gui.add_slider(
                    label, min=STICK_MIN_US, max=STICK_MAX_US, step=10, initial_value=value
                )
                slider.on_update(lambda _event: self._from_gui())
                self._sliders.append(slider)
            centre = server.gui.add_button("neutral sticks")
            centre.on_click(lambda _event: self.set_sticks(*NEUTRAL_STICKS_US))

    def _from_gui(self) -> None:
        values = [int(round(float(s.value))) for s in self._sliders]
        values = [min(max(v, STICK_MIN_US), STICK_MAX_US) for v in values]
        super().set_sticks(values[0], values[1], values[2])

    def set_sticks(self, main_us: int, tilt_us: int, tail_us: int) -> None:
        """Set the sticks and move the GUI sliders to match."""
        super().set_sticks(main_us, tilt_us, tail_us)
        for slider, value in zip(self._sliders, (main_us, tilt_us, tail_us), strict=False):
            if int(slider.value) != value:
                slider.value = value
