"""Bench rows of the tuned feedback controller (sim/controller.py).

- ``controller tuning``: wall time of :func:`server.cli.controller_tuning.tune` of
  one family, waypoint-psi (its task waypoint ψ = −45°, 120 s), for a fixed
  budget of 17 flights (the start and two CMA-ES generations of 8; ``--quick``:
  9, one generation), from the hand gains. Baseline, same run: the synthetic
  pilot flying as many whole tasks (``sim.fly``, one timed, times the flights);
  ratio = baseline / value.
- ``controller tuning rate``: flights per wall second of that search, against
  the pilot's; ratio = value / baseline. The note gives the start's and the
  best return.
"""

from __future__ import annotations

import time

from server.cli.benchmarks import BenchRow

FAMILY = "waypoint-psi"


def rows(quick: bool) -> list[BenchRow]:
    from server.cli.controller_tuning import POPSIZE, TUNED_ON, tune
    from sim import make_task
    from sim.pilot import fly as pilot_fly

    flights = 1 + POPSIZE * (1 if quick else 2)
    task = make_task(TUNED_ON[FAMILY])
    pilot_fly(task, seed=0)  # compiled and warm, as the tuning's first flight is not
    t0 = time.perf_counter()
    pilot_fly(task, seed=0)
    pilot_s = (time.perf_counter() - t0) * flights
    result = tune(FAMILY, flights, seed=0)
    note = (
        f"{flights} flights of {task.id}; return {result.start_return:.2f} (hand gains) "
        f"-> {result.return_:.2f}"
    )
    return [
        BenchRow(
            "controller",
            f"controller tuning {FAMILY}",
            result.wall_s,
            "s",
            f"{flights} pilot flights",
            pilot_s,
            note=note,
        ),
        BenchRow(
            "controller",
            "controller tuning rate",
            result.flights / result.wall_s,
            "flights/s",
            "pilot",
            flights / pilot_s,
            note=note,
            higher_is_better=True,
        ),
    ]
