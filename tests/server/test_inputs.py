"""Input sources, the serial protocol parser, calibration and the failsafe (server/live/inputs/)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from server.live.clock import FakeClock
from server.live.inputs.api import ApiSource
from server.live.inputs.base import check_sticks
from server.live.inputs.calibration import Calibration, CalibrationCapture, ChannelCalibration
from server.live.inputs.serial_rc import FAILSAFE_S, SerialRCSource, parse_frame
from sim import sticks_to_command

#: the default channel map without deadband: sticks = raw channels
EXACT = Calibration(
    {k: ChannelCalibration(c, deadband_us=0) for k, c in (("main", 3), ("tilt", 2), ("tail", 4))}
)

# -- DESIGN.md §3 line format -----------------------------------------------------------


@pytest.mark.parametrize(
    "line,expected",
    [
        (b"1500,1500,1000,1500", (1500, 1500, 1000, 1500)),
        (b"1500,1500,1000,1500\r", (1500, 1500, 1000, 1500)),  # \r before \n ignored
        (b"1500 1500\t1000, 1500", (1500, 1500, 1000, 1500)),  # spaces, tabs, commas
        (b"800,2200,1000,1500,1234,999", (800, 2200, 1000, 1500, 1234, 999)),  # extra channels ok
    ],
)
def test_valid_frames(line: bytes, expected: tuple[int, ...]) -> None:
    assert parse_frame(line, required=4) == expected


@pytest.mark.parametrize(
    "line",
    [
        b"",
        b"\r",
        b"hello",
        b"1500,1500,1000",  # too few for channel 4
        b"1500,1500,1000,799",
        b"1500,1500,1000,2201",  # out of 800-2200 us
        b"1500,15x0,1000,1500",
        b"1500,,1000,1500,",
        b"1500.5,1500,1000,1500",
    ],
)
def test_malformed_frames(line: bytes) -> None:
    assert parse_frame(line, required=4) is None


# -- calibration -------------------------------------------------------------------------


def test_default_map_is_mode_2() -> None:
    """ch3 throttle -> main, ch2 elevator -> tilt, ch4 rudder -> tail (DESIGN.md §3)."""
    cal = Calibration()
    assert cal.required_channels == 4
    # default 10 us deadband: main 1000 + 1000 (1800-1010)/990, tilt 1500 + 500 (1600-1510)/490
    assert cal.apply((1111, 1600, 1800, 1400)) == (1798, 1592, 1408)
    assert EXACT.apply((1111, 1600, 1800, 1400)) == (1800, 1600, 1400)  # identity


def test_calibration_piecewise_linear_deadband_reverse() -> None:
    c = ChannelCalibration(channel=1, min_us=1100, centre_us=1520, max_us=1940, deadband_us=20)
    assert c.apply(1520 + 20, throttle=False) == 1500  # inside the deadband
    assert c.apply(1940, throttle=False) == 2000  # max -> 2000
    assert c.apply(1100, throttle=False) == 1000  # min -> 1000
    # (x - c - db) / (hi - c - db) of the upper half
    assert c.apply(1540 + 200, throttle=False) == 1500 + round(500 * 200 / 400)
    assert c.apply(2100, throttle=False) == 2000  # beyond max: clipped
    t = ChannelCalibration(channel=3, min_us=1100, centre_us=1500, max_us=1900, deadband_us=20)
    assert t.apply(1115, throttle=True) == 1000  # low-end deadband: no thrust
    assert t.apply(1500, throttle=True) == 1000 + round(1000 * 380 / 780)
    rev = ChannelCalibration(channel=2, deadband_us=0, reverse=True)
    assert rev.apply(1800, throttle=False) == 1200  # mirrored about 1500


def test_calibration_json_roundtrip_and_atomic_save(tmp_path: Path) -> None:
    cal = Calibration(
        {
            "main": ChannelCalibration(1),
            "tilt": ChannelCalibration(2, reverse=True),
            "tail": ChannelCalibration(3, deadband_us=30),
        }
    )
    path = tmp_path / "sub" / "cal.json"
    cal.save(path)
    assert Calibration.load(path) == cal
    assert Calibration.load(tmp_path / "none.json") == Calibration()  # default when missing
    assert [p.name for p in path.parent.iterdir()] == ["cal.json"]  # no temp file left


@pytest.mark.parametrize(
    "data,message",
    [
        ([], "JSON object"),
        ({"main": {"channel": 3}, "tilt": {"channel": 2}}, "exactly the sticks"),
        ({"main": {"channel": 3}, "tilt": {"channel": 3}, "tail": {"channel": 4}}, "same channel"),
        (
            {
                "main": {"channel": 3, "min_us": 1600},
                "tilt": {"channel": 2},
                "tail": {"channel": 4},
            },
            "min < centre < max",
        ),
        ({"main": {"channel": 30}, "tilt": {"channel": 2}, "tail": {"channel": 4}}, "channel must"),
        (
            {"main": {"channel": 3, "colour": 1}, "tilt": {"channel": 2}, "tail": {"channel": 4}},
            "colour",
        ),
    ],
)
def test_bad_calibration_is_named(data: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Calibration.from_json(data)


def test_bad_calibration_file_is_named(tmp_path: Path) -> None:
    path = tmp_path / "cal.json"
    path.write_text(json.dumps({"main": 1}))
    with pytest.raises(ValueError, match="cal.json is invalid"):
        Calibration.load(path)


def test_guided_capture() -> None:
    capture = CalibrationCapture(Calibration())
    with pytest.raises(ValueError, match="no RC frame"):
        capture.capture_centre()
    for frame in [(1500, 1500, 1050, 1500), (1500, 1080, 1950, 1020), (1500, 1960, 1500, 1990)]:
        capture.add(frame)
    capture.add((1500, 1510, 1050, 1490))  # sticks centred, throttle low
    with pytest.raises(ValueError, match="centre not captured"):
        capture.result()
    capture.capture_centre()
    cal = capture.result()
    assert (
        cal.channels["tilt"].min_us,
        cal.channels["tilt"].centre_us,
        cal.channels["tilt"].max_us,
    ) == (1080, 1510, 1960)
    assert (cal.channels["tail"].min_us, cal.channels["tail"].max_us) == (1020, 1990)
    assert cal.channels["main"].centre_us == (1050 + 1950) // 2  # throttle: mid-travel
    short = CalibrationCapture(Calibration())
    short.add((1500, 1500, 1000, 1500))
    short.add((1500, 1600, 1900, 1000))
    short.capture_centre()
    with pytest.raises(ValueError, match="'tilt' \\(channel 2\\) swept only 100"):
        short.result()


# -- sources -----------------------------------------------------------------------------


def test_stick_range_checked_without_change() -> None:
    source = ApiSource()
    source.set_sticks(1700, 1500, 1500)
    for bad, name in [
        ((799, 1500, 1500), "main"),
        ((1500, 2201, 1500), "tilt"),
        ((1500, 1500, 1500.5), "tail"),
    ]:
        with pytest.raises(ValueError, match=name):
            source.set_sticks(*bad)  # type: ignore[arg-type]
    assert source.sticks() == (1700, 1500, 1500)
    assert check_sticks(800, 2200, 1500) == (800, 2200, 1500)


def test_api_source_fresh_once_per_change() -> None:
    source = ApiSource()
    source.connect()
    source.set_sticks(1800, 1600, 1400)
    first = source.read(0.0, None, None)
    second = source.read(0.01, None, None)
    assert first.fresh and not second.fresh
    cmd = sticks_to_command(1800, 1600, 1400)  # the one PWM path (sim)
    assert (first.thrust_main_cmd, first.tilt_cmd, first.thrust_tail_cmd) == (
        cmd.thrust_main,
        cmd.tilt,
        cmd.thrust_tail,
    )
    assert first.pwm == (1800, 1600, 1400) and first.source == "api" and first.link_ok


def test_serial_failsafe_after_half_a_second_exactly() -> None:
    """No valid frame for 0.5 s -> main and tail thrust 0, tilt held (DESIGN.md §3)."""
    clock = FakeClock()
    source = SerialRCSource("/dev/null-test", calibration=EXACT, clock=clock)
    before = source.read(0.0, None, None)
    assert not before.link_ok and before.thrust_main_cmd == 0.0  # no frame yet: failsafe
    assert source.feed_line(b"1500,1700,1900,1600\r")  # ch2 tilt 1700, ch3 main 1900
    live = source.read(0.0, None, None)
    cmd = sticks_to_command(1900, 1700, 1600)
    assert live.link_ok and live.fresh and live.pwm == (1500, 1700, 1900, 1600)
    assert (live.thrust_main_cmd, live.tilt_cmd, live.thrust_tail_cmd) == (
        cmd.thrust_main,
        cmd.tilt,
        cmd.thrust_tail,
    )
    assert not source.feed_line(b"1500,1700,2300,1600")  # out of range: counted, not applied
    assert not source.feed_line(b"garbage")
    assert source.malformed == 2 and source.frames == 1
    clock.advance(FAILSAFE_S)
    assert source.read(0.5, None, None).link_ok  # 0.5 s exactly: still alive
    clock.advance(0.001)
    lost = source.read(0.501, None, None)
    assert not lost.link_ok and not lost.fresh
    assert (lost.thrust_main_cmd, lost.thrust_tail_cmd) == (0.0, 0.0)
    assert lost.tilt_cmd == cmd.tilt  # tilt held
    status = source.link_status()
    assert (status.ok, status.frames, status.malformed) == (False, 1, 2)
    assert status.last_frame_age_s == pytest.approx(0.501, abs=1e-12)
    assert source.feed_line(b"1500,1500,1000,1500")  # the link recovers with the next frame
    assert source.read(0.6, None, None).link_ok


def test_missing_port_is_reported_and_retried(tmp_path: Path) -> None:
    import time

    source = SerialRCSource(str(tmp_path / "ttyNONE"))
    source.connect()
    try:
        deadline = time.monotonic() + 5
        while source.link_status().error is None and time.monotonic() < deadline:
            time.sleep(0.01)
        status = source.link_status()
        assert status.error is not None and "cannot open" in status.error
        assert not status.ok and source.is_connected()  # the reader keeps trying
    finally:
        source.disconnect()
    assert not source.is_connected()


# -- properties (hypothesis) -----------------------------------------------------------


@given(st.binary(max_size=300))
def test_any_bytes_parse_or_are_malformed_never_raise(line: bytes) -> None:
    frame = parse_frame(line, required=4)
    assert frame is None or (len(frame) >= 4 and all(800 <= v <= 2200 for v in frame))


@st.composite
def channels(draw: st.DrawFn) -> ChannelCalibration:
    lo = draw(st.integers(800, 1400))
    centre = draw(st.integers(lo + 1, 1999))
    hi = draw(st.integers(centre + 1, 2200))
    deadband = draw(st.integers(0, min(100, centre - lo - 1, hi - centre - 1)))
    return ChannelCalibration(
        channel=1, min_us=lo, centre_us=centre, max_us=hi, deadband_us=deadband
    )


def test_a_deadband_as_wide_as_the_stick_travel_is_refused() -> None:
    # found by hypothesis: min 800, centre 801, max 802, deadband 2 left no live range
    with pytest.raises(ValueError, match="deadband_us = 2 must be smaller"):
        ChannelCalibration(channel=1, min_us=800, centre_us=801, max_us=802, deadband_us=2)


@given(channels(), st.integers(800, 2200), st.integers(800, 2200), st.booleans())
def test_calibrated_sticks_stay_in_range_monotone_and_reverse_mirrors(
    cal: ChannelCalibration, a: int, b: int, throttle: bool
) -> None:
    lo, hi = sorted((a, b))
    out_lo, out_hi = cal.apply(lo, throttle), cal.apply(hi, throttle)
    assert 1000 <= out_lo <= out_hi <= 2000  # in range, and monotone in the raw width
    mirrored = ChannelCalibration(
        1, cal.min_us, cal.centre_us, cal.max_us, cal.deadband_us, reverse=True
    )
    assert mirrored.apply(lo, throttle) == 3000 - out_lo  # reverse mirrors about 1500 µs
