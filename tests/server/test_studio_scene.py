"""The viser scene (server/live/scene.py) on a real in-process viser server: poses through the
one NED -> scene conversion, the replay seam (extra airships and boxes), the updater."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
import viser

from server.live.clock import FakeClock
from server.live.flight import FlightLoop
from server.live.inputs.api import ApiSource
from server.live.scene import Scene, SceneUpdater
from sim import AirshipState, TargetPose, make_task
from sim.flight_data import STATE_FIELDS
from tests.server.conftest import free_port


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    s = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield s
    s.stop()


def state(**kw: float) -> AirshipState:
    """A state at rest at z = -5 m, but for the fields kw."""
    return AirshipState(**{**dict.fromkeys(STATE_FIELDS, 0.0), "z": -5.0, **kw})


def test_extra_airship_and_box_for_replays(server: viser.ViserServer) -> None:
    scene = Scene(server)
    ship = scene.add_airship("replay/pilot", color=(80, 160, 255), opacity=0.6)
    ship.set_pose(
        state(x=2.0, y=1.0, z=-3.0, psi=math.pi / 2, tilt=math.radians(30), thrust_main=0.3)
    )
    frame = server.scene._handle_from_node_name["/replay/pilot"]
    np.testing.assert_allclose(frame.position, [2.0, -1.0, 3.0])  # NED -> Z-up: (x, -y, -z)
    np.testing.assert_allclose(
        frame.wxyz, [math.cos(math.pi / 4), 0, 0, -math.sin(math.pi / 4)], atol=1e-12
    )  # psi = +90 deg (east) is -90 deg about scene z
    duct = server.scene._handle_from_node_name["/replay/pilot/duct_left"]
    np.testing.assert_allclose(
        duct.wxyz, [math.cos(-math.pi / 12), 0, math.sin(-math.pi / 12), 0], atol=1e-12
    )  # mu = 30 deg: -mu about FLU y
    box = scene.add_target_box("replay/pilot_box")
    box.set_pose(TargetPose(7.0, 0.0, -5.0, 0.0))
    np.testing.assert_allclose(
        server.scene._handle_from_node_name["/replay/pilot_box"].position, [7.0, 0.0, 5.0]
    )
    ship.remove()
    box.remove()
    assert "/replay/pilot" not in server.scene._handle_from_node_name


def test_updater_follows_the_loop_and_hides_live_nodes_in_replay(server: viser.ViserServer) -> None:
    clock = FakeClock()
    loop = FlightLoop(clock=clock)
    scene = Scene(server)
    updater = SceneUpdater(scene, loop.snapshot, loop.link_status, clock=clock)
    source = ApiSource()
    source.connect()
    source.set_sticks(1900, 1530, 1500)  # full-ish throttle, the ducts a little tilted
    loop.start(make_task("waypoint-x+7.0"), source)
    for _ in range(300):
        loop.tick()
        clock.advance(0.01)
        if loop.pacer.ticks % 3 == 0:
            updater.update()
    updater.update()
    sample = loop.snapshot().sample
    assert updater.pushed is sample and sample is not None and sample.state.x > 0.1
    np.testing.assert_allclose(
        scene.airship._frame.position, [sample.state.x, -sample.state.y, -sample.state.z]
    )
    # display frames every 30 ms, a trail point once >= 0.1 s passed: every 4th frame
    # (0.12 s) over 3 s of flight -> 25 points
    assert len(scene._trail_points) == 25
    # the plots: one unit each, angles in degrees (as the HUD): the last row is the sample's
    units = {title: title.rsplit("(", 1)[1].rstrip(")") for title in updater._plots}
    assert sorted(units.values()) == ["N", "m", "m/s", "°", "°", "°/s"]
    updater._update_plots()  # the plots as of the last pushed sample
    tilt = updater._plots["thrust tilt μ (°)"].data
    assert abs(sample.state.tilt) > 0.05  # rad: a tilt whose degrees differ from it
    assert tilt[1][-1] == pytest.approx(math.degrees(sample.state.tilt), abs=1e-9)
    dpsi = updater._plots["heading error Δψ (°)"].data
    assert dpsi[1][-1] == pytest.approx(math.degrees(sample.error.dpsi), abs=1e-9)
    loop.stop()
    loop.begin_replay()
    updater.update()
    assert not scene.airship.visible and not scene.target.visible
    loop.end_replay()
    updater.update()
    assert scene.airship.visible and scene.target.visible
    # the next flight's first sample clears the last flight's plots (before it has two rows)
    assert len(updater._plots["thrust tilt μ (°)"].data[0]) > 1
    loop.start(make_task("waypoint-x+7.0"), source)
    loop.tick()
    updater.update()
    assert all(len(plot.data[0]) == 1 for plot in updater._plots.values())
    loop.stop()


def test_camera_reframes_only_when_the_view_changes_much(server: viser.ViserServer) -> None:
    scene = Scene(server)
    start, box = state(), TargetPose(7.0, 0.0, -5.0, 0.0)
    assert scene.frame_view(start, box, force=True)
    assert not scene.frame_view(state(x=1.0), box)  # midpoint moved 0.5 m: leave the camera
    # the next mission leg: the box 8 m behind the airship -> re-frame
    assert scene.frame_view(state(x=1.0), TargetPose(-7.0, 0.0, -5.0, 0.0))
