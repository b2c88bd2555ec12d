"""Shared helpers of the recording tests: a constant-stick pilot and a short flight.

(Named test_* so it lives with the tests it serves; its one test checks the helper.)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from server.live.flight import FlightSample, FlightSession
from server.live.inputs.base import InputSource, PilotInput
from server.recording.writer import SessionRecorder
from sim.tasks import make_task
from sim.thrusters import sticks_to_command

META = {"task": {"kind": "waypoint", "x": 7.0}, "pilot": "tester", "source": "pilot"}
STICKS_US = (1650, 1560, 1540)  # main, tilt, tail: some thrust, tilted, a little yaw


class ConstantSticks(InputSource):
    """A pilot holding the sticks still; a fresh frame every other 100 Hz step (50 Hz)."""

    name = "synthetic"

    def __init__(self, sticks: tuple[int, int, int] = STICKS_US) -> None:
        self.sticks = sticks
        self.cmd = sticks_to_command(*sticks)
        self.n = 0

    def connect(self) -> None:
        pass

    def disconnect(self) -> None:
        pass

    def is_connected(self) -> bool:
        return True

    def read(self, now_s: float, state: Any, pose: Any) -> PilotInput:
        self.n += 1
        return PilotInput(
            t=now_s, source=self.name, pwm=self.sticks, thrust_main_cmd=self.cmd.thrust_main,
            tilt_cmd=self.cmd.tilt, thrust_tail_cmd=self.cmd.thrust_tail, link_ok=True,
            fresh=self.n % 2 == 1,
        )  # fmt: skip


def fly(
    folder: Path,
    recording_id: str,
    seconds: float = 3.0,
    task_id: str = "waypoint-x+7.0",
    **recorder_kwargs: Any,
) -> tuple[dict[str, Any], list[FlightSample], SessionRecorder]:
    """Fly ``seconds`` of sim time headless into a recording; (summary, samples, recorder)."""
    task = make_task(task_id)
    meta = dict(META, task=task.spec)
    rec = SessionRecorder.start(folder, recording_id, meta, **recorder_kwargs)
    session = FlightSession(task, ConstantSticks(), rec)
    samples = [session.step() for _ in range(round(seconds / session.dt))]
    return rec.finish(), samples, rec


def test_fly_helper_moves_the_airship(tmp_path: Path) -> None:
    summary, samples, _ = fly(tmp_path, "helper", seconds=1.0)
    assert len(samples) == 100  # 1 s at dt = 0.01 s
    assert samples[-1].state.thrust_main > 0.0  # the held throttle produces thrust
    assert summary["error"] is None and Path(summary["path"]).is_file()
