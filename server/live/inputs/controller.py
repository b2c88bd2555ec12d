"""The tuned feedback controller as a pilot aid: it flies the live task, a pilot takes over.

The controller (``sim.controller.FeedbackController``, the task family's
shipped gains) flies through the same stick path as the learner, deciding
every 0.2 s, so a pilot can watch what good flying of the current task looks
like; the moment a stick of the takeover input leaves neutral by more than
``server.live.autonomy.TAKEOVER_US`` the pilot has the airship, and the rest of the
flight is recorded as a new pilot demonstration (``took_over_from``), as with
a learner (``server.live.autonomy``). The controller's own recording has session
``source`` ``controller``, so training never takes it for a pilot's.

Started by ``POST /api/flight/start`` with ``"input": "controller"`` and
``"takeover": <input>``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from server.live.inputs.learner import LearnerSource

if TYPE_CHECKING:
    from server.live.service import LiveFlight
    from sim import Task


class ControllerSource(LearnerSource):
    """Sticks from the feedback controller flying ``task`` with its family's gains."""

    name = "controller"

    def __init__(self, task: Any, params: Any = None) -> None:
        from sim.controller import FeedbackController, family, family_gains

        super().__init__(FeedbackController(family_gains(family(task)), params, task), params)


def start_controller(
    flight: LiveFlight, task: Task, takeover_input: str, pilot: str = ""
) -> str | None:
    """Start a live flight of ``task`` flown by the controller with ``takeover_input``
    watching; returns the controller's recording id.

    Raises ``InputUnavailable`` / ``FlightConflict`` as
    :meth:`server.live.service.LiveFlight.start_flight`, before anything changed.
    """
    from server.live.autonomy import start_with_takeover

    first = ControllerSource(task, flight.params)
    return start_with_takeover(flight, task, first, takeover_input, pilot, "controller")
