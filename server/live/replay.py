"""The replay engine: one or several recordings played into the 3D scene, in sync.

``POST /api/replay {"recordings": [ids]}`` (DESIGN.md §5):
the first recording is the pilot's (solid airship, green box), the others are
ghosts (translucent airships, each with its own target box in its colour).
All tracks share one replay clock: replay time τ (s) shows each recording at
``t0 + τ``, its first state sample being ``t0``; a track past its end holds
its last pose. Play, pause, scrub (seek) and speed (0.1–16×) come from the
viser GUI ("Replay" folder) and from ``PUT /api/replay``.

Plots (viser uPlot, as in Figs. 6.26–6.36): x, altitude h = −z, heading ψ,
the actions T_M, μ, T_T, and the cumulative return R(τ) = Σ r·dt (Eq. 2.1,
``sim.reward`` through :func:`server.recording.reader.state_rewards`), one
series per recording, each y axis fixed from its data (:mod:`server.live.plots`),
and a time cursor at τ on every plot (the replay time the 3D view and both
play / scrub controls show). Without a scene (headless studio) the engine still
keeps time, so the API behaves the same.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from server.live.clock import Clock
from server.live.plots import axes, y_range, y_scales
from server.recording.reader import Recording, cumulative_return, state_rewards
from sim.flight_data import STATE_COLUMNS as _S

RGB = tuple[int, int, int]
#: pilot first, then the ghosts' colours (cycled)
PILOT_COLOR: RGB = (31, 119, 180)  # the pilot's blue, airship and plot lines alike
PILOT_BOX_COLOR: RGB = (40, 200, 90)
GHOST_COLORS: tuple[RGB, ...] = ((255, 140, 50), (200, 90, 220), (40, 190, 190))
GHOST_OPACITY = 0.45
SPEEDS = ("0.25", "0.5", "1", "2", "4", "8")
MIN_SPEED, MAX_SPEED = 0.1, 16.0
MAX_TRACKS = 4
PLOT_DT_S = 0.1  # s, resampling step of the plots


class ReplayError(ValueError):
    """A replay control out of range (speed, time) or an empty replay."""


@dataclass(frozen=True)
class Track:
    """One recording in a replay: relative times (s from its first sample) and the
    cumulative return at each state sample."""

    recording_id: str
    rec: Recording
    tau: np.ndarray  # (N,) s since the first state sample
    tau_target: np.ndarray  # (K,) s, target pose times on the same origin
    cum_return: np.ndarray  # (N,) R up to each sample (Eq. 2.1, γ = 1)
    color: RGB
    ghost: bool

    @classmethod
    def of(cls, recording_id: str, rec: Recording, index: int) -> Track:
        if len(rec.t) == 0:
            raise ReplayError(f"recording {recording_id!r} has no state samples to replay")
        t0 = float(rec.t[0])
        cum = cumulative_return(rec.t, state_rewards(rec.state, rec.error, rec.legs_to_go))
        ghost = index > 0
        color = GHOST_COLORS[(index - 1) % len(GHOST_COLORS)] if ghost else PILOT_COLOR
        return cls(recording_id, rec, rec.t - t0, rec.t_target - t0, cum, color, ghost)

    @property
    def duration_s(self) -> float:
        return float(self.tau[-1])

    @property
    def hex_color(self) -> str:
        """``color`` as ``#rrggbb`` (the API's and the plots' colour)."""
        return "#{:02x}{:02x}{:02x}".format(*self.color)

    def index_at(self, tau: float) -> int:
        """The state sample shown at replay time ``tau`` (the last one at or before it)."""
        return max(int(np.searchsorted(self.tau, tau + 1e-9, side="right")) - 1, 0)

    def state_at(self, tau: float) -> Any:
        """``sim.AirshipState`` at replay time ``tau``."""
        from sim import AirshipState

        return AirshipState(*map(float, self.rec.state[self.index_at(tau)]))

    def target_at(self, tau: float) -> Any:
        """``sim.TargetPose`` (x, y, z m, psi rad) at replay time ``tau``."""
        from sim import TargetPose

        if len(self.tau_target) == 0:
            s = self.rec.state[self.index_at(tau)]
            return TargetPose(float(_S(s, "x")), float(_S(s, "y")), float(_S(s, "z")), 0.0)
        k = max(int(np.searchsorted(self.tau_target, tau + 1e-9, side="right")) - 1, 0)
        return TargetPose(*map(float, self.rec.target[k]))


#: plot title → value of a track at its samples
PLOTS: dict[str, Callable[[Track], np.ndarray]] = {
    "x (m, NED north)": lambda tr: _S(tr.rec.state, "x"),
    "altitude h = −z (m)": lambda tr: -_S(tr.rec.state, "z"),
    "heading ψ (°)": lambda tr: np.degrees(_S(tr.rec.state, "psi")),
    "main thrust T_M (N)": lambda tr: _S(tr.rec.state, "thrust_main"),
    "thrust tilt μ (°)": lambda tr: np.degrees(_S(tr.rec.state, "tilt")),
    "tail thrust T_T (N)": lambda tr: _S(tr.rec.state, "thrust_tail"),
    "cumulative return R (Eq. 2.1)": lambda tr: tr.cum_return,
}


#: the least y span of each replay plot, in its unit (:mod:`server.live.plots`)
MIN_SPAN: dict[str, float] = {
    "x (m, NED north)": 1.0,
    "altitude h = −z (m)": 1.0,
    "heading ψ (°)": 10.0,
    "main thrust T_M (N)": 0.1,
    "thrust tilt μ (°)": 20.0,
    "tail thrust T_T (N)": 0.05,
    "cumulative return R (Eq. 2.1)": 1.0,
}
#: the time cursor on every replay plot: its colour, and the least wall time between
#: two of its updates while playing, s (each update resends the plots' data)
CURSOR_COLOR = "#e5484d"
CURSOR_PERIOD_S = 0.3


def with_cursor(
    data: tuple[np.ndarray, ...], tau: float, lo: float, hi: float
) -> tuple[np.ndarray, ...]:
    """A plot's uPlot ``data`` (τ grid, then a column per track) with the time cursor at
    ``tau``: two grid points at τ (the tracks' values there, interpolated) and a last
    column that is NaN but for ``lo`` and ``hi`` at them, a vertical line across the plot."""
    grid = data[0]
    k = int(np.searchsorted(grid, tau))
    x = np.insert(grid, k, [tau, tau])
    cols = [np.insert(c, k, np.interp([tau, tau], grid, c)) for c in data[1:]]
    cursor = np.full(len(x), np.nan)
    cursor[k : k + 2] = (lo, hi)
    return (x, *cols, cursor)


def plot_data(tracks: list[Track], duration_s: float) -> dict[str, tuple[np.ndarray, ...]]:
    """Every plot's uPlot data: a common τ grid (``PLOT_DT_S``), then one column per
    track (NaN past a track's end)."""
    grid = np.append(np.arange(0.0, duration_s - PLOT_DT_S / 2, PLOT_DT_S), duration_s)
    out = {}
    for title, value in PLOTS.items():
        cols = [np.interp(grid, tr.tau, value(tr), right=np.nan) for tr in tracks]
        out[title] = (grid, *cols)
    return out


class Replay:
    """Plays ``recordings`` (``[(id, Recording)]``, pilot first) in sync.

    Args:
        recordings: 1–``MAX_TRACKS`` recordings.
        scene: the studio's :class:`server.live.scene.Scene` (``None``: headless).
        clock: the one clock (a ``FakeClock`` in tests).
        rate_hz: display rate of the replay thread.
    """

    def __init__(self, recordings: list[tuple[str, Recording]], scene: Any = None,
                 clock: Clock | None = None, rate_hz: float = 30.0) -> None:  # fmt: skip
        if not 1 <= len(recordings) <= MAX_TRACKS:
            raise ReplayError(f"replay 1 to {MAX_TRACKS} recordings, got {len(recordings)}")
        self.tracks = [Track.of(rid, rec, i) for i, (rid, rec) in enumerate(recordings)]
        self.duration_s = max(tr.duration_s for tr in self.tracks)
        self.scene = scene
        self.clock = clock or Clock()
        self.period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._tau = 0.0
        self._speed = 1.0
        self._playing = False
        self._last_now = self.clock.now()
        self._running = threading.Event()
        self._thread: threading.Thread | None = None
        self._handles: list[Any] = []
        self._gui: list[Any] = []
        self._slider: Any = None
        self._play_button: Any = None
        self._speed_dropdown: Any = None
        self._rendered: tuple[float, bool] | None = None  # (τ, playing) last drawn
        #: title → (uPlot handle, data without the cursor, y range)
        self._plots: dict[str, tuple[Any, tuple[np.ndarray, ...], tuple[float, float]]] = {}
        self._cursor: tuple[float, float] | None = None  # (τ, wall time) of the cursor drawn
        if scene is not None:
            self._build_scene()
        self.render()

    # -- controls (any thread) ---------------------------------------------------
    def play(self) -> None:
        """Play from the current time (from the start when at the end)."""
        with self._lock:
            if self._tau >= self.duration_s:
                self._tau = 0.0
            self._playing = True
            self._last_now = self.clock.now()

    def pause(self) -> None:
        with self._lock:
            self._advance_locked()
            self._playing = False

    def seek(self, tau_s: float) -> None:
        """Jump to replay time ``tau_s`` (s, 0 … duration_s)."""
        if not (isinstance(tau_s, int | float) and math.isfinite(tau_s)):
            raise ReplayError(f"replay time must be a number of seconds, got {tau_s!r}")
        if not 0.0 <= tau_s <= self.duration_s + 1e-9:
            raise ReplayError(f"replay time {tau_s} s is outside 0 … {self.duration_s:.2f} s")
        with self._lock:
            self._tau = min(float(tau_s), self.duration_s)
            self._last_now = self.clock.now()
        self.render()

    def set_speed(self, speed: float) -> None:
        """Playback speed, × real time (``MIN_SPEED`` … ``MAX_SPEED``)."""
        if not (isinstance(speed, int | float) and MIN_SPEED <= speed <= MAX_SPEED):
            raise ReplayError(f"replay speed must be in {MIN_SPEED} … {MAX_SPEED}, got {speed!r}")
        with self._lock:
            self._advance_locked()
            self._speed = float(speed)
        label = f"{float(speed):g}"  # the 3D view's dropdown shows the speed set anywhere
        dropdown = self._speed_dropdown
        if dropdown is not None and label in SPEEDS and dropdown.value != label:
            dropdown.value = label

    def status(self) -> dict[str, Any]:
        """``{"recordings", "t_s", "duration_s", "speed", "playing"}`` (JSON-ready)."""
        with self._lock:
            self._advance_locked()
            return {
                "recordings": [
                    {
                        "id": tr.recording_id,
                        "role": "ghost" if tr.ghost else "pilot",
                        "duration_s": tr.duration_s,
                        "return": float(tr.cum_return[-1]),
                        "color": tr.hex_color,
                    }  # fmt: skip
                    for tr in self.tracks
                ],
                "t_s": self._tau,
                "duration_s": self.duration_s,
                "speed": self._speed,
                "playing": self._playing,
            }

    @property
    def t_s(self) -> float:
        """The current replay time τ, s."""
        return float(self.status()["t_s"])

    # -- time and drawing -------------------------------------------------------
    def _advance_locked(self) -> None:
        now = self.clock.now()
        if self._playing:
            self._tau += (now - self._last_now) * self._speed
            if self._tau >= self.duration_s:
                self._tau = self.duration_s
                self._playing = False
        self._last_now = now

    def render(self) -> None:
        """Move every airship and box to the current replay time (one display frame;
        nothing is sent when the time has not moved)."""
        status = self.status()
        tau, playing = status["t_s"], status["playing"]
        if self.scene is None or (tau, playing) == self._rendered:
            return
        self._rendered = (tau, playing)
        with self.scene.server.atomic():
            for tr, (ship, box) in zip(self.tracks, self._handles, strict=True):
                ship.set_pose(tr.state_at(tau))
                box.set_pose(tr.target_at(tau))
        if self._slider is not None and abs(self._slider.value - tau) > 1e-6:
            self._slider.value = round(tau, 2)
        if self._play_button is not None:
            self._play_button.label = "Pause" if playing else "Play"
        self._draw_cursor(tau, playing)

    def _draw_cursor(self, tau: float, playing: bool) -> None:
        """Move the time cursor of every plot to ``tau`` (while playing, at most every
        ``CURSOR_PERIOD_S``; paused or scrubbed, at once)."""
        now = self.clock.now()
        drawn = self._cursor
        if drawn is not None and (
            drawn[0] == tau or (playing and now - drawn[1] < CURSOR_PERIOD_S)
        ):
            return
        self._cursor = (tau, now)
        with self.scene.server.atomic():
            for handle, data, (lo, hi) in self._plots.values():
                handle.data = with_cursor(data, tau, lo, hi)

    def _build_scene(self) -> None:
        scene = self.scene
        for i, tr in enumerate(self.tracks):
            name = f"/replay/{i}"
            opacity = GHOST_OPACITY if tr.ghost else None
            ship = scene.add_airship(f"{name}/airship", color=tr.color, opacity=opacity)
            box = scene.add_target_box(f"{name}/target",
                                       color=tr.color if tr.ghost else PILOT_BOX_COLOR)  # fmt: skip
            self._handles.append((ship, box))
        first = self.tracks[0]
        scene.frame_view(first.state_at(0.0), first.target_at(0.0))
        gui = scene.server.gui
        folder = gui.add_folder("Replay", order=-10)
        self._gui.append(folder)
        with folder:
            names = ", ".join(
                f"{tr.recording_id} ({'ghost' if tr.ghost else 'pilot'})" for tr in self.tracks
            )
            gui.add_markdown(f"**Replaying** {names}")
            self._play_button = gui.add_button("Play")
            self._slider = gui.add_slider(
                "t (s)", min=0.0, max=round(self.duration_s, 2), step=0.02, initial_value=0.0
            )
            speed = self._speed_dropdown = gui.add_dropdown("speed ×", SPEEDS, initial_value="1")

            @self._play_button.on_click
            def _(_event: Any) -> None:
                if self.status()["playing"]:
                    self.pause()
                else:
                    self.play()

            @self._slider.on_update
            def _(event: Any) -> None:
                if event.client is not None:  # a user scrubbed (not our own update)
                    self.seek(min(float(self._slider.value), self.duration_s))

            @speed.on_update
            def _(event: Any) -> None:
                if event.client is not None:  # a user chose it (not set_speed's own update)
                    self.set_speed(float(speed.value))

        import viser

        plots = gui.add_folder("Replay plots", order=-9, expand_by_default=False)
        self._gui.append(plots)
        series = [viser.uplot.Series(label="τ (s)")]
        for tr in self.tracks:
            series.append(viser.uplot.Series(label=tr.recording_id, stroke=tr.hex_color, width=2))
        series.append(viser.uplot.Series(label="now", stroke=CURSOR_COLOR, width=1.5))
        with plots:
            for title, data in plot_data(self.tracks, self.duration_s).items():
                lo, hi = y_range(data[1:], MIN_SPAN[title])
                handle = gui.add_uplot(
                    data=with_cursor(data, 0.0, lo, hi),
                    series=tuple(series),
                    title=title,
                    aspect=2.0,
                    scales=y_scales(lo, hi),
                    axes=axes(),  # type: ignore[arg-type]
                    cursor={"sync": {"key": "replay"}},  # hovering one plot points all
                )
                self._plots[title] = (handle, data, (lo, hi))
        self._cursor = (0.0, self.clock.now())

    # -- thread ---------------------------------------------------------------
    def start(self) -> None:
        """Start the display thread (``rate_hz``)."""
        if self._thread is not None:
            return
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="replay", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_t = self.clock.now()
        while self._running.is_set():
            try:
                self.render()
            except Exception as exc:  # a display hiccup must not end the replay
                print(f"replay: render failed: {exc!r}", flush=True)
            next_t = max(next_t + self.period_s, self.clock.now())
            self.clock.sleep_until(next_t)

    def close(self) -> None:
        """Stop the thread and remove the replay's airships, boxes and GUI."""
        self._running.clear()
        if self._thread is not None:
            self._thread.join(1.0)
            self._thread = None
        for ship, box in self._handles:
            ship.remove()
            box.remove()
        self._handles.clear()
        for handle in self._gui:
            handle.remove()
        self._gui.clear()
        self._slider = self._play_button = self._speed_dropdown = None
        self._plots.clear()
