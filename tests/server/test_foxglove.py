"""Recordings as Foxglove reads them: the official schemas, every message valid, the frame tree."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import jsonschema
import jsonschema_rs
import numpy as np
import pytest
from mcap.reader import make_reader
from scipy.spatial.transform import Rotation

from server.cli.demos import fly_demo
from server.recording import schemas
from server.recording.reader import read_recording
from server.recording.writer import AIRSHIP_FRAME, FRAME_ID, TARGET_FRAME, WORLD_FRAME
from sim.params import AirshipParams
from tests.server.foxglove_official import NAMES, official_schemas, vendored_text

BUNDLED = Path(__file__).resolve().parents[2] / "recordings"
#: a recording written by airship-studio 0.1.0 (hand-written foxglove schemas, no /tf)
OLD = Path(__file__).resolve().parent / "data" / "v0.1.0-demo-waypoint-psip45.mcap"


@pytest.fixture(scope="module")
def official(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    return official_schemas(tmp_path_factory.mktemp("npm"))


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("fresh")
    # the synthetic pilot's +45° turn (roll and pitch move too), another seed than the bundled
    return Path(fly_demo("waypoint-psi+45", folder, seed=7)["path"])


def test_vendored_schemas_are_the_npm_package_s_unedited(official) -> None:
    for name in NAMES:
        text = (schemas.FOXGLOVE_DIR / f"{name}.json").read_text("utf-8")
        assert text == vendored_text(official[name]), name  # key order included
    used = {name: schema for name, schema in schemas.TOPICS.values()}
    assert used["foxglove.PoseInFrame"] == official["PoseInFrame"]
    assert used["foxglove.SceneUpdate"] == official["SceneUpdate"]
    assert used["foxglove.FrameTransforms"] == official["FrameTransforms"]
    assert schemas.TOPICS["/tf"][0] == "foxglove.FrameTransforms"


def _foxglove_messages(
    path: Path, in_time_order: bool = True
) -> tuple[dict[str, Any], list[tuple[str, str, Any]]]:
    """(schema name → embedded schema, [(topic, schema name, message)]) of foxglove.* topics,
    by log time, or as stored if not ``in_time_order`` (no sorting: a check of each message)."""
    embedded: dict[str, Any] = {}
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=in_time_order):
            if schema is None or not schema.name.startswith("foxglove."):
                continue
            embedded.setdefault(schema.name, json.loads(schema.data))
            out.append((channel.topic, schema.name, json.loads(message.data)))
    return embedded, out


def test_every_foxglove_message_of_every_recording_is_valid(official, fresh: Path) -> None:
    """Every message of the 24 bundled recordings and a fresh one, against the official
    schemas with two Draft 2020-12 validators: jsonschema-rs (schemathesis's validator, in
    Rust) on every file, and the Python reference implementation, jsonschema, on the
    fresh recording's messages (the writer as it is now), where it is fast enough."""
    reference = {f"foxglove.{n}": jsonschema.Draft202012Validator(official[n]) for n in NAMES}
    for v in reference.values():
        v.check_schema(v.schema)
    validators = {
        name: jsonschema_rs.Draft202012Validator(v.schema) for name, v in reference.items()
    }
    files = sorted(BUNDLED.glob("demo-*.mcap")) + [fresh]
    assert len(files) == 25
    invalid, checked = [], 0
    for path in files:
        embedded, messages = _foxglove_messages(path, in_time_order=False)
        assert embedded == {name: v.schema for name, v in reference.items()}, path.name
        topics = {topic for topic, _, _ in messages}
        assert topics == {"/airship/pose", "/target/pose", "/scene", "/tf"}, path.name
        for topic, name, msg in messages:
            checked += 1
            for error in validators[name].iter_errors(msg):
                invalid.append(f"{path.name} {topic}: {error.message}")
            if path == fresh:
                for ref_error in reference[name].iter_errors(msg):
                    invalid.append(f"{path.name} {topic} (jsonschema): {ref_error.message}")
    assert invalid == [] and checked > 24 * 1000
    # both validators can fail: the 0.1.0 scene (entities without the required arrays) fails
    _, old = _foxglove_messages(OLD)
    scene = next(msg for topic, _, msg in old if topic == "/scene")
    assert not validators["foxglove.SceneUpdate"].is_valid(scene)
    assert not reference["foxglove.SceneUpdate"].is_valid(scene)
    # and a timestamp one nanosecond past its second fails (nsec ≤ 999 999 999), in both
    tf = json.loads(json.dumps(next(msg for topic, _, msg in messages if topic == "/tf")))
    tf["transforms"][0]["timestamp"]["nsec"] = 10**9
    assert not validators["foxglove.FrameTransforms"].is_valid(tf)
    assert not reference["foxglove.FrameTransforms"].is_valid(tf)


def _tree(tf: dict[str, Any]) -> dict[str, tuple[str, Rotation, np.ndarray]]:
    """child → (parent, R, t) of a FrameTransforms message: p_parent = R p_child + t."""
    out = {}
    for tr in tf["transforms"]:
        q, t = tr["rotation"], tr["translation"]
        rot = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]])  # scipy: (x, y, z, w)
        out[tr["child_frame_id"]] = (tr["parent_frame_id"], rot, np.array([t["x"], t["y"], t["z"]]))
    return out


def _to_world(
    tree: dict[str, tuple[str, Rotation, np.ndarray]], frame: str, p: np.ndarray
) -> np.ndarray:
    while frame != WORLD_FRAME:
        parent, rot, t = tree[frame]
        p, frame = rot.apply(p) + t, parent
    return p


def test_ned_hangs_from_the_z_up_world_and_the_start_pose_is_5_m_up(fresh: Path) -> None:
    _, messages = _foxglove_messages(fresh)
    first = _tree(next(msg for topic, _, msg in messages if topic == "/tf"))
    assert first[FRAME_ID][0] == WORLD_FRAME
    assert first[AIRSHIP_FRAME][0] == first[TARGET_FRAME][0] == FRAME_ID
    # closed form: world = (x, -y, -z) of NED (x north, y west, z up; DESIGN.md §2)
    for ned, world in (((0, 0, -5), (0, 0, 5)), ((3, 2, -5), (3, -2, 5)), ((1, -4, 2), (1, 4, -2))):
        np.testing.assert_allclose(_to_world(first, FRAME_ID, np.array(ned, float)), world,
                                   atol=1e-12)  # fmt: skip
    # the first sample (t = 10 ms, from rest at the start pose (0, 0, -5), DESIGN.md §2):
    # the nose 5 m above the floor; with the start trim theta (nose up) the hull's centre,
    # L/2 behind the nose, is L/2 sin(theta) lower: (-L/2 cos(theta), 0, 5 - L/2 sin(theta))
    from sim import Airship

    theta = Airship().reset().theta
    half = AirshipParams().length_m / 2
    np.testing.assert_allclose(_to_world(first, AIRSHIP_FRAME, np.zeros(3)), [0, 0, 5],
                               atol=1e-3)  # fmt: skip
    np.testing.assert_allclose(_to_world(first, AIRSHIP_FRAME, np.array([-half, 0, 0])),
                               [-half * math.cos(theta), 0, 5 - half * math.sin(theta)],
                               atol=1e-3)  # fmt: skip


def test_body_frame_follows_the_recorded_state_through_the_turn(fresh: Path) -> None:
    """Every /tf message maps a body point like the closed form C (R(ψ,θ,φ) p + x_ned),
    C = diag(1, -1, -1), R the 3-2-1 rotation (Eq. 5.13, scipy 'ZYX'), at its state sample."""
    rec = read_recording(fresh)
    _, messages = _foxglove_messages(fresh)
    tfs = [msg for topic, _, msg in messages if topic == "/tf"]
    start_ns = int(rec.meta["start_ns"])
    by_t = {round(float(s[0]), 4): s for s in rec.state}
    c = np.diag([1.0, -1.0, -1.0])
    p_body = np.array([2.0, 0.5, -0.3])
    matched = 0
    for tf in tfs:
        stamp = tf["transforms"][0]["timestamp"]
        t = round((stamp["sec"] * 10**9 + stamp["nsec"] - start_ns) / 1e9, 4)
        s = by_t.get(t)
        if s is None:  # poses at 33 Hz, state at 50 Hz: every other pose has a state sample
            continue
        x, y, z, phi, theta, psi = s[1:7]
        rot = Rotation.from_euler("ZYX", [psi, theta, phi])
        expected = c @ (rot.apply(p_body) + [x, y, z])
        np.testing.assert_allclose(_to_world(_tree(tf), AIRSHIP_FRAME, p_body), expected,
                                   atol=1e-6)  # fmt: skip
        matched += 1
    assert matched > 100
    assert max(abs(s[6]) for s in rec.state) > math.radians(5)  # it did turn


def test_scene_shapes_are_locked_to_the_moving_frames(fresh: Path) -> None:
    from sim.tasks import BOX_SIZE_M

    _, messages = _foxglove_messages(fresh)
    scene = next(msg for topic, _, msg in messages if topic == "/scene")
    entities = {e["id"]: e for e in scene["entities"]}
    hull, box = entities["airship"], entities["target"]
    assert (hull["frame_id"], hull["frame_locked"]) == (AIRSHIP_FRAME, True)
    assert (box["frame_id"], box["frame_locked"]) == (TARGET_FRAME, True)
    assert entities["hangar"]["frame_id"] == WORLD_FRAME
    length = AirshipParams().length_m
    sphere = hull["spheres"][0]
    assert sphere["pose"]["position"] == {"x": -length / 2, "y": 0.0, "z": 0.0}
    assert sphere["size"]["x"] == length
    assert [box["cubes"][0]["size"][k] for k in "xyz"] == list(map(float, BOX_SIZE_M))


def test_a_0_1_0_recording_still_reads(official) -> None:
    rec = read_recording(OLD)
    assert rec.library == "airship-studio 0.1.0"
    assert "/tf" not in rec.channels and rec.channels["/scene"].count > 0
    assert rec.duration_s > 10 and rec.undiscounted_return < 0
