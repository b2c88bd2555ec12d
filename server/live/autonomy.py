"""Live autonomy with takeover (Ch. 1.2.6 "reengaging the expert").

A trained learner flies the live airship in the studio (real time, through
the same stick path as a pilot, learning as it flies). The moment the pilot
moves a stick of the chosen input (sliders, serial RC or ``api``) beyond
:data:`TAKEOVER_US` from neutral, the pilot has the airship for the rest of
the flight: the learner's recording (source ``learner``, with its
``learner_id``) ends there and what the pilot flies from that instant is
recorded as a new pilot demonstration (``took_over_from`` names the learner's
recording), ready for ``POST /api/training``.

Started by ``POST /api/flight/start`` with ``"input": "learner"``,
``"learner": <id>`` and ``"takeover": <input>``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from server.live.inputs.learner import LearnerSource, TakeoverSource

if TYPE_CHECKING:
    from learner.airship import AirshipLearner
    from server.live.service import LiveFlight
    from sim import AirshipParams, Task

#: how far (µs) a pilot stick must leave neutral to take over (a quarter of a stick's
#: half travel; RC sticks rest within a few µs of neutral)
TAKEOVER_US = 50


def start_autonomy(
    flight: LiveFlight,
    task: Task,
    learner: AirshipLearner,
    learner_id: str,
    takeover_input: str,
    pilot: str = "",
) -> str | None:
    """Start a live flight of ``task`` flown by ``learner`` (saved as ``learner_id``) with
    ``takeover_input`` watching; returns the learner's recording id.

    Raises ``InputUnavailable`` / ``FlightConflict`` as
    :meth:`server.live.service.LiveFlight.start_flight` — before anything changed.
    """
    loop = flight.loop
    if loop.mode != "idle":  # the 409 and 4xx of start_with_takeover before the warm-up
        raise loop.conflict("start a flight")
    flight.source(takeover_input)
    warm_up_learner(learner, task, flight.params)
    first = LearnerSource(learner.controller(learn=True), flight.params)
    meta = {"learner_id": learner_id}
    return start_with_takeover(
        flight, task, first, takeover_input, pilot, f"learner {learner_id}", meta
    )


def warm_up_learner(learner: AirshipLearner, task: Task, params: AirshipParams | None) -> None:
    """Two decisions of a throwaway copy of ``learner`` learning as it flies, at the task's
    start: whatever of the learner's compiled (numba) code its live decisions need is
    compiled or loaded here, on the caller's thread before the flight starts (on a cold
    cache, tens of seconds), not on the physics thread during the flight."""
    from sim import Airship

    state = Airship(params).reset()
    error = task.start(state).error(state)
    controller = learner.copy().controller(learn=True, sim_params=params)
    controller.sticks(0.0, state, error)
    controller.sticks(learner.params.decision_period_s, state, error)  # closes a period


def start_with_takeover(
    flight: LiveFlight,
    task: Task,
    first: LearnerSource,
    takeover_input: str,
    pilot: str,
    label: str,
    meta: dict[str, str] | None = None,
) -> str | None:
    """Start a live flight of ``task`` flown by ``first`` until a stick of ``takeover_input``
    leaves neutral by more than :data:`TAKEOVER_US`; from then on the pilot (named ``pilot``,
    or after the input) flies, recorded anew. Returns the first recording's id
    (``label``, ``meta``: its session's pilot and metadata)."""
    from server.live.inputs.base import NEUTRAL_STICKS_US, StickSource

    pilot_source = flight.source(takeover_input)
    if isinstance(pilot_source, StickSource):
        pilot_source.set_sticks(*NEUTRAL_STICKS_US)  # the first flier starts with the sticks idle
    loop = flight.loop

    def took_over(t_s: float) -> None:
        loop.handover(pilot_source.name, pilot or f"{pilot_source.name} pilot")

    source = TakeoverSource(first, pilot_source, TAKEOVER_US, on_takeover=took_over)
    return loop.start(task, source, label, meta=meta)
