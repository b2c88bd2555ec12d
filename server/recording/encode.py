"""The recorder's messages of a run of physics steps, encoded in one compiled call (numba).

What :class:`server.recording.writer.SessionRecorder` writes for each step
(its module docstring: the channels, their rates, 4-decimal numbers, 8 for
quaternions), as MCAP message records ready for a chunk: JSON text from
templates (:func:`template`) whose marker bytes take the step's numbers, and
the record framing of the MCAP spec (opcode 0x05, u64 length, u16 channel,
u32 sequence 0, u64 log_time, u64 publish_time = log_time, the JSON). A
number x with d decimals is written as the integer k = rint(x·10^d) with the
point put d digits from the right and trailing zeros dropped ("7.0",
"-0.1234"): the JSON value is k / 10^d, which is also the float a reader gets
(the quotient of two exact floats, correctly rounded, is the nearest float to
the decimal). ``nogil``: the writer thread encodes while the flight computes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: marker bytes of a template: a number with 4 decimals, one with 8, an integer, a bool
F4, F8, INT, BOOL = 1, 2, 3, 4
#: message kinds, in the order a step's messages are written
STATE, STATE_LEGS, POSE, TARGET, TF, SCENE, INPUT = range(7)


def template(text: str) -> np.ndarray:
    """A template as the kernel reads it: the JSON text's UTF-8 bytes, the markers
    ``\\x01`` (4 decimals), ``\\x02`` (8), ``\\x03`` (integer), ``\\x04`` (bool) in
    place of the numbers, each taking the message's next value."""
    return np.frombuffer(text.encode(), dtype=np.uint8).copy()


@njit(cache=True, nogil=True)
def _digits(buf: np.ndarray, pos: int, k: int) -> int:
    """The decimal digits of k ≥ 0 at buf[pos:]; the position after them."""
    if k == 0:
        buf[pos] = 48
        return pos + 1
    n = 0
    j = k
    while j > 0:
        j //= 10
        n += 1
    for i in range(n - 1, -1, -1):
        buf[pos + i] = 48 + k % 10
        k //= 10
    return pos + n


@njit(cache=True, nogil=True)
def _fixed(buf: np.ndarray, pos: int, x: float, decimals: int) -> int:
    """x rounded to ``decimals`` decimals as JSON text (see the module docstring)."""
    scale = 10**decimals
    if not abs(x) < 9e10:  # k must fit an int64: no sim value comes near
        raise ValueError("a recorded number is not finite or beyond 9e10")
    k = int(np.rint(x * scale))
    if k < 0:
        buf[pos] = 45  # "-"
        pos += 1
        k = -k
    pos = _digits(buf, pos, k // scale)
    buf[pos] = 46  # "."
    pos += 1
    frac = k % scale
    if frac == 0:
        buf[pos] = 48
        return pos + 1
    width = decimals
    while frac % 10 == 0:
        frac //= 10
        width -= 1
    for i in range(width - 1, -1, -1):
        buf[pos + i] = 48 + frac % 10
        frac //= 10
    return pos + width


@njit(cache=True, nogil=True)
def _fill(buf: np.ndarray, pos: int, tpl: np.ndarray, values: np.ndarray) -> int:
    """The template ``tpl`` with ``values`` in its markers at buf[pos:]; the end."""
    v = 0
    for b in tpl:
        if b == 1:
            pos = _fixed(buf, pos, values[v], 4)
            v += 1
        elif b == 2:
            pos = _fixed(buf, pos, values[v], 8)
            v += 1
        elif b == 3:
            k = int(values[v])
            if k < 0:
                buf[pos] = 45
                pos += 1
                k = -k
            pos = _digits(buf, pos, k)
            v += 1
        elif b == 4:
            if values[v] != 0.0:  # true
                buf[pos], buf[pos + 1], buf[pos + 2], buf[pos + 3] = 116, 114, 117, 101
                pos += 4
            else:  # false
                buf[pos], buf[pos + 1], buf[pos + 2] = 102, 97, 108
                buf[pos + 3], buf[pos + 4] = 115, 101
                pos += 5
            v += 1
        else:
            buf[pos] = b
            pos += 1
    return pos


@njit(cache=True, nogil=True)
def _u(buf: np.ndarray, pos: int, value: int, size: int) -> None:
    """``value`` as a little-endian unsigned integer of ``size`` bytes at buf[pos:]."""
    for i in range(size):
        buf[pos + i] = (value >> (8 * i)) & 0xFF


@njit(cache=True, nogil=True)
def _record(
    buf: np.ndarray,
    pos: int,
    channel: int,
    log_ns: int,
    tpl: np.ndarray,
    values: np.ndarray,
) -> int:
    """One MCAP message record (header and JSON) at buf[pos:]; the end."""
    buf[pos] = 0x05
    body = pos + 9
    _u(buf, body, channel, 2)
    _u(buf, body + 2, 0, 4)
    _u(buf, body + 6, log_ns, 8)
    _u(buf, body + 14, log_ns, 8)
    end = _fill(buf, body + 22, tpl, values)
    _u(buf, pos + 1, end - body, 8)
    return end


@njit(cache=True, nogil=True)
def _quaternion(phi: float, theta: float, psi: float, q: np.ndarray) -> None:
    """``sim.flight_data.euler_to_quaternion`` (3-2-1 Euler angles, rad) into q = (x, y, z, w)."""
    cr, sr = np.cos(0.5 * phi), np.sin(0.5 * phi)
    cp, sp = np.cos(0.5 * theta), np.sin(0.5 * theta)
    cy, sy = np.cos(0.5 * psi), np.sin(0.5 * psi)
    q[0] = sr * cp * cy - cr * sp * sy
    q[1] = cr * sp * cy + sr * cp * sy
    q[2] = cr * cp * sy - sr * sp * cy
    q[3] = cr * cp * cy + sr * sp * sy


@njit(cache=True, nogil=True)
def _wrap(a: float) -> float:
    """``sim.tasks.wrap_angle``: (−π, π] (rad)."""
    w = np.fmod(a + np.pi, 2.0 * np.pi)
    return w + 2.0 * np.pi * (w <= 0.0) - np.pi


@njit(cache=True, nogil=True)
def encode_steps(
    states: np.ndarray,
    errors: np.ndarray,
    legs_to_go: np.ndarray,
    target: np.ndarray,
    pilot: np.ndarray,
    start_ns: int,
    rates: np.ndarray,
    ticks: np.ndarray,
    templates: tuple[np.ndarray, ...],
    channels: np.ndarray,
    buf: np.ndarray,
    msg_channel: np.ndarray,
    msg_ns: np.ndarray,
    msg_offset: np.ndarray,
    rows: np.ndarray,
) -> tuple[int, int, int]:
    """The messages of ``n`` steps into ``buf``.

    states (n, 16), errors (n, 8), legs_to_go (n,): the AirshipState row (t first), the
    TaskError row and the mission's progress term after each step; target (n, 4): the
    box x, y, z, ψ, or (0, 4): the box from the state and error (the error is the box
    less the airship in the heading frame, ``sim.tasks``: (x, y) + R(ψ) (dx, dy),
    z + dz, wrap(ψ + dψ)); pilot (n, k + 5):
    the pwm values (k), the three commands, ``fresh`` and ``link_ok`` (0/1).
    rates: state, pose, scene and the least input rate, Hz; ``ticks`` (in/out): the
    last state, pose and scene periods written and the time of the last input, s.
    templates: by the message kinds of this module; channels: their MCAP channel ids.
    Writes each message's channel, log_time and record offset into ``msg_*`` and each
    written /airship/state row (its 25 numbers as recorded) into ``rows``.
    Returns (bytes, messages, state rows) written.
    """
    n = states.shape[0]
    k = pilot.shape[1] - 5
    box = np.empty(4)
    steps = np.empty(25)
    pos, m, r = 0, 0, 0
    q = np.empty(4)
    tq = np.empty(4)
    values = np.empty(64)
    for i in range(n):
        steps[:16] = states[i]
        steps[16:24] = errors[i]
        steps[24] = legs_to_go[i]
        if target.shape[0]:
            box[:] = target[i]
        else:
            c, s = np.cos(states[i, 6]), np.sin(states[i, 6])
            box[0] = states[i, 1] + c * errors[i, 0] - s * errors[i, 1]
            box[1] = states[i, 2] + s * errors[i, 0] + c * errors[i, 1]
            box[2] = states[i, 3] + errors[i, 2]
            box[3] = _wrap(states[i, 6] + errors[i, 3])
        t = np.rint(steps[0] * 1e4) / 1e4
        log_ns = start_ns + int(np.rint(t * 1e9))
        sec = log_ns // 1_000_000_000
        nsec = log_ns % 1_000_000_000
        ks = np.floor(t * rates[0] + 1e-6)
        state_due = ks > ticks[0]
        if state_due:
            ticks[0] = ks
        kp = np.floor(t * rates[1] + 1e-6)
        pose_due = kp > ticks[1]
        if pose_due:
            ticks[1] = kp
        if state_due:
            legs = steps[24] != 0.0
            for j in range(24):
                values[j] = steps[j]
                rows[r, j] = np.rint(steps[j] * 1e4) / 1e4
            values[24] = steps[24]
            rows[r, 24] = np.rint(steps[24] * 1e4) / 1e4 if legs else 0.0
            r += 1
            kind = STATE_LEGS if legs else STATE
            msg_channel[m], msg_ns[m], msg_offset[m] = channels[kind], log_ns, pos
            pos = _record(buf, pos, channels[kind], log_ns, templates[kind], values)
            m += 1
        if pose_due:
            x = np.rint(steps[1] * 1e4) / 1e4
            y = np.rint(steps[2] * 1e4) / 1e4
            z = np.rint(steps[3] * 1e4) / 1e4
            phi = np.rint(steps[4] * 1e4) / 1e4
            theta = np.rint(steps[5] * 1e4) / 1e4
            psi = np.rint(steps[6] * 1e4) / 1e4
            _quaternion(phi, theta, psi, q)
            _quaternion(0.0, 0.0, box[3], tq)
            values[0], values[1] = sec, nsec
            values[2], values[3], values[4] = x, y, z
            values[5:9] = q
            msg_channel[m], msg_ns[m], msg_offset[m] = channels[POSE], log_ns, pos
            pos = _record(buf, pos, channels[POSE], log_ns, templates[POSE], values)
            m += 1
            values[2:5] = box[:3]
            values[5:9] = tq
            msg_channel[m], msg_ns[m], msg_offset[m] = channels[TARGET], log_ns, pos
            pos = _record(buf, pos, channels[TARGET], log_ns, templates[TARGET], values)
            m += 1
            # /tf: world → ned (constant), ned → airship, ned → target, each with the stamp
            values[2], values[3] = sec, nsec
            values[4], values[5], values[6] = x, y, z
            values[7:11] = q
            values[11], values[12] = sec, nsec
            values[13:16] = box[:3]
            values[16:20] = tq
            msg_channel[m], msg_ns[m], msg_offset[m] = channels[TF], log_ns, pos
            pos = _record(buf, pos, channels[TF], log_ns, templates[TF], values)
            m += 1
            kc = np.floor(t * rates[2] + 1e-6)
            if kc > ticks[2]:
                ticks[2] = kc
                for j in range(0, 6, 2):
                    values[j], values[j + 1] = sec, nsec
                msg_channel[m], msg_ns[m], msg_offset[m] = channels[SCENE], log_ns, pos
                pos = _record(buf, pos, channels[SCENE], log_ns, templates[SCENE], values)
                m += 1
        if pilot[i, k + 3] != 0.0 or t - ticks[3] >= 1.0 / rates[3] - 1e-6:
            ticks[3] = t
            values[0] = t
            values[1 : k + 1] = pilot[i, :k]
            values[k + 1 : k + 4] = pilot[i, k : k + 3]
            values[k + 4] = pilot[i, k + 4]
            msg_channel[m], msg_ns[m], msg_offset[m] = channels[INPUT], log_ns, pos
            pos = _record(buf, pos, channels[INPUT], log_ns, templates[INPUT], values)
            m += 1
    return pos, m, r


@njit(cache=True, nogil=True)
def message_indexes(
    channel: np.ndarray, log_ns: np.ndarray, offset: np.ndarray, base: int, out: np.ndarray
) -> tuple[int, np.ndarray]:
    """A chunk's MCAP message index records (opcode 0x07, u64 length, u16 channel, u32
    byte length, then (u64 log_time, u64 offset) per message, in file order) into
    ``out``, one per channel in ascending id; ``base`` is the file offset of ``out``.
    Returns (bytes written, each channel id's record offset in the file or −1)."""
    top = 0
    for c in channel:
        top = max(top, c)
    where = np.full(top + 1, -1, dtype=np.int64)
    pos = 0
    for cid in range(top + 1):
        k = 0
        for c in channel:
            k += c == cid
        if k == 0:
            continue
        where[cid] = base + pos
        out[pos] = 0x07
        _u(out, pos + 1, 6 + 16 * k, 8)
        _u(out, pos + 9, cid, 2)
        _u(out, pos + 11, 16 * k, 4)
        pos += 15
        for i in range(channel.shape[0]):
            if channel[i] == cid:
                _u(out, pos, log_ns[i], 8)
                _u(out, pos + 8, offset[i], 8)
                pos += 16
    return pos, where
