"""The viser 3D view of the studio (Ch. 5.3.1, Fig. 5.18).

Scene nodes by path: ``/hangar`` (the floor grid of the virtual hangar and, as
faint lines, ``/hangar/walls``: the geofence of :mod:`sim.hangar`, walls at
±``HANGAR_HALF_WIDTH_M``, floor z = 0, ceiling z = −``HANGAR_HEIGHT_M``, NED),
``/airship`` (the real-size blimp: envelope, gondola, the two ducted main
thrusters showing their tilt μ, fins, tail thruster), ``/target`` (the
translucent virtual target box that moves and rotates with the task),
``/trail`` (where the airship has been). Poses come in NED and go through
:func:`server.live.frames.ned_to_scene_pose` — the one conversion.

Others add their own airships and boxes (replay of recordings, pilot vs
learner side by side)::

    ship = scene.add_airship("pilot", color=(80, 160, 255), opacity=0.6)
    ship.set_pose(state)          # any object with x, y, z, phi, theta, psi (m, rad, NED), tilt
    box = scene.add_target_box("pilot")
    box.set_pose(pose)            # any object with x, y, z, psi
    ship.remove(); box.remove()

:class:`SceneUpdater` is the ≥ 30 Hz display thread: it reads the flight
loop's snapshot (never a lock held by the physics) and moves the nodes,
the HUD readout and the live plots of Figs. 6.2–6.25 (y ranges by
:mod:`server.live.plots`). The camera frames the airship and its target, or,
with the "chase camera" box ticked, follows the airship from behind.
"""

from __future__ import annotations

import itertools
import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import viser

from server.live import frames, plots
from server.live.clock import Clock
from server.live.flight import FlightSample, FlightSnapshot
from server.live.frames import HANGAR_SIZE_M, ned_to_scene_pose, ned_to_scene_position
from server.live.inputs.base import LinkStatus

if TYPE_CHECKING:
    from sim import AirshipParams, AirshipState, TargetPose

RGB = tuple[int, int, int]


def hangar_edges() -> npt.NDArray[np.float32]:
    """The hangar geofence's 12 edges in the scene, (12, 2, 3) m: the corners (±W, ±W,
    0 or −H) NED (``sim.hangar``) joined where they differ in one coordinate."""
    from sim.hangar import HANGAR_HALF_WIDTH_M as W
    from sim.hangar import HANGAR_HEIGHT_M as H

    corners = list(itertools.product((-W, W), (-W, W), (0.0, -H)))
    return np.array(
        [
            [ned_to_scene_position(*a), ned_to_scene_position(*b)]
            for a, b in itertools.combinations(corners, 2)
            if sum(u != v for u, v in zip(a, b, strict=True)) == 1
        ],
        dtype=np.float32,
    )


@dataclass(frozen=True)
class AirshipShape:
    """Display geometry of the blimp, m, in the body frame (FRD, origin at the
    centre of buoyancy as in ``sim.AirshipParams``). Taken from the params."""

    length: float
    diameter: float
    rho_main: tuple[float, float, float]
    rho_tail: tuple[float, float, float]

    @classmethod
    def from_params(cls, params: AirshipParams | None) -> AirshipShape:
        from sim import AirshipParams

        p = params if params is not None else AirshipParams()
        return cls(
            length=float(p.length_m),
            diameter=float(p.diameter_m),
            rho_main=(float(p.x_M), 0.0, float(p.z_M)),
            rho_tail=(float(p.x_T), 0.0, float(p.z_T)),
        )


def _rot_y(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0)


_ALONG_X = _rot_y(math.pi / 2)  # a cylinder's z axis turned onto body x
_ALONG_Y = (math.cos(math.pi / 4), -math.sin(math.pi / 4), 0.0, 0.0)  # z axis onto body y


class _FrameHandle:
    """A scene object under one viser frame node: shown, hidden or removed as a whole."""

    _frame: Any

    @property
    def visible(self) -> bool:
        return bool(self._frame.visible)

    @visible.setter
    def visible(self, value: bool) -> None:
        self._frame.visible = value

    def remove(self) -> None:
        self._frame.remove()


class AirshipHandle(_FrameHandle):
    """One airship in the scene; :meth:`set_pose` moves it (thread-safe, cheap)."""

    def __init__(
        self,
        server: viser.ViserServer,
        name: str,
        shape: AirshipShape,
        color: RGB,
        opacity: float | None,
    ) -> None:
        s = server.scene
        self.name = name
        L, D = shape.length, shape.diameter
        self._frame = s.add_frame(name, show_axes=False)
        s.add_icosphere(
            f"{name}/envelope",
            radius=1.0,
            color=color,
            subdivisions=4,
            opacity=opacity,
            scale=(L / 2, D / 2, D / 2),
        )
        fin_color: RGB = (min(color[0] + 60, 255), min(color[1] + 60, 255), min(color[2] + 60, 255))
        fin_x = -0.40 * L
        span = 0.42 * D
        for fin, pos, dims in (
            ("fin_top", (fin_x, 0.0, 0.5 * D), (0.16 * L, 0.01, span)),
            ("fin_bottom", (fin_x, 0.0, -0.5 * D), (0.16 * L, 0.01, span)),
            ("fin_left", (fin_x, 0.5 * D, 0.0), (0.16 * L, span, 0.01)),
            ("fin_right", (fin_x, -0.5 * D, 0.0), (0.16 * L, span, 0.01)),
        ):
            s.add_box(
                f"{name}/{fin}", color=fin_color, dimensions=dims, position=pos, opacity=opacity
            )
        mx, _, mz = frames.frd_to_flu(shape.rho_main)
        s.add_box(
            f"{name}/gondola",
            color=(70, 74, 84),
            opacity=opacity,
            dimensions=(0.14 * L, 0.2 * D, 0.1 * D),
            position=(mx, 0.0, mz + 0.04 * D),
        )
        duct_r = 0.075 * D
        self._ducts = []
        self._jets = []  # the propwash behind each duct, shown while T_M > 0
        for side, label in ((1.0, "left"), (-1.0, "right")):
            pivot = s.add_frame(
                f"{name}/duct_{label}",
                show_axes=False,
                position=(mx, side * (0.1 * D + duct_r), mz),
            )
            s.add_cylinder(
                f"{pivot.name}/duct",
                radius=duct_r,
                height=2.4 * duct_r,
                color=(240, 128, 40),
                opacity=opacity,
                wxyz=_ALONG_X,
            )
            jet = s.add_box(
                f"{pivot.name}/jet",
                color=(255, 205, 40),
                dimensions=(0.35 * D, 0.03, 0.03),
                visible=False,
                position=(-(0.175 * D + 1.2 * duct_r), 0.0, 0.0),
                opacity=opacity,
            )
            self._ducts.append(pivot)
            self._jets.append(jet)
        tx, ty, tz = frames.frd_to_flu(shape.rho_tail)
        s.add_cylinder(
            f"{name}/tail_thruster",
            radius=0.06 * D,
            height=0.1 * D,
            color=(240, 128, 40),
            position=(tx, ty, tz),
            opacity=opacity,
            wxyz=_ALONG_Y,
        )
        self._tail_arrow = s.add_box(
            f"{name}/tail_thrust",
            color=(255, 205, 40),
            dimensions=(0.025, 0.3 * D, 0.025),
            position=(tx, ty, tz),
            visible=False,
            opacity=opacity,
        )
        self._tail_pos = (tx, ty, tz)
        self._D = D

    def set_pose(self, state: AirshipState) -> None:
        """Place the airship: NED position m, Euler angles rad; ducts at ``state.tilt``."""
        position, wxyz = ned_to_scene_pose(
            state.x, state.y, state.z, state.phi, state.theta, state.psi
        )
        tilt = float(getattr(state, "tilt", 0.0))
        thrust_tail = float(getattr(state, "thrust_tail", 0.0))
        self._frame.position = position
        self._frame.wxyz = wxyz
        duct_q = frames.frd_rotation_to_flu(_rot_y(tilt))  # μ > 0 tilts thrust up (Eq. 5.16)
        for duct in self._ducts:
            duct.wxyz = duct_q
        thrust_on = float(getattr(state, "thrust_main", 0.0)) > 1e-3
        for jet in self._jets:
            if jet.visible != thrust_on:
                jet.visible = thrust_on
        if abs(thrust_tail) > 1e-3:
            # T_T > 0 pushes along body +y (right, Eq. 5.16)
            dy = frames.frd_to_flu((0.0, math.copysign(0.15 * self._D, thrust_tail), 0.0))[1]
            tx, ty, tz = self._tail_pos
            self._tail_arrow.position = (tx, ty + dy, tz)
            self._tail_arrow.visible = True
        else:
            self._tail_arrow.visible = False


class TargetBoxHandle(_FrameHandle):
    """The translucent virtual target box (Ch. 5.3.1), large enough to hold the airship."""

    def __init__(self, server: viser.ViserServer, name: str, color: RGB, opacity: float) -> None:
        from sim.tasks import BOX_SIZE_M  # length, width, height, m (Ch. 5.3.1)

        dims = (BOX_SIZE_M[0], BOX_SIZE_M[1], BOX_SIZE_M[2])
        self._frame = server.scene.add_frame(name, show_axes=False)
        server.scene.add_box(
            f"{name}/box", color=color, dimensions=dims, opacity=opacity, cast_shadow=False
        )
        server.scene.add_box(
            f"{name}/edges", color=color, dimensions=dims, wireframe=True, cast_shadow=False
        )

    def set_pose(self, pose: TargetPose | AirshipState) -> None:
        """Place the box: NED position m (where the airship's origin should be), heading ψ rad."""
        position, wxyz = ned_to_scene_pose(pose.x, pose.y, pose.z, 0.0, 0.0, pose.psi)
        self._frame.position = position
        self._frame.wxyz = wxyz


class Scene:
    """The studio's viser scene: hangar, the flown airship, its target box and trail."""

    def __init__(self, server: viser.ViserServer, params: AirshipParams | None = None) -> None:
        self.server = server
        self.shape = AirshipShape.from_params(params)
        server.gui.configure_theme(
            control_width="medium", show_share_button=False, brand_color=(58, 160, 255)
        )
        server.gui.main_panel.dock_right()  # beside the view, not over it
        server.scene.set_up_direction("+z")
        server.scene.add_grid(
            "/hangar",
            width=HANGAR_SIZE_M,
            height=HANGAR_SIZE_M,
            cell_size=1.0,
            section_size=5.0,
            plane="xy",
            plane_color=(235, 238, 242),
            plane_opacity=1.0,
        )
        # 15 m north of the start: in view, beyond the catalogue waypoints (|x| ≤ 7 m)
        server.scene.add_label("/hangar/north", "N (+x)", position=(15.0, 0, 0.1))
        server.scene.add_line_segments(
            "/hangar/walls",
            points=hangar_edges(),
            colors=(150, 160, 175),
            thickness=1.5,
            thickness_units="screen",
        )
        server.initial_camera.position = (-1.0, -11.0, 9.0)
        server.initial_camera.look_at = (3.0, 0.0, 5.0)
        self.airship = self.add_airship("/airship", color=(235, 235, 240), opacity=None)
        self.target = self.add_target_box("/target")
        from sim import Airship

        start = Airship(params=params).reset()  # the start pose of every task (DESIGN.md §2)
        self.airship.set_pose(start)
        self.target.set_pose(start)
        self._trail = server.scene.add_line_segments(
            "/trail", points=np.zeros((1, 2, 3)), colors=(40, 110, 220), thickness=0.04
        )
        self._trail_points: deque[np.ndarray] = deque(maxlen=1200)
        self._framed: tuple[np.ndarray, float] | None = None
        #: the chase camera: behind and above the flown airship, looking at it
        self.chase = server.gui.add_checkbox(
            "chase camera", initial_value=False, hint="follow the airship from behind"
        )
        self.chase.on_update(lambda _event: self._unchase())

    def add_airship(
        self, name: str, color: RGB = (235, 235, 240), opacity: float | None = None
    ) -> AirshipHandle:
        """Add an airship named ``name`` (scene path; ``/`` prepended if missing)."""
        return AirshipHandle(self.server, _path(name), self.shape, color, opacity)

    def add_target_box(
        self, name: str, color: RGB = (40, 200, 90), opacity: float = 0.22
    ) -> TargetBoxHandle:
        """Add a target box named ``name`` (scene path; ``/`` prepended if missing)."""
        return TargetBoxHandle(self.server, _path(name), color, opacity)

    def set_live_visible(self, visible: bool) -> None:
        """Show or hide the live airship, box and trail (hidden while replaying)."""
        self.airship.visible = visible
        self.target.visible = visible
        self._trail.visible = visible

    def clear_trail(self) -> None:
        self._trail_points.clear()
        self._trail.points = np.zeros((1, 2, 3), dtype=np.float32)

    def add_trail_point(self, state: AirshipState) -> None:
        """Extend the trail to the airship's origin, the envelope centre (NED m)."""
        p = ned_to_scene_position(state.x, state.y, state.z)
        self._trail_points.append(p)
        if len(self._trail_points) >= 2:
            pts = np.asarray(self._trail_points)
            self._trail.points = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)

    #: the chase camera's eye: this far behind the airship and this far above it, m
    CHASE_BACK_M, CHASE_UP_M = 5.0, 1.8

    def chase_view(self, state: AirshipState) -> None:
        """Point every client's camera at the airship from behind and above it."""
        c, s = math.cos(state.psi), math.sin(state.psi)
        eye = ned_to_scene_position(
            state.x - self.CHASE_BACK_M * c,
            state.y - self.CHASE_BACK_M * s,
            state.z - self.CHASE_UP_M,
        )
        at = ned_to_scene_position(state.x, state.y, state.z)
        for client in self.server.get_clients().values():
            with client.atomic():
                client.camera.position = eye
                client.camera.look_at = at

    def _unchase(self) -> None:
        """The chase camera turned off: frame the airship and the target again."""
        if not self.chase.value:
            self._framed = None

    #: re-frame when the airship–target midpoint has drifted this far from the framed one, m
    REFRAME_M = 2.5

    def frame_view(self, state: AirshipState, pose: TargetPose, force: bool = False) -> bool:
        """Point every client's camera so the airship and the target are both in view.

        Unless ``force``, only when the view would change much (mission legs, moving
        boxes, the airship flying off), so the pilot's own orbiting is not fought.
        Returns whether the cameras moved.
        """
        a = ned_to_scene_position(state.x, state.y, state.z)
        b = ned_to_scene_position(pose.x, pose.y, pose.z)
        centre = (a + b) / 2
        spread = max(float(np.linalg.norm(a - b)), 4.0)
        framed = self._framed
        if (
            not force
            and framed is not None
            and (
                float(np.linalg.norm(centre - framed[0])) < self.REFRAME_M
                and abs(spread - framed[1]) < self.REFRAME_M
            )
        ):
            return False
        self._framed = (centre, spread)
        eye = centre + np.array([-0.35, -1.0, 0.45]) * (spread + 6.0)
        for client in self.server.get_clients().values():
            client.camera.position = eye
            client.camera.look_at = centre
        return True


def _path(name: str) -> str:
    return name if name.startswith("/") else "/" + name


#: live plots (Figs. 6.2-6.25): title → [(label, colour, value of a sample)]
PLOTS: dict[str, list[tuple[str, str, Callable[[FlightSample], float]]]] = {
    # one unit per plot, angles in degrees as the HUD shows them
    "speeds u, w (m/s)": [
        ("u", "#1f77b4", lambda s: s.state.u),
        ("w", "#2ca02c", lambda s: s.state.w),
    ],
    "yaw rate r (°/s)": [("r", "#d62728", lambda s: math.degrees(s.state.r))],
    "errors Δx, Δz (m)": [
        ("Δx", "#1f77b4", lambda s: s.error.dx),
        ("Δz", "#2ca02c", lambda s: s.error.dz),
    ],
    "heading error Δψ (°)": [("Δψ", "#d62728", lambda s: math.degrees(s.error.dpsi))],
    "thrusts T_M, T_T (N)": [
        ("T_M", "#ff7f0e", lambda s: s.state.thrust_main),
        ("T_T", "#8c564b", lambda s: s.state.thrust_tail),
    ],
    "thrust tilt μ (°)": [("μ", "#9467bd", lambda s: math.degrees(s.state.tilt))],
}


#: the least y span of each live plot, in its unit (server.live.plots): a hovering
#: airship's noise is drawn flat, not as steep lines
MIN_SPAN: dict[str, float] = {
    "speeds u, w (m/s)": 0.2,
    "yaw rate r (°/s)": 5.0,
    "errors Δx, Δz (m)": 1.0,
    "heading error Δψ (°)": 10.0,
    "thrusts T_M, T_T (N)": 0.1,
    "thrust tilt μ (°)": 20.0,
}

#: every plotted quantity, in PLOTS order
_SERIES = [f for series in PLOTS.values() for _, _, f in series]


def _no_data(n_series: int) -> tuple[npt.NDArray[np.float64], ...]:
    """A plot's columns (t, then one per series) before a flight's first samples."""
    return tuple(np.zeros(1) for _ in range(n_series + 1))


def hud_markdown(snap: FlightSnapshot, link: LinkStatus | None) -> str:
    """The heads-up readout: task, error, speeds, thrusts, link (SI; angles in deg)."""
    lines = [
        f"**{snap.mode.replace('_', ' ').upper()}**"
        + (f" · {snap.task.id}" if snap.task is not None else "")
    ]
    s = snap.sample
    if s is not None:
        st, e = s.state, s.error
        flag = " · ✅ in the box" if snap.reached else ""
        lines += [
            f"t = {s.t:6.1f} s{flag}",
            f"error Δx {e.dx:+.2f} m · Δy {e.dy:+.2f} m · Δz {e.dz:+.2f} m · "
            f"Δψ {math.degrees(e.dpsi):+.1f}°",
            f"speed u {st.u:+.2f} · v {st.v:+.2f} · w {st.w:+.2f} m/s · "
            f"r {math.degrees(st.r):+.1f}°/s",
            f"thrust T_M {st.thrust_main:.3f} N · μ {math.degrees(st.tilt):+.0f}° · "
            f"T_T {st.thrust_tail:+.3f} N",
            f"input {s.pilot.source}: {', '.join(str(v) for v in s.pilot.pwm) or '—'} µs",
        ]
    if snap.left_hangar_s is not None:
        lines.append(f"**left the hangar at t = {snap.left_hangar_s:.1f} s** (flight ended)")
    if link is not None:
        age = "—" if link.last_frame_age_s is None else f"{link.last_frame_age_s:.2f} s"
        state = "link **ok**" if link.ok else "**LINK LOST — failsafe**"
        lines.append(f"{state} · frames {link.frames} · malformed {link.malformed} · age {age}")
    return "  \n".join(lines)


class SceneUpdater:
    """The display thread: moves the scene from the loop's snapshot at ``rate_hz``.

    Args:
        scene: the :class:`Scene`.
        snapshot: returns the latest :class:`FlightSnapshot` (lock-free).
        link: returns the flying source's link status (or ``None``).
        rate_hz: display rate (≥ 30 Hz).
        plot_every: refresh the plots (and ``sticks_panel``) every this many frames.
        sticks_panel: called with the snapshot at each plot refresh (the Sticks panel
            follows the input that flies: ``LiveFlight.show_sticks``).
    """

    def __init__(
        self,
        scene: Scene,
        snapshot: Callable[[], FlightSnapshot],
        link: Callable[[], LinkStatus | None],
        clock: Clock | None = None,
        rate_hz: float = 30.0,
        plot_every: int = 6,
        plot_window_s: float = 60.0,
        sticks_panel: Callable[[FlightSnapshot], None] | None = None,
    ) -> None:
        self.scene = scene
        self._snapshot = snapshot
        self._link = link
        self.clock = clock or Clock()
        self.period_s = 1.0 / rate_hz
        self.plot_every = plot_every
        self._sticks_panel = sticks_panel
        self._running = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_seq = -1
        self._last_flight = 0
        self._trail_t = -math.inf
        self._frames = 0
        #: plotted rows: t, then every series of PLOTS in order (computed once per sample)
        self._history: deque[tuple[float, ...]] = deque(maxlen=int(plot_window_s * rate_hz))
        self.pushed: FlightSample | None = None
        self.pushed_wall_s = 0.0
        gui = scene.server.gui
        self._hud = gui.add_markdown("**IDLE**")
        self._plots = {}
        for title, series in PLOTS.items():
            lines = tuple(
                viser.uplot.Series(label=label, stroke=colour, width=2)
                for label, colour, _ in series
            )
            self._plots[title] = gui.add_uplot(
                data=_no_data(len(series)),
                series=(viser.uplot.Series(label="t (s)"), *lines),
                title=title,
                aspect=1.6,
                scales=plots.y_scales(*plots.y_range([], MIN_SPAN[title])),
                axes=plots.axes(),  # type: ignore[arg-type]
            )
        self._ranges: dict[str, tuple[float, float]] = {}

    def update(self) -> None:
        """One display frame (the thread body; callable from tests)."""
        snap = self._snapshot()
        scene = self.scene
        scene.set_live_visible(snap.mode != "replaying")
        sample = snap.sample
        if snap.seq != self._last_seq and sample is not None:
            if snap.flight != self._last_flight:  # a new flight
                self._last_flight = snap.flight
                self._history.clear()
                self._clear_plots()  # no frame of the last flight's plots under the new HUD
                scene.clear_trail()
                self._trail_t = -math.inf
                scene.frame_view(sample.state, sample.target, force=True)
            self._last_seq = snap.seq
            if snap.mode == "flying":
                if scene.chase.value:
                    scene.chase_view(sample.state)
                else:
                    scene.frame_view(sample.state, sample.target)
            with scene.server.atomic():
                scene.airship.set_pose(sample.state)
                scene.target.set_pose(sample.target)
            if snap.mode == "flying":
                if sample.t - self._trail_t >= 0.1:  # trail points 10 Hz
                    scene.add_trail_point(sample.state)
                    self._trail_t = sample.t
                self._history.append((sample.t, *(float(f(sample)) for f in _SERIES)))
            self.pushed = sample
            self.pushed_wall_s = self.clock.now()
        self._frames += 1
        if self._frames % self.plot_every == 0:
            self._hud.content = hud_markdown(snap, self._link())
            self._update_plots()
            if self._sticks_panel is not None:
                self._sticks_panel(snap)

    def _clear_plots(self) -> None:
        for title, plot in self._plots.items():
            plot.data = _no_data(len(PLOTS[title]))

    def _update_plots(self) -> None:
        if len(self._history) < 2:
            return
        rows = np.array(self._history)
        column = 1
        for title, series in PLOTS.items():
            cols = tuple(rows[:, column + i] for i in range(len(series)))
            plot = self._plots[title]
            span = plots.y_range(cols, MIN_SPAN[title])
            if self._ranges.get(title) != span:  # a new range only when the data leave it
                self._ranges[title] = span
                plot.scales = plots.y_scales(*span)
            plot.data = (rows[:, 0], *cols)
            column += len(series)

    def _run(self) -> None:
        next_t = self.clock.now()
        while self._running.is_set():
            try:
                self.update()
            except Exception as exc:  # a display hiccup must not end the display
                print(f"scene: update failed: {exc!r}", flush=True)
            next_t += self.period_s
            now = self.clock.now()
            if next_t < now:
                next_t = now
            self.clock.sleep_until(next_t)

    def start(self) -> None:
        if self._thread is not None:
            return
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="scene-updater", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 1.0) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
