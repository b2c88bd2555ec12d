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
    While another input flies (and the sliders do not watch for a takeover),
    :meth:`show` makes the panel show the sticks that input applies, locked, so
    it never shows stale values; after it, the panel shows the sliders' own sticks.
    """

    name = "sliders"

    def __init__(
        self, server: viser.ViserServer | None = None, params: AirshipParams | None = None
    ) -> None:
        super().__init__(params)
        self._sliders: list[Any] = []
        self._note: Any = None
        self._shown: tuple[str | None, tuple[int, ...]] | None = None  # (flown by, sticks)
        if server is not None:
            self.attach(server)

    def attach(self, server: viser.ViserServer) -> None:
        """Add the sliders to the viser GUI panel."""
        with server.gui.add_folder("Sticks (µs)"):
            self._note = server.gui.add_markdown(_FREE_NOTE)
            for label, value in zip(
                ("main (throttle)", "tilt (elevator)", "tail (rudder)"),
                NEUTRAL_STICKS_US,
                strict=True,
            ):
                slider = server.gui.add_slider(
                    label, min=STICK_MIN_US, max=STICK_MAX_US, step=10, initial_value=value
                )
                slider.on_update(self._from_gui)
                self._sliders.append(slider)
            centre = server.gui.add_button("neutral sticks")
            centre.on_click(lambda _event: self.set_sticks(*NEUTRAL_STICKS_US))

    def _from_gui(self, event: Any) -> None:
        if event.client is None or (self._shown is not None and self._shown[0] is not None):
            return  # the studio moved the slider (set_sticks, show), or the panel is locked
        values = [int(round(float(s.value))) for s in self._sliders]
        values = [min(max(v, STICK_MIN_US), STICK_MAX_US) for v in values]
        super().set_sticks(values[0], values[1], values[2])

    def set_sticks(self, main_us: int, tilt_us: int, tail_us: int) -> None:
        """Set the sticks and move the GUI sliders to match."""
        super().set_sticks(main_us, tilt_us, tail_us)
        for slider, value in zip(self._sliders, (main_us, tilt_us, tail_us), strict=False):
            if int(slider.value) != value:
                slider.value = value

    def show(self, flown_by: str | None, applied: tuple[int, ...] | None) -> None:
        """The panel while ``flown_by`` (another input) flies: locked, showing the sticks
        it ``applied``; ``flown_by`` None: free, showing the sliders' own sticks."""
        values = self.sticks() if flown_by is None or applied is None else tuple(applied)
        shown = (flown_by, tuple(values))
        if shown == self._shown or not self._sliders:
            return
        self._shown = shown
        for slider, value in zip(self._sliders, values, strict=False):
            slider.disabled = flown_by is not None
            if int(slider.value) != value:
                slider.value = value
        if self._note is not None:
            self._note.content = (
                _FREE_NOTE
                if flown_by is None
                else (f"**{flown_by}** flies: these are its sticks (locked)")
            )


#: the note above the sliders while they are free
_FREE_NOTE = "fly with these when the dashboard's input is *sliders*"
