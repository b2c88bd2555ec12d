"""What the live flight refuses, by the HTTP status the API gives it (DESIGN.md §5);
:class:`server.live.flight.FlightConflict` (409) is the flight loop's own."""


class NotFound(LookupError):
    """Something a request names does not exist (HTTP 404)."""


class TaskNotFound(NotFound):
    """An unknown catalogue id (HTTP 404)."""


class LearnerNotFound(NotFound):
    """No saved learner has the id (HTTP 404)."""


class InputUnavailable(RuntimeError):
    """The chosen input cannot fly now (e.g. no serial port configured; HTTP 409)."""
