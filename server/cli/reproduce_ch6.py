"""The Ch. 6.3 mission-execution cases of `airship-studio reproduce`.

Every case trains learners on the bundled pilot demonstrations
(``recordings/demo-*.mcap``, made by `airship-studio demos`), flies them
through :func:`server.learning.missions.fly_mission` — the same path as
``POST /api/missions`` — into temporary MCAP recordings, reads those back
and reports the numbers and figures of Figs. 6.26-6.36:

- ``ch6-demonstrated``: waypoints x = 7 m, z = −1 m, ψ = −45° with the
  learner trained on that one demonstration, then with a second one added
  (Figs. 6.26-6.29, 6.31-6.32). The learner's return is compared with the
  pilot's over the same time span (the demonstration's length).
- ``ch6-undemonstrated``: waypoints the pilot never flew, inside the
  demonstrated range (z = −2 m, ψ = −30° as Figs. 6.30 and 6.33, and more),
  by the learner trained on the whole bundled set with the hand-picked
  parameters and with the automatic choice; "reached and held" = inside
  |Δx| ≤ 0.3 m, |Δz| ≤ 0.2 m, |Δψ| ≤ 3° for 10 s at a stretch (the largest
  errors over the flight's last 10 s are reported too).
- ``ch6-mission-3d``: turn −30°, forward 7 m, descend 2 m (Figs. 6.34-6.36);
  the altitude change on the forward leg ("by the time airship reaches 7 m,
  airship altitude has decreased by 0.7 m") and the x drift the descent
  causes ("the altitude maneuver causing deviation from the commanded
  x-position"), each against the dissertation's 0.7 m (goal: half). The
  descent leg begins the moment the forward box is entered, |Δx| ≤ 0.5 m, so
  the largest |Δx| of the descent is at least the ~0.5 m it starts with, the
  pilot's own flight included; the drift is therefore how far beyond that
  start error the descent takes the airship, max(0, max |Δx| − |Δx₀|), and
  the largest |Δx|, the entry speed and the x distance moved are reported
  beside it. The synthetic pilot's own flight of the mission is the
  reference. Besides the learner variants of :data:`TIMINGS`, the full case
  flies Ch. 1.2.6's "reengaging the expert": the synthetic pilot takes the
  learner's descent over (:func:`takeover_demonstration`, the studio's
  takeover path) and the learner retrained on the bundled set plus that
  demonstration flies again.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import astuple, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from learner.airship import AirshipLearner, AirshipLearnerParams, Demonstration
from learner.case_studies import CaseResult, Figure, LinePanel, Series
from server.learning.missions import HOLD_TOL, fly_mission
from server.live.inputs.synthetic import SyntheticSource
from sim.flight_data import ERROR_COLUMNS as _E
from sim.flight_data import STATE_COLUMNS as _S

if TYPE_CHECKING:
    from sim import AirshipState, TargetPose, Task

#: the bundled demonstrations (DESIGN.md §1)
RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"
#: the undemonstrated waypoints flown by ``ch6-undemonstrated`` (inside the demonstrated range)
UNDEMONSTRATED: tuple[dict[str, Any], ...] = (
    {"kind": "waypoint", "z": -2.0},
    {"kind": "waypoint", "psi_deg": -30.0},
    {"kind": "waypoint", "x": 5.0},
    {"kind": "waypoint", "x": -5.0},
    {"kind": "waypoint", "z": -7.5},
    {"kind": "waypoint", "psi_deg": 60.0},
)
#: (task, first demonstration, second demonstration) of ``ch6-demonstrated``; the second
#: ones follow Ch. 6.3 (x: −3.5 m; z: −6.5 m; ψ: the dissertation does not say, −90°)
DEMONSTRATED = (
    ("waypoint-x+7.0", "demo-waypoint-xp7_0", "demo-waypoint-x-3_5"),
    ("waypoint-z-1.0", "demo-waypoint-z-1_0", "demo-waypoint-z-6_5"),
    ("waypoint-psi-45", "demo-waypoint-psi-45", "demo-waypoint-psi-90"),
)
#: the dissertation's altitude loss on the forward leg of the 3D mission (Ch. 6.3), m
DISSERTATION_ALTITUDE_LOSS_M = 0.7
#: the hold window of "reached and held", s
HOLD_S = 10.0


def _demos(ids: list[str] | None = None) -> list[Demonstration]:
    from server.learning.training import load_demonstration
    from server.recording import store

    chosen = (
        ids
        if ids is not None
        else [i for i in store.recording_ids(RECORDINGS) if i.startswith("demo-")]
    )
    if not chosen:
        raise FileNotFoundError(
            f"no bundled demonstrations in {RECORDINGS}: run `airship-studio demos`"
        )
    return [load_demonstration(store.recording_path(RECORDINGS, i)) for i in chosen]


def _trained(demos: list[Demonstration], **params: Any) -> AirshipLearner:
    learner = AirshipLearner(AirshipLearnerParams.from_dict(params))
    learner.train(demos)
    return learner


def _fly(
    learner: AirshipLearner,
    task_ref: Any,
    folder: Path,
    label: str,
    duration_s: float | None = None,
) -> tuple[dict[str, Any], Any]:
    """Fly a mission into ``folder``; (result, the recording read back)."""
    from server.recording.reader import read_recording
    from server.recording.store import recording_path
    from sim import make_task

    result = fly_mission(learner, make_task(task_ref), folder, label, duration_s=duration_s)
    return result, read_recording(recording_path(folder, result["recording_id"]))


def _return_until(rec: Any, t_end: float) -> float:
    """Undiscounted return (Eq. 2.1) of a recording over [0, t_end] s."""
    from server.recording.reader import flight_return, state_rewards

    keep = rec.t <= t_end + 1e-9
    return flight_return(
        rec.t[keep], state_rewards(rec.state[keep], rec.error[keep], rec.legs_to_go[keep])
    )


def _cumulative_return(rec: Any) -> np.ndarray:
    """R(t) of a recording at its state samples (Eq. 2.1)."""
    from server.recording.reader import cumulative_return, state_rewards

    return cumulative_return(rec.t, state_rewards(rec.state, rec.error, rec.legs_to_go))


def _hold(rec: Any) -> dict[str, float]:
    """How the airship held the target: the longest stretch of time inside |Δx| ≤ 0.3 m,
    |Δz| ≤ 0.2 m, |Δψ| ≤ 3° (:data:`HOLD_TOL`), s, and the largest |Δx|, |Δz| (m),
    |Δψ| (deg) over the last :data:`HOLD_S` of the flight."""
    e = np.abs(rec.error)
    inside = (
        (_E(e, "dx") <= HOLD_TOL[0]) & (_E(e, "dz") <= HOLD_TOL[1]) & (_E(e, "dpsi") <= HOLD_TOL[2])
    )
    longest, start = 0.0, None
    for i, ok in enumerate(inside):
        if ok and start is None:
            start = i
        if start is not None and (not ok or i == len(inside) - 1):
            longest = max(longest, float(rec.t[i] - rec.t[start]))
            start = None
    last = rec.t >= rec.t[-1] - HOLD_S
    return {
        "longest_hold_s": longest,
        "max_dx_m": float(e[last, 0].max()),
        "max_dz_m": float(e[last, 2].max()),
        "max_dpsi_deg": float(np.degrees(e[last, 3].max())),
    }


def _held(hold: dict[str, float]) -> bool:
    """Reached and held: inside the hold tolerances for :data:`HOLD_S` at a stretch."""
    return hold["longest_hold_s"] >= HOLD_S - 1e-9


_AXIS = {
    "x": ("x", "x (m)", 1.0),
    "z": ("z", "altitude h = -z (m)", -1.0),
    "psi": ("psi", "psi (deg)", 180.0 / math.pi),
}


def ch6_demonstrated(quick: bool, seed: int) -> CaseResult:
    """Demonstrated waypoints, one then two demonstrations (Figs. 6.26-6.29, 6.31-6.32)."""
    res = CaseResult("ch6-demonstrated")
    cases = DEMONSTRATED[:1] if quick else DEMONSTRATED
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for task_id, first, second in cases:
            pilot_rec = _read_bundled(first)
            t_demo = float(pilot_rec.t[-1])
            pilot_return = _return_until(pilot_rec, t_demo)
            axis = "x" if "-x" in task_id else "z" if "-z" in task_id else "psi"
            col, ylabel, k = _AXIS[axis]
            series_pos = [Series.of("pilot", pilot_rec.t, k * _S(pilot_rec.state, col), "k-")]
            series_ret = [Series.of("pilot", pilot_rec.t, _cumulative_return(pilot_rec), "k-")]
            row: dict[str, Any] = {"pilot_return": pilot_return, "window_s": t_demo}
            for label, ids in (("one demo", [first]), ("two demos", [first, second])):
                learner = _trained(_demos(ids))
                result, rec = _fly(learner, task_id, folder, label)
                key = label.replace(" ", "_")
                row[key] = {
                    "return_in_window": _return_until(rec, t_demo),
                    "return_full": result["return"],
                    "reached": result["reached"],
                    "time_to_reach_s": result["time_to_reach_s"],
                    "final_error": result["final_error"],
                    "hold_last_10s": _hold(rec),
                    "dataset_sizes": result["dataset_sizes"],
                }
                row[key]["return_ge_pilot"] = row[key]["return_in_window"] >= pilot_return
                style = "b-" if label == "one demo" else "r--"
                series_pos.append(
                    Series.of(f"learner, {label}", rec.t, k * _S(rec.state, col), style)
                )
                series_ret.append(
                    Series.of(f"learner, {label}", rec.t, _cumulative_return(rec), style)
                )
            res.numbers[task_id] = row
            res.figures.append(
                Figure(
                    task_id,
                    f"Mission execution of the demonstrated {task_id} (Figs. 6.26-6.32)",
                    (
                        LinePanel(f"{axis} response", "t (s)", ylabel, tuple(series_pos)),
                        LinePanel(
                            "undiscounted return (Eq. 2.1)", "t (s)", "return", tuple(series_ret)
                        ),
                    ),
                )
            )
            res.notes.append(
                f"{task_id}: pilot return {pilot_return:.1f} over its {t_demo:.0f} s; learner "
                f"{row['one_demo']['return_in_window']:.1f} (one demo), "
                f"{row['two_demos']['return_in_window']:.1f} (two demos) over the same span"
            )
    return res


def _read_bundled(recording_id: str) -> Any:
    from server.recording.reader import read_recording
    from server.recording.store import recording_path

    return read_recording(recording_path(RECORDINGS, recording_id))


def ch6_undemonstrated(quick: bool, seed: int) -> CaseResult:
    """Undemonstrated waypoints by the learner of the whole bundled set (Figs. 6.30, 6.33),
    hand-picked parameters against the automatic choice of h and the weights."""
    res = CaseResult("ch6-undemonstrated")
    demos = _demos()
    tasks = UNDEMONSTRATED[:2] if quick else UNDEMONSTRATED
    variants = (("hand-picked", {}),) if quick else (("hand-picked", {}), ("auto", {"auto": True}))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name, params in variants:
            learner = _trained(demos, **params)
            block: dict[str, Any] = {
                "train_info": {
                    k: learner.info.get(k) for k in ("dataset_sizes", "transitions", "auto")
                }
            }
            panels = []
            for spec in tasks:
                result, rec = _fly(learner, spec, folder, name)
                hold = _hold(rec)
                tid = result["task"]
                block[tid] = {
                    "reached": result["reached"],
                    "time_to_reach_s": result["time_to_reach_s"],
                    "held_s": result["held_s"],
                    "hold_last_10s": hold,
                    "reached_and_held": _held(hold),
                    "return": result["return"],
                    "final_error": result["final_error"],
                }
                axis = "psi" if "psi_deg" in spec else "x" if "x" in spec else "z"
                col, ylabel, k = _AXIS[axis]
                target = k * (math.radians(spec["psi_deg"]) if axis == "psi" else spec[axis])
                panels.append(
                    LinePanel(
                        tid,
                        "t (s)",
                        ylabel,
                        (
                            Series.of("learner", rec.t, k * _S(rec.state, col), "b-"),
                            Series.of("target", rec.t[[0, -1]], [target, target], "k:"),
                        ),
                    )
                )
            block["all_reached_and_held"] = all(
                v["reached_and_held"]
                for v in block.values()
                if isinstance(v, dict) and "reached_and_held" in v
            )
            res.numbers[name] = block
            res.figures.append(
                Figure(
                    f"{name}",
                    f"Undemonstrated waypoints, {name} parameters (Figs. 6.30, 6.33)",
                    tuple(panels),
                )
            )
    for name, block in res.numbers.items():
        missed = [
            t
            for t, v in block.items()
            if isinstance(v, dict) and "reached_and_held" in v and not v["reached_and_held"]
        ]
        res.notes.append(
            f"{name}: "
            + (
                "every waypoint reached and held"
                if not missed
                else f"not held: {', '.join(missed)}"
            )
        )
    return res


#: learner variants flown by ``ch6-mission-3d``: the hold/apply timings of Sec. 3.5.3 (the
#: default applies the decided action for the whole 0.2 s period; the other for its first
#: half, then neutral) and the Q-based trust-region search about the neighbour action
#: (:class:`learner.airship.AirshipUnit`, 0.05 of each action's range, both units)
TIMINGS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("hold 0.2 of 0.2 s (default)", {}),
    ("hold 0.1 of 0.2 s", {"hold_s": 0.1}),
    (
        "trust region 0.05 (Q search)",
        {"longitudinal": {"trust_region": 0.05}, "lateral": {"trust_region": 0.05}},
    ),
)


#: the mission leg at whose start the synthetic pilot takes mission-3d over (the descent)
TAKEOVER_LEG = 2
TAKEOVER_LABEL = "whole set + the pilot's takeover of the descent (Ch. 1.2.6)"


class _WatchingPilot(SyntheticSource):
    """The synthetic pilot watching a learner fly: its link reads as down (so a
    :class:`server.live.inputs.learner.TakeoverSource` keeps the learner flying) until
    ``armed()``, then its sticks take over, as a pilot's moved stick does in the studio."""

    def __init__(self, task: Task, armed: Callable[[], bool], seed: int = 0) -> None:
        super().__init__(task, seed=seed)
        self.armed = armed

    def read(self, now_s: float, state: AirshipState, pose: TargetPose) -> Any:
        sample = super().read(now_s, state, pose)
        return sample if self.armed() else replace(sample, link_ok=False)


def takeover_demonstration(
    learner: AirshipLearner, task: Task, leg: int, seed: int = 0
) -> tuple[Demonstration, float]:
    """Ch. 1.2.6 "reengaging the expert", headless: ``learner`` flies the mission ``task``
    (learning as it flies); the moment leg ``leg`` begins, ``sim.SyntheticPilot(task,
    seed)`` takes over through :class:`server.live.inputs.learner.TakeoverSource` (the
    studio's takeover path) and has the airship for the rest of the flight, the
    task's duration (as in the studio; the station keeping after the last box is
    part of what it shows). Returns what the pilot flew as a demonstration (100 Hz
    states, TaskErrors and commands) and the takeover time, s."""
    from server.live.flight import FlightSession
    from server.live.inputs.learner import LearnerSource, TakeoverSource
    from sim import AirshipParams

    params = AirshipParams()
    session: list[FlightSession] = []
    pilot = _WatchingPilot(task, lambda: session[0].run.leg >= leg, seed)
    source = TakeoverSource(LearnerSource(learner.controller(True), params), pilot)
    source.connect()
    session.append(FlightSession(task, source, None, params))
    flown = []
    for _ in range(round(task.duration_s / session[0].dt)):
        sample = session[0].step()
        if source.pilot_has_it:
            flown.append(sample)
    if source.took_over_s is None or len(flown) < 2:
        raise RuntimeError(
            f"{task.id}: the learner never got to leg {leg} for the pilot to take over"
        )
    t = np.array([f.t for f in flown])
    cmd = np.array(
        [[f.pilot.thrust_main_cmd, f.pilot.tilt_cmd, f.pilot.thrust_tail_cmd] for f in flown]
    )
    demo = Demonstration(
        f"takeover-{task.id}",
        t,
        np.array([f.state.as_array() for f in flown]),
        np.array([astuple(f.error) for f in flown]),
        t,
        cmd,
    )
    return demo, float(source.took_over_s)


def _mission_3d_numbers(result: dict[str, Any], rec: Any) -> tuple[dict[str, Any], np.ndarray]:
    """Leg starts (from the target track, which changes when a leg is reached), altitude
    change on the forward leg and x drift (heading frame) during the descent, m."""
    target = rec.target[np.clip(np.searchsorted(rec.t_target, rec.t), 0, len(rec.target) - 1)]
    changed = np.flatnonzero(np.any(np.abs(np.diff(target, axis=0)) > 1e-9, axis=1)) + 1
    goal = DISSERTATION_ALTITUDE_LOSS_M / 2
    numbers: dict[str, Any] = {
        "completed": result["reached"],
        "leg_starts_s": [float(rec.t[i]) for i in changed],
        "final_error": result["final_error"],
        "return": result["return"],
    }
    if len(changed) >= 2:
        fwd = slice(changed[0], changed[1])
        z = _S(rec.state, "z")
        dz = z[fwd] - z[changed[0]]  # + down: altitude lost
        numbers["altitude_loss_forward_leg_m"] = float(max(np.max(dz), 0.0))
        numbers["altitude_gain_forward_leg_m"] = float(max(-np.min(dz), 0.0))
        numbers["altitude_change_forward_leg_m"] = float(np.max(np.abs(dz)))
        # the descent: from its leg's start until the final box is first reached (then
        # the airship holds station for the rest of the mission's time)
        t_reached = result["time_to_reach_s"]
        end = (
            int(np.searchsorted(rec.t, t_reached - 1e-9)) + 1
            if t_reached is not None
            else len(rec.t)
        )
        descent = _E(rec.error, "dx")[changed[1] : max(end, changed[1] + 1)]
        numbers["x_error_max_descent_m"] = float(np.max(np.abs(descent)))
        # the drift the descent causes: beyond the x error it starts with (the leg begins
        # on entering the forward box, |dx| <= 0.5 m)
        numbers["x_drift_descent_m"] = max(
            numbers["x_error_max_descent_m"] - abs(float(descent[0])), 0.0
        )
        # why it drifts: the speed it enters the forward box with and how far it moves in
        # x while descending
        numbers["forward_box_entry_u_mps"] = float(_S(rec.state, "u")[changed[1]])
        numbers["forward_box_entry_dx_m"] = float(descent[0])
        numbers["x_moved_descent_m"] = float(np.max(np.abs(descent - descent[0])))
        # and over the whole last leg, the station keeping after the descent included
        numbers["x_error_max_last_leg_m"] = float(np.max(np.abs(_E(rec.error, "dx")[changed[1] :])))
        numbers["goal_met"] = (
            numbers["altitude_change_forward_leg_m"] <= goal
            and numbers["x_drift_descent_m"] <= goal
        )
    else:
        numbers["goal_met"] = False
    return numbers, target


PILOT_LABEL = "the synthetic pilot (reference)"


def _pilot_mission_3d(folder: Path, seed: int) -> tuple[dict[str, Any], Any]:
    """``sim.SyntheticPilot`` flies mission-3d as it flies a demonstration (until 10 s
    after the last box is reached, ``server.cli.demos.fly_demo``); (result, recording)."""
    from server.cli.demos import fly_demo
    from server.recording.reader import read_recording

    summary = fly_demo("mission-3d", folder, seed)
    rec = read_recording(summary["path"])
    e = rec.error[-1]
    return {
        "reached": summary["time_reached_s"] is not None,
        "time_to_reach_s": summary["time_reached_s"],
        "return": summary["return"],
        "final_error": {
            "dx": _E(e, "dx"),
            "dy": _E(e, "dy"),
            "dz": _E(e, "dz"),
            "dpsi_deg": math.degrees(_E(e, "dpsi")),
        },
    }, rec


def ch6_mission_3d(quick: bool, seed: int) -> CaseResult:
    """The 3D mission (Figs. 6.34-6.36) by the learner of the whole bundled set: altitude
    change on the forward leg and x drift in the descent against the dissertation's
    0.7 m (goal: at most half), for the synthetic pilot (reference), each learner
    variant of :data:`TIMINGS`, and (not ``quick``) the learner retrained after the
    pilot took its descent over (:func:`takeover_demonstration`)."""
    from sim import make_task

    res = CaseResult("ch6-mission-3d")
    res.numbers = {
        "dissertation_altitude_loss_m": DISSERTATION_ALTITUDE_LOSS_M,
        "goal_m": DISSERTATION_ALTITUDE_LOSS_M / 2,
    }
    demos = _demos()
    deg = 180.0 / math.pi
    Flyer = Callable[[Path], tuple[dict[str, Any], Any]]

    def learner_flies(make: Callable[[], AirshipLearner]) -> Flyer:
        return lambda tmp: _fly(make(), "mission-3d", tmp, "whole set")

    def with_params(params: dict[str, Any]) -> Callable[[], AirshipLearner]:
        return lambda: _trained(demos, **params)

    variants: list[tuple[str, Flyer]] = [
        (PILOT_LABEL, lambda tmp: _pilot_mission_3d(tmp, seed)),
        *[
            (label, learner_flies(with_params(params)))
            for label, params in (TIMINGS[:1] if quick else TIMINGS)
        ],
    ]
    if not quick:

        def after_takeover() -> AirshipLearner:
            demo, took_over_s = takeover_demonstration(
                _trained(demos), make_task("mission-3d"), TAKEOVER_LEG
            )
            res.numbers["takeover_demonstration"] = {
                "took_over_s": took_over_s,
                "duration_s": float(demo.t[-1] - demo.t[0]),
                "pilot_x_error_max_m": float(np.max(np.abs(_E(demo.error, "dx")))),
            }
            return _trained([*demos, demo])

        variants.append((TAKEOVER_LABEL, learner_flies(after_takeover)))
    for i, (label, fly) in enumerate(variants):
        with tempfile.TemporaryDirectory() as tmp:
            result, rec = fly(Path(tmp))
        numbers, target = _mission_3d_numbers(result, rec)
        res.numbers[label] = numbers
        res.figures.append(
            Figure(
                f"variant-{i}",
                f"3D mission, {label}: turn -30 deg, forward 7 m, descend 2 m (Figs. 6.34-6.36)",
                (
                    LinePanel(
                        "orientation",
                        "t (s)",
                        "deg",
                        (
                            Series.of("psi", rec.t, deg * _S(rec.state, "psi"), "b-"),
                            Series.of("theta", rec.t, deg * _S(rec.state, "theta"), "g-"),
                            Series.of("target psi", rec.t, deg * target[:, 3], "k:"),
                        ),
                    ),
                    LinePanel(
                        "position",
                        "t (s)",
                        "m",
                        (
                            Series.of("x", rec.t, _S(rec.state, "x"), "b-"),
                            Series.of("y", rec.t, _S(rec.state, "y"), "g-"),
                            Series.of("h = -z", rec.t, -_S(rec.state, "z"), "r-"),
                            Series.of("target x", rec.t, target[:, 0], "b:"),
                            Series.of("target h", rec.t, -target[:, 2], "r:"),
                        ),
                    ),
                    LinePanel(
                        "actions",
                        "t (s)",
                        "N, rad",
                        (
                            Series.of("T_M", rec.t_cmd, rec.cmd[:, 0], "b-"),
                            Series.of("mu", rec.t_cmd, rec.cmd[:, 1], "g-"),
                            Series.of("T_T", rec.t_cmd, rec.cmd[:, 2], "r-"),
                        ),
                    ),
                ),
            )
        )
        if "altitude_change_forward_leg_m" in numbers:
            res.notes.append(
                f"{label}: completed {numbers['completed']}; altitude change on the forward "
                f"leg {numbers['altitude_change_forward_leg_m']:.2f} m (lost "
                f"{numbers['altitude_loss_forward_leg_m']:.2f}, gained "
                f"{numbers['altitude_gain_forward_leg_m']:.2f}), x drift in the descent "
                f"{numbers['x_drift_descent_m']:.2f} m beyond its start error (it entered "
                f"the forward box at u = {numbers['forward_box_entry_u_mps']:.2f} m/s, dx = "
                f"{numbers['forward_box_entry_dx_m']:+.2f} m; largest |dx| while descending "
                f"{numbers['x_error_max_descent_m']:.2f} m, moved "
                f"{numbers['x_moved_descent_m']:.2f} m in x; largest |dx| over the whole "
                f"last leg {numbers['x_error_max_last_leg_m']:.2f} m); "
                "dissertation 0.7 m, goal <= 0.35 m"
            )
        else:
            res.notes.append(f"{label}: the mission did not get past the turn")
    return res


def ch6_selector(quick: bool, seed: int) -> CaseResult:
    """Action selection compared: the neighbour choice (the first step of Sec. 3.2.2,
    :class:`learner.airship.AirshipUnit`) against the quadratic fits of Sec. 3.2.1 on
    the same data (whole bundled set, two replay sweeps each), on the demonstrated
    waypoints: return over the demonstration's span, reached, longest hold."""
    res = CaseResult("ch6-selector")
    demos = _demos()
    cases = DEMONSTRATED[:1] if quick else DEMONSTRATED
    with tempfile.TemporaryDirectory() as tmp:
        for selector in ("neighbour", "quadratic"):
            learner = _trained(
                demos,
                replay_sweeps=2,
                longitudinal={"selector": selector},
                lateral={"selector": selector},
            )
            block: dict[str, Any] = {}
            for task_id, first, _ in cases:
                pilot_rec = _read_bundled(first)
                t_demo = float(pilot_rec.t[-1])
                result, rec = _fly(learner, task_id, Path(tmp), selector)
                block[task_id] = {
                    "return_in_window": _return_until(rec, t_demo),
                    "pilot_return": _return_until(pilot_rec, t_demo),
                    "reached": result["reached"],
                    "hold": _hold(rec),
                }
            res.numbers[selector] = block
    for task_id, _, _ in cases:
        n, q = res.numbers["neighbour"][task_id], res.numbers["quadratic"][task_id]
        res.notes.append(
            f"{task_id}: return {n['return_in_window']:.1f} (neighbour) vs "
            f"{q['return_in_window']:.1f} (quadratic), pilot "
            f"{n['pilot_return']:.1f}"
        )
    return res
