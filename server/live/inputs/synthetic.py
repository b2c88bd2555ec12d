"""The synthetic pilot as an input source (``sim.SyntheticPilot``, acting at 50 Hz)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from server.live.inputs.base import PilotInput, StickSource

if TYPE_CHECKING:
    from sim import AirshipParams, AirshipState, TargetPose, Task


class SyntheticSource(StickSource):
    """Flies ``task`` with ``sim.SyntheticPilot(task, seed)``; sticks held between acts.

    The pilot acts at ``rate_hz`` (the RC frame rate, 50 Hz, Ch. 5.3.2); the
    same seed gives the same flight bit for bit.
    """

    name = "synthetic"

    def __init__(
        self, task: Task, seed: int = 0, params: AirshipParams | None = None, rate_hz: float = 50.0
    ) -> None:
        from sim import SyntheticPilot

        super().__init__(params)
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self.pilot = SyntheticPilot(task, seed=seed)
        self.period_s = 1.0 / rate_hz
        self._next_act_s = 0.0

    def read(self, now_s: float, state: AirshipState, pose: TargetPose) -> PilotInput:
        if now_s + 1e-9 >= self._next_act_s:
            main_us, tilt_us, tail_us = self.pilot.act(state, pose)
            self.set_sticks(int(main_us), int(tilt_us), int(tail_us))
            self._next_act_s = now_s + self.period_s
        return super().read(now_s, state, pose)
