"""``/api/learners``: the trained learners and their summaries (DESIGN.md §5).

A summary: ``id``, ``created_at``, ``recordings`` (what it was trained on),
``dataset_sizes`` and ``transitions`` per unit, ``replay_change`` (the
action-replay convergence curve), ``train_s`` and ``params``.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException

from server.deps import SettingsDep
from server.routes.errors import errors
from server.routes.recordings import IdPath
from server.training import describe_learner, list_learners

router = APIRouter(prefix="/api/learners", tags=["learners"])


@router.get("")
def get_learners(settings: SettingsDep) -> list[dict[str, Any]]:
    """Every trained learner, oldest first."""
    return list_learners(settings.learners_dir)


@router.get("/{learner_id}", responses=errors(400, 404))
def get_learner(learner_id: IdPath, settings: SettingsDep) -> dict[str, Any]:
    """One learner's summary (404 if there is none)."""
    try:
        return describe_learner(settings.learners_dir, learner_id)
    except ValueError as exc:
        raise HTTPException(400, str(exc)) from None
    except FileNotFoundError:
        raise HTTPException(404, f"no learner with id {learner_id!r}") from None
