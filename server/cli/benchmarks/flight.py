"""Bench rows of the live studio: physics-loop jitter and serial-frame → scene latency.

* jitter: how late each 100 Hz physics tick of a real :class:`FlightLoop` thread starts
  (pacer lateness, ms) while a flight runs; baseline: a bare ``sleep_until`` loop at the
  same rate in the same run (the OS timer floor). ratio = baseline / value.
* latency: an RC line written into a pseudo-terminal (the Arduino's place) until the
  scene updater has pushed a pose computed with it to viser (ms); baseline: the same
  line until the serial reader thread has parsed it (transport alone). ratio =
  baseline / value.
"""

from __future__ import annotations

import os
import socket
import time

import numpy as np

from server.cli.benchmarks import BenchRow
from server.live.clock import Clock, Pacer
from server.live.flight import FlightLoop
from server.live.inputs.api import ApiSource
from server.live.inputs.serial_rc import SerialRCSource

AREA = "flight"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ms(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values) * 1e3, q))


def _bare_lateness(seconds: float) -> list[float]:
    clock = Clock()
    pacer = Pacer(clock, 0.01)
    pacer.start()
    end = clock.now() + seconds
    while clock.now() < end:
        pacer.due()
        pacer.wait()
    return list(pacer.lateness)


def _loop_lateness(seconds: float) -> list[float]:
    from sim import make_task

    loop = FlightLoop()
    loop.start_thread()
    source = ApiSource()
    source.set_sticks(1800, 1500, 1500)
    loop.start(make_task("waypoint-x+7.0"), source, pilot="bench")
    time.sleep(seconds)
    loop.stop()
    lateness = list(loop.pacer.lateness)
    loop.shutdown()
    return lateness


def _serial_latency(frames: int) -> tuple[list[float], list[float]]:
    """(write → scene pushed, write → parsed) for ``frames`` RC lines, s."""
    import viser

    from server.live.scene import Scene, SceneUpdater
    from sim import make_task

    master, slave = os.openpty()
    parsed: dict[int, float] = {}

    def on_frame(frame: tuple[int, ...]) -> None:
        parsed.setdefault(frame[2], time.monotonic())

    source = SerialRCSource(os.ttyname(slave), on_frame=on_frame)
    server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
    loop = FlightLoop()
    scene = Scene(server)
    updater = SceneUpdater(scene, loop.snapshot, loop.link_status)
    to_scene: list[float] = []
    to_parse: list[float] = []
    try:
        loop.start_thread()
        updater.start()
        source.connect()
        os.write(master, b"1500,1500,1000,1500\n")
        deadline = time.monotonic() + 5
        while not source.link_ok() and time.monotonic() < deadline:
            time.sleep(0.01)
        loop.start(make_task("waypoint-x+7.0"), source, pilot="bench")
        for k in range(frames):
            main_us = 1100 + (k * 7) % 800  # a new throttle value every frame
            time.sleep(0.02 + 0.013 * (k % 3) / 3)  # ~50 Hz, not phase-locked to the loops
            t0 = time.monotonic()
            os.write(master, f"1500,1500,{main_us},1500\n".encode())
            while time.monotonic() - t0 < 1.0:
                pushed = updater.pushed
                if pushed is not None and pushed.pilot.pwm[2:3] == (main_us,):
                    to_scene.append(updater.pushed_wall_s - t0)
                    to_parse.append(parsed.pop(main_us, t0) - t0)
                    break
                time.sleep(0.0005)
            parsed.clear()
        loop.stop()
    finally:
        updater.stop()
        loop.shutdown()
        source.disconnect()
        server.stop()
        os.close(master)
        os.close(slave)
    return to_scene, to_parse


def rows(quick: bool) -> list[BenchRow]:
    seconds = 2.0 if quick else 6.0
    bare = _bare_lateness(seconds)
    loop = _loop_lateness(seconds)
    out = []
    for q, goal_ms in ((50, 1.0), (99, 5.0)):
        value, base = _ms(loop, q), _ms(bare, q)
        out.append(
            BenchRow(
                area=AREA,
                name=f"physics loop jitter p{q}",
                value=value,
                unit="ms",
                baseline="bare sleep loop",
                baseline_value=base,
                goal=f"< {goal_ms:g} ms",
                met=value < goal_ms,
                note=f"100 Hz tick lateness, {len(loop)} ticks; ratio = baseline/value",
            )
        )
    to_scene, to_parse = _serial_latency(40 if quick else 150)
    for q, goal_ms in ((50, 40.0), (99, 60.0)):
        value, base = _ms(to_scene, q), _ms(to_parse, q)
        out.append(
            BenchRow(
                area=AREA,
                name=f"serial frame -> scene p{q}",
                value=value,
                unit="ms",
                baseline="frame -> parsed",
                baseline_value=base,
                goal=f"< {goal_ms:g} ms",
                met=value < goal_ms,
                note=f"{len(to_scene)} frames; 30 Hz display + 100 Hz physics; ratio = "
                "baseline/value",
            )
        )
    return out
