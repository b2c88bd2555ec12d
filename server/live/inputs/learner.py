"""The learner as a pilot: an :class:`InputSource` flown by an airship learner.

The learner acts through the same path as a human pilot (Ch. 5.3.2): the
:class:`learner.airship.AirshipController` turns its command into RC stick
pulse widths (decisions, hold/apply timing and learning as it flies are
its), and those become the applied command with ``sim.sticks_to_command`` —
exactly what an RC frame of the same sticks would give.

:class:`TakeoverSource` lets the learner fly the live airship while a pilot
watches: the moment a pilot stick leaves neutral by more than a threshold,
the pilot has the airship for the rest of the flight (Ch. 1.2.6,
"reengaging the expert").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from server.live.inputs.base import NEUTRAL_STICKS_US, DeviceFreeSource, InputSource, PilotInput

if TYPE_CHECKING:
    from sim import AirshipParams, AirshipState, TargetPose
    from sim.flight_step import Block


class LearnerSource(DeviceFreeSource):
    """Sticks from a learner controller.

    Args:
        controller: a :class:`learner.airship.AirshipController`.
        params: ``sim.AirshipParams`` of the stick tables (default ``AirshipParams()``).
    """

    name = "learner"

    def __init__(self, controller: Any, params: AirshipParams | None = None) -> None:
        self.controller = controller
        self.params = params
        self._decisions = -1

    def read(self, now_s: float, state: AirshipState, pose: TargetPose) -> PilotInput:
        """The learner's sticks for ``state`` against the box ``pose``; ``fresh`` on decisions."""
        from sim import task_error

        main_us, tilt_us, tail_us = self.controller.sticks(now_s, state, task_error(state, pose))
        fresh = self.controller.decisions != self._decisions
        self._decisions = self.controller.decisions
        return PilotInput.from_sticks(
            now_s,
            self.name,
            (main_us, tilt_us, tail_us),
            self.params,
            link_ok=self._connected,
            fresh=fresh,
        )

    def held_steps(self, steps: int, dt: float) -> int:
        """How many physics steps of ``dt`` s the sticks just read hold, from the step
        that starts after ``steps`` steps (the controller's ``held_steps``)."""
        return int(self.controller.held_steps(steps, dt))

    def flown(self, block: Block) -> None:
        """The steps of a block flown with the sticks just read, for the controller: all
        but the last, whose state the next :meth:`read` gives."""
        rows = block.states[:-1]
        self.controller.add_rows(rows[:, 0], rows, block.errors[:-1])


class TakeoverSource(InputSource):
    """The learner flies until the pilot moves a stick; then the pilot flies.

    Named after the source flying first until the takeover, then after the pilot's.

    Args:
        learner: the :class:`LearnerSource` that flies first (or a controller source).
        pilot: the pilot's source (sliders, serial, api).
        threshold_us: how far (µs) a stick must leave neutral (DESIGN.md §3:
            throttle 1000, elevator and rudder 1500) for the pilot to take over.
        on_takeover: called once, with the sim time, when the pilot takes over
            (the studio starts a new pilot recording there).
    """

    def __init__(
        self,
        learner: LearnerSource,
        pilot: InputSource,
        threshold_us: int = 50,
        on_takeover: Callable[[float], None] | None = None,
    ) -> None:
        if not 1 <= threshold_us <= 500:
            raise ValueError(f"threshold_us must be 1-500 µs, got {threshold_us}")
        self.name = learner.name
        self.learner = learner
        self.pilot = pilot
        self.threshold_us = threshold_us
        self.on_takeover = on_takeover
        self.took_over_s: float | None = None

    @property
    def pilot_has_it(self) -> bool:
        return self.took_over_s is not None

    def connect(self) -> None:
        self.learner.connect()
        self.pilot.connect()

    def disconnect(self) -> None:
        self.learner.disconnect()
        self.pilot.disconnect()

    def is_connected(self) -> bool:
        return self.pilot.is_connected() if self.pilot_has_it else self.learner.is_connected()

    def link_status(self) -> Any:
        return self.pilot.link_status()

    def read(self, now_s: float, state: AirshipState, pose: TargetPose) -> PilotInput:
        """The pilot's input once any stick moved beyond the threshold, else the learner's."""
        from sim import Command, command_to_sticks

        pilot_input = self.pilot.read(now_s, state, pose)
        if not self.pilot_has_it and pilot_input.link_ok:
            # the pilot's sticks as (main, tilt, tail) µs, whatever the source's channel order
            sticks = command_to_sticks(
                Command(
                    pilot_input.thrust_main_cmd, pilot_input.tilt_cmd, pilot_input.thrust_tail_cmd
                ),
                self.learner.params,
            )
            moved = max(abs(v - n) for v, n in zip(sticks, NEUTRAL_STICKS_US, strict=True))
            if moved > self.threshold_us:
                self.took_over_s = now_s
                self.name = pilot_input.source
                if self.on_takeover is not None:
                    self.on_takeover(now_s)
        if self.pilot_has_it:
            return pilot_input
        return self.learner.read(now_s, state, pose)
