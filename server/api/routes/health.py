"""``GET /api/health`` — the only endpoint open without the token (DESIGN.md §5)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from fastapi import APIRouter
from pydantic import BaseModel

router = APIRouter(prefix="/api", tags=["health"])


class Health(BaseModel):
    status: str
    version: str


def package_version() -> str:
    try:
        return version("airship-studio")
    except PackageNotFoundError:  # running from an uninstalled tree
        return "0+unknown"


@router.get("/health")
def health() -> Health:
    """Liveness: ``{"status": "ok", "version": ...}``."""
    return Health(status="ok", version=package_version())
