"""The hangar geofence in the studio: drawn in the viser scene through the one NED -> scene
conversion, and a live flight that leaves it ends with ``left_hangar_s`` in the loop's
snapshot and the 3D view's readout."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import viser

from server.live.clock import FakeClock
from server.live.flight import FlightLoop
from server.live.inputs.api import ApiSource
from server.live.scene import Scene, hangar_edges, hud_markdown
from sim import make_task
from sim.hangar import HANGAR_HALF_WIDTH_M, HANGAR_HEIGHT_M
from tests.server.conftest import free_port


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    s = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield s
    s.stop()


def test_hangar_walls_are_the_geofence_box_in_the_scene(server: viser.ViserServer) -> None:
    W, H = HANGAR_HALF_WIDTH_M, HANGAR_HEIGHT_M
    edges = hangar_edges()
    assert edges.shape == (12, 2, 3)
    # scene = (x, -y, -z) of NED: the floor z = 0 stays at 0, the ceiling z = -H goes up to +H
    corners = {tuple(p) for p in edges.reshape(-1, 3).tolist()}
    assert corners == {(sx * W, sy * W, z) for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, H)}
    # a box's edges: 4 along each axis, each as long as the box is along it
    along = np.abs(edges[:, 1] - edges[:, 0])
    for axis, length in enumerate((2 * W, 2 * W, H)):
        on_axis = along[:, axis] > 0
        assert on_axis.sum() == 4
        np.testing.assert_allclose(along[on_axis, axis], length)
        np.testing.assert_allclose(np.delete(along[on_axis], axis, axis=1), 0.0)
    Scene(server)
    walls = server.scene._handle_from_node_name["/hangar/walls"]
    np.testing.assert_array_equal(walls.points, edges)


def test_a_flight_through_the_floor_ends_with_left_hangar_s() -> None:
    """Full thrust, ducts fully down: the airship (start z = -5 m NED) sinks through the
    floor z = 0; the flight ends at the first step below it, and the snapshot says when."""
    clock = FakeClock()
    loop = FlightLoop(clock=clock)
    source = ApiSource()
    source.connect()
    source.set_sticks(2000, 1000, 1500)
    loop.start(make_task("waypoint-x+7.0"), source)
    z = []
    while loop.mode == "flying" and len(z) < 12_000:
        loop.tick()
        sample = loop.snapshot().sample
        assert sample is not None
        z.append(sample.state.z)
        clock.advance(0.01)
    snap = loop.snapshot()
    assert snap.mode == "idle" and snap.finished and snap.sample is not None
    assert snap.left_hangar_s == pytest.approx(snap.sample.t, abs=1e-9)
    assert z[-1] > 0.0 and z[-2] <= 0.0  # the first step through the floor ended it
    assert snap.left_hangar_s < make_task("waypoint-x+7.0").duration_s
    assert f"left the hangar at t = {snap.left_hangar_s:.1f} s" in hud_markdown(snap, None)
    # the next flight starts inside: nothing left
    loop.start(make_task("waypoint-x+7.0"), ApiSource())
    loop.tick()
    assert loop.snapshot().left_hangar_s is None
    assert "left the hangar" not in hud_markdown(loop.snapshot(), None)
    loop.stop()
