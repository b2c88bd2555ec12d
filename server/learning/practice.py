"""`airship-studio practice` and ``POST /api/learners/{id}/practice``: a learner practises a task.

The practice stage (:mod:`learner.airship.practice`) in the simulator, headless
and faster than real time: practice flights with held exploratory offsets,
value updates, and an acceptance test that keeps a change only if the greedy
flight's whole-task return improves. The practised learner is saved as a new
learner whose ``parent_id`` is the learner it started from (DESIGN.md §5).

Result: ``learner_id`` (the new learner), ``parent_id``, ``task``,
``imitation_return`` (the greedy return before practice), ``curve`` (the greedy
return after each flight), ``practice_returns``, ``accepted``, ``final`` (the
final greedy flight: return, reached, final error, left_hangar_s), ``wall_s``
and ``realtime_factor``. Progress events carry ``data`` = {``imitation_return``,
``curve``, ``practice_returns``} so far.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from server.learning.jobs import JobRequestError

Progress = Callable[..., None]


def check_request(
    learners_dir: Path, learner_id: str, task_ref: Any, params: dict[str, Any]
) -> tuple[Any, Any]:
    """Validate a practice request; (``sim.Task``, ``PracticeParams``). Raises
    JobRequestError (404: unknown learner or task id; 422: bad spec or parameters)."""
    from learner.airship.practice import PracticeParams
    from server.learning.missions import check_request as check_mission

    task = check_mission(learners_dir, learner_id, task_ref)
    kwargs: dict[str, Any] = {k: tuple(v) if k == "window_s" else v for k, v in params.items()}
    try:
        practice = PracticeParams(**kwargs)
    except (TypeError, ValueError) as exc:
        raise JobRequestError(f"bad practice parameters: {exc}") from None
    return task, practice


def run_practice(
    learners_dir: Path,
    learner_id: str,
    task_ref: Any,
    params: dict[str, Any],
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Check, load, practise and save; returns the result of the module docstring."""
    from learner.airship.practice import PracticeResult, practise
    from server.learning.training import load_learner, save_learner

    task, practice_params = check_request(learners_dir, learner_id, task_ref, params)
    learner = load_learner(learners_dir, learner_id)

    def report(fraction: float, message: str, so_far: PracticeResult) -> None:
        if progress is not None:
            progress(
                0.99 * fraction,
                message,
                {
                    "imitation_return": so_far.imitation_return,
                    "curve": list(so_far.curve),
                    "practice_returns": list(so_far.practice_returns),
                },
            )

    practised, result = practise(learner, task, practice_params, report)
    practised.info.update(
        parent_id=learner_id, created_at=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    )
    new_id = save_learner(learners_dir, practised, "practised")
    if progress is not None:
        progress(1.0, f"saved learner {new_id}", None)
    return {"learner_id": new_id, "parent_id": learner_id, **result.as_dict()}


def practice_job(
    ctx: Any, learners_dir: str, learner_id: str, task: Any, params: dict[str, Any]
) -> dict[str, Any]:
    """Job-runner entry (``server.learning.jobs``)."""
    return run_practice(Path(learners_dir), learner_id, task, params, ctx.progress)


# ---- CLI -------------------------------------------------------------------------------------


def configure(parser: argparse.ArgumentParser) -> None:
    from server.settings import add_folder_arguments

    parser.add_argument("learner", help="learner id (see `airship-studio train`)")
    parser.add_argument("task", help="task id (e.g. waypoint-x+7.0) or a JSON task spec")
    parser.add_argument("--flights", type=int, default=30, help="practice flights (1-200)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the exploration draws")
    add_folder_arguments(parser, "the studio's recordings folder (locates the learners)")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from server.learning.missions import cli_task

    params = {"flights": args.flights, "seed": args.seed}
    task_ref = cli_task(
        args,
        "practice",
        lambda task: check_request(args.learners_dir, args.learner, task, params),
    )
    if task_ref is None:
        return 2
    with tqdm(
        total=args.flights,
        unit="flight",
        bar_format="{l_bar}{bar}| {n:.0f}/{total} {elapsed} {postfix}",
    ) as bar:

        def progress(f: float, msg: str, data: dict[str, Any] | None) -> None:
            if data is not None:
                bar.n = min(len(data["curve"]), args.flights)
            bar.set_postfix_str(msg[:70])

        result = run_practice(args.learners_dir, args.learner, task_ref, params, progress)
    print(
        json.dumps(
            {
                k: result[k]
                for k in (
                    "learner_id",
                    "parent_id",
                    "task",
                    "imitation_return",
                    "curve",
                    "final",
                    "wall_s",
                    "realtime_factor",
                )
            },
            indent=1,
        )
    )
    return 0
