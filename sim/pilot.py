"""SyntheticPilot: a scripted stand-in for the RC pilot of Ch. 6.1.

It sees what a pilot sees, the airship and the target box, and answers with
stick pulse widths (µs) through the same PWM path as a human
(``command_to_sticks``). Its flying follows the demonstrations of
Figs. 6.2-6.25:

- reaction lag: it acts on what it saw ``reaction_s`` ago (~0.6 s), and a
  moving box is noticed only once it has drifted a little (the late start of
  Fig. 6.2);
- overshoot: it asks for more speed than it needs, then cuts the thrust
  (proportional speed targets with a seeded gain above the critical one);
- steady-state error: it ignores errors inside a deadband well within the box;
- seeded noise on the sticks (a few µs); same seed, same flight, bit for bit.

The control law, in the heading frame (``sim.tasks.task_error``): desired
forward/down speeds and yaw rate from the position/heading errors (saturated),
forces from drag feed-forward plus a speed loop, then the thrust vector
(T_M, mu) within the tilt range and the tail thrust for the yaw moment
(moment arm ``x_T``, Eq. 5.17).
"""

from __future__ import annotations

import math
import random
from collections import deque

from sim.airship import AirshipState, Command
from sim.params import AirshipParams
from sim.tasks import TargetPose, Task, TaskError, task_error, wrap_angle
from sim.thrusters import command_to_sticks


class SyntheticPilot:
    """A seeded scripted pilot; ``act(state, pose)`` at 50 Hz → (main, tilt, tail) µs."""

    def __init__(self, task: Task, seed: int = 0, params: AirshipParams | None = None,
                 reaction_s: float = 0.6) -> None:
        if not math.isfinite(reaction_s) or not 0.0 <= reaction_s <= 3.0:
            raise ValueError(f"SyntheticPilot reaction_s must be in [0, 3] s, got {reaction_s}")
        self.task = task
        self.seed = seed
        self.params = params if params is not None else AirshipParams()
        self.reaction_s = reaction_s
        self._rng = random.Random(seed)
        # the pilot's own "feel": gains vary a little from pilot to pilot (seeded)
        self.gain = 1.0 + 0.15 * (self._rng.random() - 0.5)
        self.noise_us = 4.0
        self._seen: deque[tuple[float, AirshipState, TargetPose]] = deque()
        self._last_mu = 0.0
        self._noticed = False

    def _delayed(self, state: AirshipState, pose: TargetPose) -> tuple[AirshipState, TargetPose]:
        self._seen.append((state.t, state, pose))
        while len(self._seen) > 1 and self._seen[1][0] <= state.t - self.reaction_s + 1e-9:
            self._seen.popleft()
        _, s, p = self._seen[0]
        return s, p

    def act(self, state: AirshipState, pose: TargetPose) -> tuple[int, int, int]:
        """Stick pulse widths (main, tilt, tail) in µs for what the pilot sees now."""
        seen, box = self._delayed(state, pose)
        err = task_error(seen, box)
        cmd = self.command(seen, err)
        sticks = command_to_sticks(cmd, self.params)
        noise = [self._rng.gauss(0.0, self.noise_us) for _ in range(3)]
        main = round(sticks[0] + noise[0]) if cmd.thrust_main > 0.0 else 1000
        return (int(min(max(main, 1000), 2000)),
                int(min(max(round(sticks[1] + noise[1]), 1000), 2000)),
                int(min(max(round(sticks[2] + noise[2]), 1000), 2000)))

    def command(self, seen: AirshipState, err: TaskError) -> Command:
        """The pilot's intended actuator command for the (delayed) view ``seen``."""
        p = self.params
        k = self.gain
        # a moving box is noticed only once it has drifted visibly (Fig. 6.2's late start)
        if not self._noticed and (abs(err.dx) > 0.2 or abs(err.dz) > 0.2
                                  or abs(err.dpsi) > math.radians(4.0)):
            self._noticed = True
        box_u = err.du + seen.u if self._noticed else 0.0
        box_w = err.dw + seen.w if self._noticed else 0.0
        box_r = err.dr + seen.r if self._noticed else 0.0

        dx = _deadband(err.dx, 0.15)
        dz = _deadband(err.dz, 0.10)
        dpsi = _deadband(err.dpsi, math.radians(2.0))
        # aim the nose (or the stern, going back) at a box that is off to the side
        if abs(err.dx) > 1.0:
            dpsi += max(-0.35, min(0.35, math.atan(err.dy / err.dx)))

        u_d = box_u + _sat(0.12 * k * dx, 0.30)
        w_d = box_w + _sat(0.15 * k * dz, 0.20)
        r_d = box_r + _sat(0.35 * k * dpsi, 0.20)

        F_x = p.c_u * abs(u_d) * u_d + 1.2 * k * (u_d - seen.u)
        F_down = p.c_w * abs(w_d) * w_d + 2.5 * k * (w_d - seen.w)
        N_z = p.c_r * r_d + 4.0 * k * (r_d - seen.r)

        T_M, mu = self._thrust_vector(F_x, -F_down)
        T_T = N_z / p.x_T
        if abs(T_T) < 0.004:  # too small to bother (and it saves a reversal stop)
            T_T = 0.0
        return Command(thrust_main=T_M, tilt=mu, thrust_tail=T_T)

    def _thrust_vector(self, F_x: float, F_up: float) -> tuple[float, float]:
        """(T_M, mu) giving body force (F_x forward, F_up up) within the tilt range."""
        p = self.params
        T = math.hypot(F_x, F_up)
        if T < 0.01:  # nothing worth pushing: hold the ducts where they are
            return 0.0, self._last_mu
        mu = math.atan2(F_up, F_x)
        if mu > p.mu_max or mu < p.mu_min:
            # out of the tilt range (back and down): use the nearer end stop, push less
            to_max = abs(wrap_angle(mu - p.mu_max))
            to_min = abs(wrap_angle(mu - p.mu_min))
            limit = p.mu_max if to_max < to_min else p.mu_min
            T *= max(0.0, math.cos(min(to_max, to_min)))
            mu = limit
        self._last_mu = mu
        return min(T, p.max_main_thrust_N), mu


def _deadband(x: float, band: float) -> float:
    if abs(x) <= band:
        return 0.0
    return x - math.copysign(band, x)


def _sat(x: float, limit: float) -> float:
    return max(-limit, min(limit, x))
