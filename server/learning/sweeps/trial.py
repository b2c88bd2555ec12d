"""One trial of a sweep: train a learner with the trial's parameters, practise, fly the tasks.

A trial (:func:`run_trial`) trains a learner from the pilot recordings with
the trial's parameters, practises each task ``practice.flights`` times per
seed when asked (:func:`learner.airship.practice.practise`), and flies each
task greedily: its score is the mean whole-task return (Eq. 2.1) over tasks ×
seeds (higher is better), with the share reached and each task's return.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from learner.airship.params import AirshipLearnerParams
from server.learning.sweeps.params import learner_params, practice_params
from server.recording import store

#: the score of a trial (higher is better)
METRIC = "return"


def read_demonstrations(recordings_dir: Path, ids: Sequence[str] | None) -> list[Any]:
    """The trials' training data: the named pilot recordings, or every pilot one."""
    from server.learning.training import load_demonstration, pilot_recording_ids

    chosen = list(ids) if ids is not None else pilot_recording_ids(recordings_dir)
    return [load_demonstration(store.recording_path(recordings_dir, i)) for i in chosen]


def run_trial(
    config: dict[str, Any],
    demos: Sequence[Any],
    tasks: Sequence[Any],
    seeds: Sequence[int] = (0,),
    practice: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train with ``config``'s parameters, practise and fly each task (the module doc).

    Returns ``return`` (mean whole-task return over tasks × seeds), ``reached``
    (the share of those flights in the final box at the end), ``return:<task>``
    (each task's mean over seeds) and ``wall_s``."""
    from learner.airship import AirshipLearner
    from learner.airship.practice import PracticeParams, fly, practise
    from sim import make_task

    t0 = time.perf_counter()
    learner = AirshipLearner(AirshipLearnerParams.from_dict(learner_params(config)))
    learner.train(list(demos))
    p = practice_params(practice or {}, config)
    flights = int(p.pop("flights", 0))
    returns: dict[str, list[float]] = {}
    reached = []
    for ref in tasks:
        task = make_task(ref)
        for seed in seeds if flights else seeds[:1]:
            if flights:
                _, result = practise(learner, task, PracticeParams(flights=flights, seed=seed, **p))
                ret, hit = result.final["return"], result.final["reached"]
            else:
                flight = fly(learner, task)
                ret, hit = flight.return_, flight.reached
            returns.setdefault(task.id, []).append(float(ret))
            reached.append(bool(hit))
    every = [r for rs in returns.values() for r in rs]
    return {
        METRIC: sum(every) / len(every),
        "reached": sum(reached) / len(reached),
        **{f"return:{k}": sum(v) / len(v) for k, v in returns.items()},
        "wall_s": time.perf_counter() - t0,
    }


class TrialWorker:
    """Trials one after another in one process (a sweep's Ray actor): the pilot recordings,
    tasks, seeds and practice given once, :meth:`run` each trial's config."""

    def __init__(
        self,
        demos: Sequence[Any],
        tasks: Sequence[Any],
        seeds: Sequence[int],
        practice: dict[str, Any] | None,
    ) -> None:
        self.demos, self.tasks, self.seeds, self.practice = demos, tasks, seeds, practice

    def run(self, config: dict[str, Any]) -> dict[str, Any]:
        """:func:`run_trial` of ``config``."""
        return run_trial(config, self.demos, self.tasks, self.seeds, self.practice)


def metrics(result: dict[str, Any]) -> dict[str, Any]:
    """A trial's own metrics (the keys :func:`run_trial` returns)."""
    return {
        k: v
        for k, v in result.items()
        if k in (METRIC, "reached", "wall_s") or k.startswith("return:")
    }
