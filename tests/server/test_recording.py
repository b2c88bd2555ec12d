"""SessionRecorder and read_recording: channels, rates, schemas, log_time, errors."""

from __future__ import annotations

import dataclasses
import errno
import json
import math
import threading
import time
from pathlib import Path
from typing import IO

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Message
from mcap.writer import Writer
from scipy.spatial.transform import Rotation

import server
from server.live.flight import FlightSession
from server.recording import schemas
from server.recording.reader import (
    RecordingError,
    cumulative_return,
    flight_return,
    iter_records,
    read_recording,
)
from server.recording.writer import (
    DECIMALS,
    SessionRecorder,
    summary_metadata,
)
from sim.flight_data import euler_to_quaternion, quaternion_yaw
from sim.tasks import make_task, reward
from tests.server.test_recording_util import META, ConstantSticks, fly

START_NS = 1_700_000_000_000_000_000


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("rec")
    summary, samples, _ = fly(folder, "flight-1", seconds=3.0, start_ns=START_NS)
    return folder, summary, samples


def _messages(path: Path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        summary = reader.get_summary()
        msgs = [(c.topic, s.name, m) for s, c, m in reader.iter_messages(log_time_order=False)]
    return header, meta, summary, msgs


def test_every_channel_at_its_rate_with_log_time_never_decreasing(flown) -> None:
    folder, summary, samples = flown
    header, meta, mcap_summary, msgs = _messages(folder / "flight-1.mcap")
    assert header.library == f"airship-studio {server.__version__}"  # DESIGN.md §4 library
    assert not (folder / "flight-1.mcap.part").exists()
    times = [m.log_time for _, _, m in msgs]
    assert times == sorted(times)  # file order: log_time never decreases
    by_topic: dict[str, list[int]] = {}
    for topic, schema, m in msgs:
        assert schema == schemas.TOPICS[topic][0]
        by_topic.setdefault(topic, []).append(m.log_time)
    # 3 s of flight: minimum rates of DESIGN.md §4 (state, input ≥ 50 Hz; poses and their
    # /tf ≥ 30 Hz); /scene rides on the 33 Hz pose ticks at 1 Hz, so its gaps may reach 1.03 s
    minimum = {"/airship/state": 50, "/pilot/input": 50, "/airship/pose": 30,
               "/target/pose": 30, "/tf": 30, "/scene": 0.95}  # fmt: skip
    for topic, rate in minimum.items():
        ns = np.array(by_topic[topic], dtype=np.int64)
        assert (len(ns) - 1) / ((ns[-1] - ns[0]) / 1e9) >= rate - 1e-6, topic
        assert np.max(np.diff(ns)) / 1e9 <= 1.0 / rate + 1e-6, topic  # no gaps either
    # log_time = session start + sim time (integer ns)
    state_msgs = [json.loads(m.data) for topic, _, m in msgs if topic == "/airship/state"]
    for (_, _, m), s in zip([x for x in msgs if x[0] == "/airship/state"], state_msgs, strict=True):
        assert m.log_time == START_NS + round(s["t"] * 1e9)
    assert state_msgs[0]["t"] == pytest.approx(samples[0].t)
    session = meta[schemas.SESSION_METADATA]
    assert json.loads(session["task"]) == {"kind": "waypoint", "x": 7.0}
    assert session["pilot"] == "tester" and session["source"] == "pilot"
    assert session["started_at"] == "2023-11-14T22:13:20+00:00"  # START_NS in ISO 8601
    assert mcap_summary is not None and mcap_summary.statistics.message_count == len(msgs)


def test_messages_valid_against_their_schemas_and_foxglove_layout(flown) -> None:
    folder, _, _ = flown
    _, _, _, msgs = _messages(folder / "flight-1.mcap")
    # as jsonschema.validate does, but each schema checked against its metaschema once,
    # not once a message
    validators = {}
    for topic, (_, schema) in schemas.TOPICS.items():
        cls = jsonschema.validators.validator_for(schema)
        cls.check_schema(schema)
        validators[topic] = cls(schema)
    for topic, _, m in msgs:
        validators[topic].validate(json.loads(m.data))
    pose = json.loads(next(m for t, _, m in msgs if t == "/airship/pose").data)
    # Foxglove's PoseInFrame layout (docs.foxglove.dev message schemas)
    assert set(pose) == {"timestamp", "frame_id", "pose"}
    assert set(pose["timestamp"]) == {"sec", "nsec"} and pose["frame_id"] == "ned"
    assert set(pose["pose"]["position"]) == {"x", "y", "z"}
    assert set(pose["pose"]["orientation"]) == {"x", "y", "z", "w"}
    q = pose["pose"]["orientation"]
    assert math.isclose(sum(v * v for v in q.values()), 1.0, abs_tol=1e-7)  # 8-decimal rounding
    # a bad pose (a string for x) is refused by the schema: the check can fail
    pose["pose"]["position"]["x"] = "north"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(pose, schemas.POSE_IN_FRAME)


def test_read_recording_arrays_match_the_flight(flown) -> None:
    folder, summary, samples = flown
    rec = read_recording(folder / "flight-1.mcap")
    # 100 Hz physics, 50 Hz state: t = 0.01 (first), then t = 0.02, 0.04, ... (every 20 ms)
    written = [samples[0], *samples[1::2]]
    assert rec.state.shape == (len(written), 16)
    expected = np.array([s.state.as_array() for s in written])
    half_ulp = 0.5 * 10.0**-DECIMALS + 1e-12  # values are recorded rounded to DECIMALS
    np.testing.assert_allclose(rec.state, expected, rtol=0, atol=half_ulp)
    np.testing.assert_allclose(rec.t, [s.t for s in written], rtol=0, atol=half_ulp)
    assert rec.cmd.shape[1] == 3 and rec.pwm[0] == (1650, 1560, 1540) and rec.link_ok.all()
    np.testing.assert_allclose(rec.target[-1], [7.0, 0.0, -5.0, 0.0], atol=1e-12)
    assert rec.task == {"kind": "waypoint", "x": 7.0} and rec.meta["recovered"] is False
    # the return: Σ sim.reward · dt over the state samples, from the flight's own errors
    rewards = [reward(s.error, s.state) for s in written]
    pairs = zip(rewards[:-1], written[:-1], written[1:], strict=True)
    independent = sum(r * (b.t - a.t) for r, a, b in pairs)
    assert rec.undiscounted_return == pytest.approx(independent, rel=1e-4)  # the rounding
    assert summary["return"] == rec.undiscounted_return  # the recorder's own summary agrees
    assert rec.duration_s == pytest.approx(summary["duration_s"]) == pytest.approx(2.99)


def test_flight_return_closed_form() -> None:
    # constant reward rate -2 /s over 0..3 s → -6 (rectangle rule is exact for a constant)
    assert flight_return([0.0, 1.0, 2.0, 3.0], [-2.0] * 4) == pytest.approx(-6.0)
    with pytest.raises(ValueError, match="shape"):
        flight_return([0.0, 1.0], [1.0])
    # cumulative, by hand: rates -2, -1, -4 over 1, 0.5, 1 s → 0, -2, -2.5, -6.5
    t, r = np.array([0.0, 1.0, 1.5, 2.5]), np.array([-2.0, -1.0, -4.0, -9.0])
    np.testing.assert_allclose(cumulative_return(t, r), [0.0, -2.0, -2.5, -6.5], atol=1e-12)
    assert cumulative_return(t, r)[-1] == pytest.approx(flight_return(t, r), abs=1e-12)


def test_quaternion_matches_scipy_and_yaw_inverts() -> None:
    rng = np.random.default_rng(3)
    for phi, theta, psi in rng.uniform([-1, -1.2, -3.1], [1, 1.2, 3.1], size=(50, 3)):
        ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat()  # x, y, z, w; Eq. 5.13
        q = np.array(euler_to_quaternion(phi, theta, psi))
        assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-12
        assert quaternion_yaw(*euler_to_quaternion(0.0, 0.0, psi)) == pytest.approx(psi, abs=1e-12)


def test_chunks_are_closed_every_half_second(flown) -> None:
    folder, _, _ = flown
    _, _, summary, _ = _messages(folder / "flight-1.mcap")
    spans = [(c.message_end_time - c.message_start_time) / 1e9 for c in summary.chunk_indexes]
    assert len(spans) >= 6  # 3 s of flight
    assert max(spans) <= 0.5 + 1e-9


class _FullDisk:
    """A file that accepts ``capacity`` bytes, then fails like a full disk."""

    def __init__(self, path: Path, capacity: int) -> None:
        self._f = open(path, "wb")  # noqa: SIM115
        self.capacity = capacity

    def write(self, b) -> int:  # type: ignore[override]
        if self._f.tell() + len(b) > self.capacity:
            raise OSError(errno.ENOSPC, "No space left on device")
        return self._f.write(b)

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        self._f.flush()

    def fileno(self) -> int:
        return self._f.fileno()

    def close(self) -> None:
        self._f.close()


def test_full_disk_stops_the_recording_not_the_flight(tmp_path: Path) -> None:
    def opener(path: Path) -> IO[bytes]:
        return _FullDisk(path, capacity=20_000)  # type: ignore[return-value]

    summary, samples, rec = fly(tmp_path, "full", seconds=4.0, opener=opener)
    assert len(samples) == 400  # the flight went on to the end
    assert rec.error is not None and "No space left on device" in rec.error
    assert summary["error"] == rec.error and summary["path"].endswith("full.mcap.part")
    assert not (tmp_path / "full.mcap").exists()


def test_unwritable_folder_sets_error_at_start(tmp_path: Path) -> None:
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("x")
    summary, samples, rec = fly(not_a_folder, "nowhere", seconds=0.5)
    assert len(samples) == 50
    assert rec.error is not None and "cannot write" in rec.error and "nowhere" in rec.error
    assert summary["error"] == rec.error


def test_bad_start_arguments_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="invalid recording id"):
        SessionRecorder.start(tmp_path, "../escape", META)
    with pytest.raises(ValueError, match="lacks pilot"):
        SessionRecorder.start(tmp_path, "ok", {"task": {}, "source": "pilot"})
    with pytest.raises(ValueError, match="source must be"):
        SessionRecorder.start(tmp_path, "ok", dict(META, source="robot"))
    assert list(tmp_path.iterdir()) == []


def _foreign_mcap(path: Path, with_session: bool) -> None:
    """Another tool's MCAP: without session metadata on /camera, or with it on /airship/state."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("other.Thing", "jsonschema", b"{}")
        cid = w.register_channel("/airship/state" if with_session else "/camera", "json", sid)
        if with_session:
            session = {"task": "{}", "pilot": "p", "source": "pilot", "started_at": "x",
                       "sim_params": "{}"}  # fmt: skip
            w.add_metadata(schemas.SESSION_METADATA, session)
        w.add_message(cid, 1, b"{}", 1)
        w.finish()


def test_reader_rejects_foreign_and_damaged_files(flown, tmp_path: Path) -> None:
    folder, _, _ = flown
    _foreign_mcap(tmp_path / "a.mcap", with_session=False)
    with pytest.raises(RecordingError, match="no airship_studio.session metadata"):
        read_recording(tmp_path / "a.mcap")
    _foreign_mcap(tmp_path / "b.mcap", with_session=True)
    with pytest.raises(RecordingError, match="expected 'airship_studio.AirshipState'"):
        read_recording(tmp_path / "b.mcap")
    (tmp_path / "c.mcap").write_bytes(b"hello, not an mcap file at all")
    with pytest.raises(RecordingError, match="damaged or not an MCAP"):
        read_recording(tmp_path / "c.mcap")
    data = (folder / "flight-1.mcap").read_bytes()
    for cut in (len(data) // 3, len(data) - 10):
        (tmp_path / "d.mcap").write_bytes(data[:cut])
        with pytest.raises(RecordingError):
            read_recording(tmp_path / "d.mcap")


def test_summary_record_lists_fast_and_must_match_the_messages(flown, tmp_path: Path) -> None:
    from mcap.stream_reader import StreamReader

    from server.recording.reader import read_summary, state_row
    from server.recording.store import describe
    from server.recording.writer import McapOut

    folder, summary, _ = flown
    meta, quick = read_summary(folder / "flight-1.mcap")  # from the index, no message read
    assert float(quick["return"]) == summary["return"] and quick["state_samples"] == "151"
    assert describe(folder, "flight-1")["return"] == summary["return"]
    # the same messages with a summary claiming a better return: refused
    records = list(StreamReader(str(folder / "flight-1.mcap")).records)
    session = next(r for r in records if getattr(r, "name", "") == schemas.SESSION_METADATA)
    topics = {r.id: r.topic for r in records if type(r).__name__ == "Channel"}
    msgs = [r for r in records if type(r).__name__ == "Message"]
    rows = [state_row(m.data) for m in msgs if topics[m.channel_id] == "/airship/state"]
    rows[0][len(schemas.STATE_FIELDS)] += 1.0  # dx of the first sample: another return
    with open(tmp_path / "forged.mcap", "wb") as f:
        out = McapOut(f, dict(session.metadata))
        for m in msgs:
            out.write(topics[m.channel_id], m.log_time, m.data)
        out.finish(summary_metadata(rows))
    with pytest.raises(RecordingError, match="does not match the messages"):
        read_recording(tmp_path / "forged.mcap")


class _StuckDisk(_FullDisk):
    """A file whose writes hang until ``release`` is set (a stalled disk)."""

    def __init__(self, path: Path, release: threading.Event) -> None:
        super().__init__(path, capacity=2**40)
        self.release = release
        self.armed = threading.Event()  # set once the recorder has started
        self.stuck = threading.Event()

    def write(self, b) -> int:  # type: ignore[no-untyped-def]
        if self.armed.is_set():
            self.stuck.set()
            self.release.wait()
        return super().write(b)


def test_add_never_waits_for_the_disk(tmp_path: Path) -> None:
    from server.live.flight import FlightSession
    from sim.tasks import make_task
    from tests.server.test_recording_util import ConstantSticks

    release = threading.Event()
    files: list[_StuckDisk] = []

    def opener(path: Path) -> IO[bytes]:
        files.append(_StuckDisk(path, release))
        return files[-1]  # type: ignore[return-value]

    task = make_task("waypoint-x+7.0")
    rec = SessionRecorder.start(tmp_path, "stuck", dict(META, task=task.spec), opener=opener,
                                fsync_interval_s=60.0)  # fmt: skip
    files[0].armed.set()
    session = FlightSession(task, ConstantSticks(), rec)
    for _ in range(401):  # 4 s of flight while the writer thread is stuck in write()
        session.step()
    assert files[0].stuck.wait(5.0)  # the writer is blocked on the disk ...
    assert not release.is_set()  # ... and every add() returned anyway
    release.set()
    summary = rec.finish()
    assert summary["error"] is None and read_recording(summary["path"]).t[-1] == pytest.approx(4.0)


@settings(deadline=None)  # the first example compiles the encoder
@given(x=st.floats(-1e6, 1e6))
def test_encoded_numbers_are_pythons_rounding(x: float) -> None:
    from server.recording import encode

    buf = np.empty(64, dtype=np.uint8)
    for decimals in (4, 8):
        end = encode._fixed(buf, 0, x, decimals)
        value = json.loads(buf[:end].tobytes().decode())
        scaled = x * 10**decimals
        # Python's round(x, d) (the reference), but where x·10^d lies within its float's
        # error of a tie (the encoder rounds the product, Python the exact decimal)
        assert value == round(x, decimals) or abs(abs(scaled) % 1.0 - 0.5) < 1e-6
        assert value == np.rint(scaled) / 10**decimals  # the float the writer keeps


def test_a_number_the_encoder_cannot_write_stops_the_recording(tmp_path: Path) -> None:
    from server.live.flight import FlightSession
    from sim.tasks import make_task
    from tests.server.test_recording_util import ConstantSticks

    task = make_task("waypoint-x+7.0")
    rec = SessionRecorder.start(tmp_path, "inf", dict(META, task=task.spec))
    session = FlightSession(task, ConstantSticks(), rec)
    sample = session.step()  # recorded by the session
    later = dataclasses.replace(sample.state, t=sample.state.t + 0.02, x=math.inf)
    rec.add(dataclasses.replace(sample, t=later.t, state=later))  # a state message is due
    summary = rec.finish()
    assert summary["error"] is not None and "not finite" in summary["error"]
    assert not (tmp_path / "inf.mcap").exists()  # the .part stays, for recovery


def test_messages_written_one_at_a_time_split_into_chunks_by_size(
    flown, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # recovery writes a whole flight in one pass: chunks are still closed past a size
    from mcap.stream_reader import StreamReader

    from server.recording import writer
    from server.recording.reader import state_row

    folder, summary, _ = flown
    records = list(StreamReader(str(folder / "flight-1.mcap")).records)
    session = next(r for r in records if getattr(r, "name", "") == schemas.SESSION_METADATA)
    topics = {r.id: r.topic for r in records if type(r).__name__ == "Channel"}
    msgs = [r for r in records if type(r).__name__ == "Message"]
    rows = [state_row(m.data) for m in msgs if topics[m.channel_id] == "/airship/state"]
    monkeypatch.setattr(writer, "_CHUNK_BYTES", 20_000)
    with open(tmp_path / "copy.mcap", "wb") as f:
        out = writer.McapOut(f, dict(session.metadata))
        for m in msgs:
            out.write(topics[m.channel_id], m.log_time, m.data)
        out.finish(summary_metadata(rows))
    _, _, mcap_summary, copied = _messages(tmp_path / "copy.mcap")
    assert mcap_summary is not None and len(mcap_summary.chunk_indexes) >= 5
    assert [(t, m.log_time, m.data) for t, _, m in copied] == [
        (topics[m.channel_id], m.log_time, m.data) for m in msgs
    ]
    assert read_recording(tmp_path / "copy.mcap").undiscounted_return == summary["return"]


def test_blocks_reach_the_file_as_their_chunk_closes(tmp_path: Path) -> None:
    # a headless block flight (sim-time chunks): once a block crosses a chunk's end, the
    # closed chunk is on disk while the flight goes on (a crash loses the open chunk only)
    task = make_task("waypoint-x+7.0")
    rec = SessionRecorder.start(tmp_path, "blocks", dict(META, task=task.spec),
                                wall_clock_chunks=False)  # fmt: skip
    session = FlightSession(task, ConstantSticks(), rec)
    pilot = session.source.read(0.0, session.state, session.target)
    for _ in range(3):  # 0.6 s of sim time: the first chunk ends at t = 0.5 s
        session.advance(pilot, 20)
    part = tmp_path / "blocks.mcap.part"
    last = 0
    for _ in range(200):  # the writer thread's turn (a bound on the wait, not on speed)
        try:
            for record in iter_records(part):
                if isinstance(record, Message):
                    last = max(last, record.log_time)
        except RecordingError:
            pass  # the unfinished file ends without a footer: what came before it is read
        if last:
            break
        time.sleep(0.05)
    assert (last - rec.start_ns) / 1e9 == pytest.approx(0.5, abs=1e-9)
    assert rec.finish()["error"] is None
