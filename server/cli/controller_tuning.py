"""Tuning the feedback controller's gains (``sim.controller``) with CMA-ES, seeded.

Per task family (``sim.controller.FAMILIES``) the search runs over the
family's own gains (:data:`SEARCH`; the rest stay at the physics-derived
``hand_gains``), in log space around the hand gains (CMA-ES of the ``cma``
package, ``pip install airship-studio[tune]``, σ0 = ``SIGMA0`` in ln units,
population ``POPSIZE``, its seed), maximising the whole-task return of the
family's catalogue task (:data:`TUNED_ON`) with completion required: a flight
that does not end in its (last) box scores its return less
``INCOMPLETE_PENALTY`` per leg not done. The best flight's gains are written
to ``sim/controller_gains.json``:

    python -m server.cli.controller_tuning --flights 65 --seed 0 [--family waypoint-x ...]
    python -m server.cli.controller_tuning --flights 65 --seed 1 --family waypoint-x --warm

(``--warm``: a further round from the gains in the file; an entry's ``rounds`` lists
each round's seed, flights and wall time. Without it the mission starts from its axes'
waypoint families in the file, ``composed_start``, when all three are there.
``--checks``: each gain set must also end in the box of the family's other tasks,
:func:`family_checks`; ``--tracking``: scored on the tracking return, without a
mission's progress term.)
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from sim import CATALOGUE, make_task
from sim.controller import Gains, fly, hand_gains
from sim.controller import family as controller_family
from sim.tasks import Task

#: the catalogue task each family is tuned on (the issue's reference tasks)
TUNED_ON = {
    "waypoint-x": "waypoint-x+7.0",
    "waypoint-z": "waypoint-z-1.0",
    "waypoint-psi": "waypoint-psi-45",
    "mission": "mission-3d",
    "speed": "speed-r+0.10",
}
#: the gains each family's search moves
SEARCH = {
    "waypoint-x": ("k_x", "a_x", "v_x", "kv_x", "lead_s", "swing_deg", "k_z", "kv_z"),
    "waypoint-z": ("k_z", "a_z", "v_z", "kv_z", "lead_s", "swing_deg", "k_x", "kv_x"),
    "waypoint-psi": (
        "k_psi",
        "a_psi",
        "v_psi",
        "kv_psi",
        "lead_s",
        "pivot_m",
        "lateral",
        "k_x",
        "kv_x",
        "a_x",
        "v_x",
        "side",
        "side_u",
        "min_tail_N",
        "min_thrust_N",
        "swing_deg",
        "z_first",
        "hold",
    ),
    "mission": (
        "k_x",
        "a_x",
        "v_x",
        "kv_x",
        "k_z",
        "a_z",
        "v_z",
        "kv_z",
        "k_psi",
        "a_psi",
        "v_psi",
        "kv_psi",
        "lead_s",
        "pivot_m",
        "lateral",
        "side",
        "side_u",
        "swing_deg",
        "z_first",
        "ahead",
        "carry",
        "hold",
    ),
    "speed": (
        "k_x",
        "kv_x",
        "k_psi",
        "v_psi",
        "kv_psi",
        "lead_s",
        "pivot_m",
        "lateral",
        "steer",
        "side",
        "side_u",
    ),
}
SIGMA0 = 0.3  #: initial step of the search, ln units (±35 % of a gain)
POPSIZE = 8  #: flights per CMA-ES generation
INCOMPLETE_PENALTY = 1000.0  #: return units per leg not completed
START_FLOOR = 0.05  #: a gain that starts at 0 (off) starts the search here instead
GAINS_FILE = Path(__file__).resolve().parents[2] / "sim" / "controller_gains.json"


#: the mission family starts from its axes' tuned families: axis gains from each
AXES = {
    "waypoint-x": ("k_x", "a_x", "v_x", "kv_x", "lead_s", "swing_deg"),
    "waypoint-z": ("k_z", "a_z", "v_z", "kv_z"),
    "waypoint-psi": ("k_psi", "a_psi", "v_psi", "kv_psi", "pivot_m", "lateral"),
}


def composed_start(table: dict[str, Any]) -> Gains | None:
    """The mission's start: each axis's gains from its waypoint family in ``table``
    (the gains file's ``families``), the rest the hand gains; None unless all three are."""
    if not all(name in table for name in AXES):
        return None
    values = hand_gains().as_dict()
    for name, keys in AXES.items():
        values.update({k: table[name]["gains"][k] for k in keys})
    return Gains.from_dict(values)


def score(
    task_id: str,
    gains: Gains,
    checks: tuple[Task, ...] = (),
    tracking: bool = False,
    required: bool = True,
) -> tuple[float, float, int]:
    """(score, whole-task return, legs done) of one flight: the return (``tracking``: the
    tracking return, the reward's error terms without a mission's progress term) less
    ``INCOMPLETE_PENALTY`` per leg not done (a waypoint has one leg: its box at the end),
    and less it again for each of the ``checks`` tasks not ending in its box; without
    ``required`` (the unconstrained search) the return alone."""
    task = make_task(task_id)
    flight = fly(task, gains)
    ret = flight.tracking_return if tracking else flight.return_
    legs = len(task.spec["legs"]) if task.spec["kind"] == "mission" else 1
    done = legs if flight.reached else min(flight.legs_done, legs - 1)
    missed = sum(not fly(c, gains).reached for c in checks)
    penalty = INCOMPLETE_PENALTY * (legs - done + missed) if required else 0.0
    return ret - penalty, ret, done


#: the catalogue has one mission: the missions the mission family's gains must also
#: complete (a turn's box then a way along the new heading: the sway after a turn),
#: none of them the tests' undemonstrated missions
MISSION_CHECKS = (
    {"kind": "mission", "legs": [{"climb_m": -1.0}, {"turn_deg": -90.0}, {"forward_m": 6.0}]},
    {"kind": "mission", "legs": [{"forward_m": 5.0}, {"turn_deg": 60.0}, {"climb_m": 1.5}]},
    {"kind": "mission", "legs": [{"climb_m": 1.5}, {"turn_deg": -75.0}, {"forward_m": 8.0}]},
    # backing up after a descent and a turn: beyond the tilt range, the ducts once
    # pushed down at the end stop for a box above and flew into the floor
    {"kind": "mission", "legs": [{"climb_m": -1.5}, {"turn_deg": 75.0}, {"forward_m": -6.0}]},
)


def family_checks(family: str) -> tuple[Task, ...]:
    """The catalogue tasks of ``family`` other than the one it is tuned on; for the
    mission family :data:`MISSION_CHECKS`."""
    if family == "mission":
        return tuple(make_task(spec) for spec in MISSION_CHECKS)
    return tuple(
        task for tid, task in CATALOGUE.items() if controller_family(task) == family
        and tid != TUNED_ON[family]
    )  # fmt: skip


@dataclass
class TuneResult:
    """One family's search: the best gains, their score and return, the start's,
    the flights flown (each gain set's flight and its ``checks``') and the wall time (s)."""

    family: str
    task: str
    seed: int
    gains: Gains
    score: float
    return_: float
    start_return: float
    flights: int
    wall_s: float
    checks: tuple[Task, ...] = ()
    tracking: bool = False

    def as_entry(self) -> dict[str, Any]:
        entry = {
            "gains": self.gains.as_dict(),
            "tuned_on": self.task,
            "seed": self.seed,
            "flights": self.flights,
            "return": self.return_,
            "start_return": self.start_return,
            "wall_s": round(self.wall_s, 1),
        }
        if self.checks:
            entry["checks"] = [task.id for task in self.checks]
        if self.tracking:
            entry["objective"] = "tracking"
        return entry


def tune(
    family: str,
    flights: int,
    seed: int = 0,
    start: Gains | None = None,
    progress: Callable[[int, float], None] | None = None,
    popsize: int = POPSIZE,
    checks: tuple[Task, ...] = (),
    tracking: bool = False,
    sigma0: float = SIGMA0,
    required: bool = True,
) -> TuneResult:
    """CMA-ES over ``SEARCH[family]`` for ``flights`` flights (the first is the start,
    ``start`` or the hand gains), ``popsize`` flights a generation, each gain set also
    flying the ``checks`` tasks, scored on the return or the ``tracking`` return
    (:func:`score`; completion ``required`` or not), the first step ``sigma0`` (ln units);
    deterministic for a seed."""
    import cma  # the [tune] extra

    if family not in SEARCH:
        raise ValueError(f"family {family!r} is not tuned; tuned: {', '.join(SEARCH)}")
    if not sigma0 > 0.0:
        raise ValueError(f"sigma0 must be > 0, got {sigma0}")
    if popsize < 2:
        raise ValueError(f"popsize must be >= 2, got {popsize}")
    if flights < 1 + popsize:
        raise ValueError(f"flights must be >= {1 + popsize} (the start and one generation)")
    wall = time.perf_counter()
    task_id, names = TUNED_ON[family], SEARCH[family]
    base = start if start is not None else hand_gains()
    x0 = np.log([max(getattr(base, n), START_FLOOR) for n in names])

    def gains_of(x: np.ndarray) -> Gains:
        return replace(base, **{n: float(math.exp(v)) for n, v in zip(names, x, strict=True)})

    best_score, best_return, _ = score(task_id, base, checks, tracking, required)
    start_return, best = best_return, base
    done = 1
    es = cma.CMAEvolutionStrategy(x0, sigma0, {"popsize": popsize, "seed": seed + 1, "verbose": -9})
    while done + popsize <= flights:
        xs = es.ask()
        costs = []
        for x in xs:
            g = gains_of(np.asarray(x))
            s, ret, _ = score(task_id, g, checks, tracking, required)
            costs.append(-s)
            if s > best_score:
                best_score, best_return, best = s, ret, g
        es.tell(xs, costs)
        done += popsize
        if progress is not None:
            progress(done, best_return)
    return TuneResult(
        family,
        task_id,
        seed,
        best,
        best_score,
        best_return,
        start_return,
        done * (1 + len(checks)),
        time.perf_counter() - wall,
        checks,
        tracking,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=64, help="flights per family")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--popsize", type=int, default=POPSIZE, help="flights a generation")
    parser.add_argument(
        "--sigma", type=float, default=SIGMA0, help="the search's first step, ln units"
    )
    parser.add_argument(
        "--checks",
        action="store_true",
        help="each gain set must also end in the box of the family's other tasks "
        "(its other catalogue tasks; the mission family's MISSION_CHECKS)",
    )
    parser.add_argument(
        "--tracking",
        action="store_true",
        help="maximise the tracking return (without a mission's progress term: the "
        "reward of the issue's table) rather than the return",
    )
    parser.add_argument("--family", choices=tuple(SEARCH), action="append")
    parser.add_argument("--out", type=Path, default=GAINS_FILE)
    parser.add_argument(
        "--warm",
        action="store_true",
        help="start from the family's gains in --out (a further round)",
    )
    args = parser.parse_args(argv)
    table = json.loads(args.out.read_text()) if args.out.exists() else {"families": {}}
    for name in args.family or tuple(SEARCH):

        def progress(n: int, best: float, name: str = name) -> None:
            print(f"{name}: {n} flights, best return {best:.1f}", flush=True)

        before = table["families"].get(name) if args.warm else None
        start = None if before is None else Gains.from_dict(before["gains"])
        if start is None and name == "mission":
            start = composed_start(table["families"])
        checks = family_checks(name) if args.checks else ()
        result = tune(
            name,
            args.flights,
            args.seed,
            start,
            progress,
            args.popsize,
            checks,
            args.tracking,
            args.sigma,
        )
        entry = result.as_entry()
        if before is not None:  # the rounds so far, each (seed, flights, wall s)
            rounds = before.get("rounds", [[before["seed"], before["flights"], before["wall_s"]]])
            entry["rounds"] = [*rounds, [args.seed, result.flights, round(result.wall_s, 1)]]
            entry["flights"] = sum(r[1] for r in entry["rounds"])
            entry["wall_s"] = round(sum(r[2] for r in entry["rounds"]), 1)
            if before.get("objective") == entry.get("objective"):
                entry["start_return"] = before["start_return"]
        table["families"][name] = entry
        print(json.dumps({name: result.as_entry()}), flush=True)
        args.out.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
