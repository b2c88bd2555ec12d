"""SyntheticPilot: a scripted stand-in for the RC pilot of Ch. 6.1.

It sees what a pilot sees, the airship and the target box, and answers with
stick pulse widths (µs) through the same PWM path as a human
(``command_to_sticks``). Its flying follows the demonstrations of
Figs. 6.2-6.25:

- reaction lag: it acts on what it saw ``reaction_s`` ago (~0.6 s), and a
  moving box is noticed only once it has drifted a little (the late start of
  Fig. 6.2);
- overshoot: with that lag its speed targets come too late and too strong
  (about 40 % over 0.1 m/s in Fig. 6.2's task, ~0.9 m past the 7 m waypoint);
- steady-state error: it ignores errors inside deadbands well within the box,
  and holds a commanded speed some 10-20 % off;
- x before height: with more than 1 m to climb or descend it first stops a
  surge and holds x within 0.25 m (the single-axis demonstrations never need
  it; flying mission-3d it keeps the descent within the box's 0.5 m in x,
  where it drifted 1.4 m without);
- seeded: stick noise (N(0, 4 µs)) and a per-pilot gain (±7.5 %); same seed,
  same flight, bit for bit.

The control law, in the heading frame (``sim.tasks.task_error``): desired
forward/down speeds and yaw rate from the position/heading errors (saturated),
forces from drag feed-forward (Eqs. 5.7-5.8) plus a speed loop, then the thrust
vector (T_M, mu) within the tilt range (beyond the end stops it serves one axis:
backward thrust always pushes up too), throttle cut while the ducts swing, and
the tail thrust for the yaw moment (moment arm ``x_T``, Eq. 5.17). Positions are
those of the yaw pivot ~0.6 m ahead of the CB (the tail thruster pushes the hull
sideways too), so a turn on the spot ends with the hull in the box.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass

from sim.airship import Airship, AirshipState, Command
from sim.params import AirshipParams
from sim.rc import STICK_MAX_US, STICK_MIN_US
from sim.tasks import TargetPose, Task, TaskError, reward, task_error
from sim.thrusters import command_to_sticks, sticks_to_command

#: the pilot's gains: position → speed (1/s), heading → yaw rate (1/s), speed loops
#: (N s/m, N m s/rad), and the speeds it flies at most (m/s, rad/s)
K_X, K_Z, K_PSI = 0.15, 0.15, 0.35
K_U, K_W, K_R = 1.2, 2.5, 4.0
U_MAX, W_MAX, R_MAX = 0.25, 0.20, 0.20
PIVOT_M = 0.6  #: m, the pilot's feel for the yaw pivot ahead of the CB
#: with more than BIG_DZ_M (m) to climb or descend, the pilot stops a surge faster than
#: U_CREEP (m/s) and lets the x error grow to X_HOLD_M (m) at most before climbing on
BIG_DZ_M, U_CREEP, X_HOLD_M = 1.0, 0.04, 0.25


class SyntheticPilot:
    """A seeded scripted pilot; ``act(state, pose)`` at 50 Hz → (main, tilt, tail) µs."""

    def __init__(
        self,
        task: Task,
        seed: int = 0,
        params: AirshipParams | None = None,
        reaction_s: float = 0.6,
    ) -> None:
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
        self._end_stop = 0.0  # the tilt end stop last used for an out-of-reach force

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
        main = round(sticks[0] + noise[0]) if cmd.thrust_main > 0.0 else STICK_MIN_US
        return (
            int(min(max(main, STICK_MIN_US), STICK_MAX_US)),
            int(min(max(round(sticks[1] + noise[1]), STICK_MIN_US), STICK_MAX_US)),
            int(min(max(round(sticks[2] + noise[2]), STICK_MIN_US), STICK_MAX_US)),
        )

    def command(self, seen: AirshipState, err: TaskError) -> Command:
        """The pilot's intended actuator command for the (delayed) view ``seen``."""
        p = self.params
        k = self.gain
        # a moving box is noticed only once it has drifted visibly (Fig. 6.2's late start)
        if not self._noticed and (
            abs(err.dx) > 0.25 or abs(err.dz) > 0.2 or abs(err.dpsi) > math.radians(5.0)
        ):
            self._noticed = True
        box_u = err.du + seen.u if self._noticed else 0.0
        box_w = err.dw + seen.w if self._noticed else 0.0
        box_r = err.dr + seen.r if self._noticed else 0.0

        # the blimp yaws about a point ~PIVOT_M ahead of its middle (the tail thruster
        # also pushes sideways): the pilot places that point where the box's would be,
        # so the final turn onto the box heading leaves the hull in the box
        ex = err.dx + PIVOT_M * (math.cos(err.dpsi) - 1.0)
        ey = err.dy + PIVOT_M * math.sin(err.dpsi)
        dx = _deadband(ex, 0.15)
        dz = _deadband(err.dz, 0.10)
        dpsi = _deadband(err.dpsi, math.radians(2.0))
        # a box off to the side: the blimp cannot slide sideways, so on the way there the
        # pilot steers the nose (or the stern, going back) a little towards it
        turning = abs(err.dpsi) > math.radians(20.0)
        box_still = box_u == 0.0 and box_w == 0.0 and box_r == 0.0
        if box_still and not turning and abs(ex) > 0.6:
            dpsi += _sat(math.atan(ey / ex), math.radians(15.0))

        u_d = box_u + _sat(K_X * k * dx, U_MAX)
        w_d = box_w + _sat(K_Z * k * dz, W_MAX)
        r_d = box_r + _sat(K_PSI * k * dpsi, R_MAX)

        F_x = p.c_u * abs(u_d) * u_d + K_U * k * (u_d - seen.u)
        F_down = p.c_w * abs(w_d) * w_d + K_W * k * (w_d - seen.w)
        N_z = p.c_r * r_d + K_R * k * (r_d - seen.r)

        # out of the tilt range (back and down), serve the axis further out of the box;
        # but with a big height change ahead x comes first while it is surging or off by
        # X_HOLD_M: with the ducts pointing down the airship would drift on for metres
        # (quadratic drag hardly slows a slow surge), as after mission-3d's forward leg
        hold_x = abs(err.dz) > BIG_DZ_M and (
            abs(ex) > X_HOLD_M or (abs(seen.u - box_u) > U_CREEP and F_x * (seen.u - box_u) < 0.0)
        )
        up_first = not hold_x and abs(err.dz) / 0.4 > abs(ex) / 0.5 * (
            1.5 if self._end_stop == p.mu_max else 0.67
        )
        T_M, mu = self._thrust_vector(F_x, -F_down, up_first)
        if abs(mu - seen.tilt) > math.radians(25.0):
            T_M = 0.0  # throttle back while the ducts swing round
        T_T = N_z / p.x_T
        if abs(T_T) < 0.004:  # too small to bother (and it saves a reversal stop)
            T_T = 0.0
        return Command(thrust_main=T_M, tilt=mu, thrust_tail=T_T)

    def _thrust_vector(self, F_x: float, F_up: float, up_first: bool) -> tuple[float, float]:
        """(T_M, mu) giving body force (F_x forward, F_up up) within the tilt range.

        Backward thrust always pushes up too (mu <= mu_max < 180°): a force beyond
        the end stops is served on one axis only, up/down if ``up_first``.
        """
        p = self.params
        T = math.hypot(F_x, F_up)
        if T < 0.02:  # nothing worth pushing: hold the ducts where they are
            return 0.0, self._last_mu
        mu = math.atan2(F_up, F_x)
        if mu > p.mu_max or mu < p.mu_min:
            self._end_stop = p.mu_min if up_first else p.mu_max
            mu = self._end_stop
            T = abs(F_up) if up_first else abs(F_x) / abs(math.cos(mu))
        self._last_mu = mu
        return min(T, p.max_main_thrust_N), mu


def _deadband(x: float, band: float) -> float:
    if abs(x) <= band:
        return 0.0
    return x - math.copysign(band, x)


def _sat(x: float, limit: float) -> float:
    return max(-limit, min(limit, x))


@dataclass(frozen=True)
class Flight:
    """A task flown by the synthetic pilot: every physics step and every stick sample.

    ``states[i]`` is the state after step i (``states[0]`` the start); ``sticks[j]``
    the pilot's (main, tilt, tail) µs at ``stick_t[j]``, held until the next sample.
    """

    task: Task
    states: list[AirshipState]
    stick_t: list[float]
    sticks: list[tuple[int, int, int]]
    reached: bool
    time_reached_s: float | None
    final_error: TaskError
    return_: float


def fly(
    task: Task,
    seed: int = 0,
    params: AirshipParams | None = None,
    dt: float = 0.01,
    pilot_hz: float = 50.0,
) -> Flight:
    """Fly ``task`` from the start pose with ``SyntheticPilot(task, seed)`` to its end.

    The pilot acts at ``pilot_hz`` through ``sticks_to_command``; the return is
    sum(reward * dt) over the steps (Eq. 2.1).
    """
    p = params if params is not None else AirshipParams()
    ship = Airship(p, dt=dt)
    pilot = SyntheticPilot(task, seed=seed, params=p)
    state = ship.reset()
    run = task.start(state)
    every = max(1, round(1.0 / (pilot_hz * dt)))
    states, stick_t, sticks = [state], [], []
    cmd = Command()
    total = 0.0
    n_steps = round(task.duration_s / dt)
    pose = run.update(state)
    for i in range(n_steps):
        if i % every == 0:
            us = pilot.act(state, pose)
            stick_t.append(state.t)
            sticks.append(us)
            cmd = sticks_to_command(*us, params=p)
        state = ship.step(cmd)
        states.append(state)
        pose = run.update(state)
        total += reward(run.error(state), state, run.legs_to_go) * dt
    return Flight(
        task, states, stick_t, sticks, run.reached, run.time_reached_s, run.error(state), total
    )
