"""The ``ch6-practice`` case of `airship-studio reproduce`: practice that beats the pilot.

The default learner trained on the bundled demonstrations (returns-to-go
values) practises each demonstrated waypoint and ``mission-3d``
(:func:`learner.airship.practice.practise`); every return is a whole-task
return (Eq. 2.1 over the task's full duration), compared with the synthetic
pilot that demonstrated the task, flying the same whole task with the same
seed (``sim.fly``; the bundled demonstrations are cut 10 s after the box is
reached, the pilot's whole-task flight is not). Reported per task: the
pilot's return, the imitation learner's (before practice), the learning
curve (greedy return after each practice flight), the final return and its
margin over the pilot, the worst practice flight against the imitation
return, final errors; for ``mission-3d`` also the altitude change on the
forward leg and the x drift in the descent (``ch6-mission-3d``'s measures).
Besides practice: undemonstrated waypoints flown before practice (reached
and held 10 s within :data:`server.learning.missions.HOLD_TOL`), and the learner
trained on the bundled set plus four poor flights of waypoint-x+7.0 (a late,
noisy synthetic pilot) against the clean learner on that task.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from learner.airship import AirshipLearner, Demonstration
from learner.airship.practice import PracticeParams, fly, practise
from learner.case_studies import CaseResult, Figure, LinePanel, Series
from server.cli.reproduce_ch6 import UNDEMONSTRATED, _demos, _fly, _hold, _mission_3d_numbers

if TYPE_CHECKING:
    from sim import Task

#: the tasks practised (the demonstrated waypoints of ch6-demonstrated, and the 3D mission)
PRACTISED = ("waypoint-x+7.0", "waypoint-z-1.0", "waypoint-psi-45", "mission-3d")
#: practice flights per task (the goal allows at most 30)
FLIGHTS = 30
#: the poor pilot of the robustness check: reaction time (s) and stick noise (µs, 1 σ)
POOR_REACTION_S, POOR_NOISE_US = 3.0, 250.0
POOR_FLIGHTS = 4


def pilot_seed(task_id: str, seed: int) -> int:
    """The seed of the synthetic pilot that demonstrated ``task_id`` (``server.cli.demos``:
    the pilot of task i gets seed + i)."""
    from server.cli.demos import demo_tasks

    return seed + demo_tasks().index(task_id)


def poor_demonstration(task: Task, seed: int, duration_s: float = 60.0) -> Demonstration:
    """``task`` flown for ``duration_s`` by a late, noisy synthetic pilot (reaction
    :data:`POOR_REACTION_S`, stick noise :data:`POOR_NOISE_US`), as a demonstration."""
    from learner.airship.controller import error_row, state_row
    from sim import Airship, AirshipParams, SyntheticPilot, sticks_to_command

    p = AirshipParams()
    ship = Airship(p, dt=0.01)
    state = ship.reset()
    run = task.start(state)
    run.update(state)
    pilot = SyntheticPilot(task, seed=seed, params=p, reaction_s=POOR_REACTION_S)
    pilot.noise_us = POOR_NOISE_US
    t, rows, errors, t_cmd, cmds = [], [], [], [], []
    cmd = sticks_to_command(1000, 1500, 1500, p)
    for i in range(round(duration_s / 0.01)):
        if i % 2 == 0:  # the pilot acts at 50 Hz
            cmd = sticks_to_command(*pilot.act(state, run.pose), p)
            t_cmd.append(state.t)
            cmds.append((cmd.thrust_main, cmd.tilt, cmd.thrust_tail))
        state = ship.step(cmd)
        run.update(state)
        t.append(state.t)
        rows.append(state_row(state))
        errors.append(error_row(run.error(state)))
    return Demonstration(
        f"poor-{task.id}-{seed}",
        np.array(t),
        np.array(rows),
        np.array(errors),
        np.array(t_cmd),
        np.array(cmds),
        task.id,
    )


def _practised(
    learner: AirshipLearner, task_id: str, flights: int, seed: int, res: CaseResult
) -> AirshipLearner:
    """Practise one task; its numbers and its learning-curve figure into ``res``."""
    from sim import fly as pilot_fly
    from sim import make_task

    task = make_task(task_id)
    pilot = pilot_fly(
        task, seed=pilot_seed(task_id, seed) if task_id != "mission-3d" else seed
    ).return_
    practised, result = practise(learner, task, PracticeParams(flights=flights, seed=seed))
    final = result.curve[-1]
    worst = min(result.practice_returns)
    res.numbers[task_id] = {
        "pilot_return": pilot,
        "imitation_return": result.imitation_return,
        "imitation": result.imitation,
        "curve": result.curve,
        "practice_returns": result.practice_returns,
        "accepted": result.accepted,
        "final_return": final,
        "better_than_pilot_pct": 100.0 * (final - pilot) / abs(pilot),
        "worst_practice_return": worst,
        "worst_practice_over_imitation": worst / result.imitation_return,
        "curve_never_down": bool(np.all(np.diff([result.imitation_return, *result.curve]) >= 0)),
        "final": result.final,
        "wall_s": result.wall_s,
        "realtime_factor": result.realtime_factor,
    }
    n = np.arange(1, len(result.curve) + 1)
    res.figures.append(
        Figure(
            f"practice-{task_id}",
            f"{task_id}: greedy whole-task return after each practice flight",
            (
                LinePanel(
                    "learning curve",
                    "practice flight",
                    "whole-task return",
                    (
                        Series.of("learner (greedy)", n, result.curve, "b-o"),
                        Series.of("practice flight", n, result.practice_returns, "c."),
                        Series.of("pilot", n, np.full(n.size, pilot), "k--"),
                        Series.of(
                            "imitation (before practice)",
                            n,
                            np.full(n.size, result.imitation_return),
                            "r:",
                        ),
                    ),
                ),
            ),
        )
    )
    margin = res.numbers[task_id]["better_than_pilot_pct"]
    res.notes.append(
        f"{task_id}: pilot {pilot:.1f}, imitation {result.imitation_return:.1f}, after "
        f"{flights} practice flights {final:.1f} ({margin:+.1f} % vs the pilot); worst "
        f"practice flight {worst:.1f} "
        f"({worst / result.imitation_return:.2f} x the imitation return); reached "
        f"{result.final['reached']}"
    )
    return practised


def ch6_practice(quick: bool, seed: int) -> CaseResult:
    """The case of the module docstring (``quick``: two practice flights of one task)."""
    from sim import make_task

    res = CaseResult("ch6-practice")
    demos = _demos()
    learner = AirshipLearner()
    learner.train(demos)
    flights = 2 if quick else FLIGHTS
    for task_id in PRACTISED[:1] if quick else PRACTISED:
        practised = _practised(learner, task_id, flights, seed, res)
        if task_id == "mission-3d":
            with tempfile.TemporaryDirectory() as tmp:
                result, rec = _fly(practised, task_id, Path(tmp), "practised")
                numbers, _ = _mission_3d_numbers(result, rec)
            res.numbers[task_id]["mission"] = numbers
    if quick:
        return res
    with tempfile.TemporaryDirectory() as tmp:
        for spec in UNDEMONSTRATED:
            result, rec = _fly(learner, spec, Path(tmp), "undemonstrated")
            res.numbers.setdefault("undemonstrated", {})[result["task"]] = {
                "return": result["return"],
                "reached": result["reached"],
                "final_error": result["final_error"],
                "hold": _hold(rec),
            }
    task = make_task("waypoint-x+7.0")
    poor = [poor_demonstration(task, 100 + i) for i in range(POOR_FLIGHTS)]
    dirty = AirshipLearner()
    dirty.train([*demos, *poor])
    clean_flight, dirty_flight = fly(learner, task), fly(dirty, task)
    res.numbers["poor_demonstrations"] = {
        "pilot": {
            "reaction_s": POOR_REACTION_S,
            "noise_us": POOR_NOISE_US,
            "flights": POOR_FLIGHTS,
        },
        "clean_return": clean_flight.return_,
        "with_poor_return": dirty_flight.return_,
        "within_pct": 100.0
        * abs(dirty_flight.return_ - clean_flight.return_)
        / abs(clean_flight.return_),
        "with_poor_left_hangar_s": dirty_flight.left_hangar_s,
        "with_poor_left_out": dirty.info.get("left_out", []),
        "with_poor_final_error": dirty_flight.final_error,
    }
    res.notes.append(
        f"poor demonstrations: clean learner {clean_flight.return_:.1f}, with "
        f"{POOR_FLIGHTS} poor flights {dirty_flight.return_:.1f} "
        f"({res.numbers['poor_demonstrations']['within_pct']:.1f} % apart; left the "
        f"hangar: {dirty_flight.left_hangar_s is not None})"
    )
    return res
