"""Bench rows of the tuned feedback controller (sim/controller.py).

- ``controller flight``: wall time of ``sim.controller.fly`` of waypoint ψ = −45°
  (120 s, 12 000 physics steps, 600 decisions), one compiled call
  (``sim.controller_kernel.fly_kernel``), best of 3. Baseline, same run: the same
  flight through the Python stick path (``fly(task, policy=FeedbackController(...))``,
  ``FlightStepper`` a decision period at a time, the way ``fly`` flew it before);
  ratio = baseline / value.
- ``controller flight vs bare simulator``: the same time against the bare physics,
  ``Airship.advance`` of the same 12 000 steps under one held command, best of 3;
  goal: within 2× of it (ratio ≥ 0.5).
- ``controller tuning``: wall time of :func:`server.cli.controller_tuning.tune` of
  one family, waypoint-psi, for a fixed budget of 65 flights (the start and eight
  CMA-ES generations of 8; ``--quick``: 17, two), from the hand gains. Baseline,
  same run: the synthetic pilot flying as many whole tasks (``sim.fly``, one timed,
  times the flights); ratio = baseline / value.
- ``controller tuning rate``: flights per wall second of that search, against
  the pilot's; ratio = value / baseline. The note gives the start's and the
  best return.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from server.cli.benchmarks import BenchRow

FAMILY = "waypoint-psi"


def _best_of(n: int, run: Callable[[], object]) -> float:
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return best


def rows(quick: bool) -> list[BenchRow]:
    from server.cli.controller_tuning import POPSIZE, TUNED_ON, tune
    from sim import make_task
    from sim.airship import Airship, Command
    from sim.controller import FeedbackController, family_gains, fly
    from sim.pilot import fly as pilot_fly

    task = make_task(TUNED_ON[FAMILY])
    gains = family_gains(FAMILY)
    steps = round(task.duration_s / 0.01)
    ship = Airship()
    fly(task)  # compiled and warm
    flight_s = _best_of(3, lambda: fly(task))
    python_s = _best_of(1 if quick else 2, lambda: fly(task, policy=FeedbackController(gains)))

    def bare() -> None:
        ship.reset()
        ship.advance(Command(0.2, 0.3, 0.01), steps)

    bare()
    bare_s = _best_of(3, bare)
    flight_note = f"{task.id}: {steps} steps, {steps // 20} decisions"

    flights = 1 + POPSIZE * (2 if quick else 8)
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
            "controller flight",
            flight_s,
            "s",
            "Python stick path",
            python_s,
            note=flight_note,
        ),
        BenchRow(
            "controller",
            "controller flight vs bare simulator",
            flight_s,
            "s",
            "Airship.advance, same steps",
            bare_s,
            goal="ratio >= 0.5",
            met=bare_s / flight_s >= 0.5,
            note=flight_note,
        ),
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
