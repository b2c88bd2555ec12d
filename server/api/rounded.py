"""The API's JSON numbers rounded as people read them (DESIGN.md §5): returns to 0.01, times
to 0.01 s. The values kept in memory, in recordings and in learners are not rounded.

Rounded, at any depth of a response body (a job's events too), where a float sits under:

- a return: the key ``return`` or one ending in ``_return``, or a list under ``curve``
  or ``practice_returns``, to :data:`RETURN_DECIMALS`;
- a time: the key ``t`` or one ending in ``_s`` (``t_s``, ``duration_s``,
  ``time_to_reach_s``, …), or a list under such a key, to :data:`TIME_DECIMALS`.

``params`` and ``sim_params`` are echoed as given (a parameter is not a measurement).
"""

from __future__ import annotations

import json
from typing import Any

from fastapi.responses import JSONResponse

RETURN_DECIMALS = 2
TIME_DECIMALS = 2
#: keys whose lists are returns
_RETURN_LISTS = frozenset({"curve", "practice_returns"})
#: subtrees left as they are
_VERBATIM = frozenset({"params", "sim_params"})


def _decimals(key: str) -> int | None:
    """The decimals of the numbers under ``key``, or None (module docstring)."""
    if key == "return" or key.endswith("_return") or key in _RETURN_LISTS:
        return RETURN_DECIMALS
    if key == "t" or key.endswith("_s"):
        return TIME_DECIMALS
    return None


def _round(value: Any, decimals: int | None) -> Any:
    if isinstance(value, float):
        return value if decimals is None else round(value, decimals)
    if isinstance(value, dict):
        return {
            k: v if k in _VERBATIM else _round(v, _decimals(k) if isinstance(k, str) else None)
            for k, v in value.items()
        }
    if isinstance(value, list | tuple):
        return [_round(v, decimals) for v in value]
    return value


def rounded(content: Any) -> Any:
    """``content`` (JSON-able) with its returns and times rounded (module docstring)."""
    return _round(content, None)


def dumps(content: Any) -> str:
    """``json.dumps`` of :func:`rounded` ``content`` (the job events' lines)."""
    return json.dumps(rounded(content))


class RoundedJSONResponse(JSONResponse):
    """The API's response class: :func:`rounded` JSON."""

    def render(self, content: Any) -> bytes:
        return super().render(rounded(content))
