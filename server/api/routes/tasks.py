"""``GET /api/tasks`` — the task catalogue (DESIGN.md §5; Ch. 6.1.1, 6.1.2, 6.3)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from fastapi import APIRouter
from pydantic import BaseModel

if TYPE_CHECKING:
    from sim import Task

router = APIRouter(prefix="/api", tags=["tasks"])


class TaskOut(BaseModel):
    id: str
    spec: dict[str, Any]
    description: str
    duration_s: float


def task_out(task: Task) -> TaskOut:
    return TaskOut(
        id=task.id,
        spec=dict(task.spec),
        description=task.description,
        duration_s=float(task.duration_s),
    )


@router.get("/tasks")
def list_tasks() -> list[TaskOut]:
    """Every catalogue task: ``[{"id", "spec", "description", "duration_s"}]``."""
    from sim import CATALOGUE

    return [task_out(task) for task in CATALOGUE.values()]
