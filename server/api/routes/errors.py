"""The error responses of the API in its OpenAPI document (DESIGN.md §5).

Every error body is ``{"detail": ...}``: a string naming the problem, or for
a 422 of FastAPI's request validation its list of errors. A route lists its
own codes with :func:`errors`; ``server.api.app`` adds those of the request guard
and the token to every route.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field


class ErrorOut(BaseModel):
    """An error: what is wrong, in words (a validation 422: the list of errors)."""

    detail: str | list[dict[str, Any]] = Field(
        description="the problem, named; request validation: FastAPI's list of errors"
    )


#: what each error code means in this API
MEANING = {
    400: "malformed id, or a Host this studio does not serve (DNS rebinding)",
    401: "off localhost: no or a wrong bearer token",
    403: "a state change from another site's page (Origin, Sec-Fetch-Site)",
    404: "no such recording, job, learner or task",
    409: "not allowed in the current state (flying, replaying, id taken)",
    413: "body too large",
    415: "a form or text/plain body: send application/json",
    422: "malformed or unusable input, named in detail (NaN/Infinity included)",
    503: "this server runs without the part needed (studio, job runner)",
}


def errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    """``responses=`` entries of a route for these error codes."""
    return {code: {"model": ErrorOut, "description": MEANING[code]} for code in codes}
