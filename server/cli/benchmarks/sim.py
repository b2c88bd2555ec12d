"""`bench` rows of the simulator (sim/): real-time factor and the solve_ivp baseline.

The flight: the synthetic pilot flies a catalogue task (sticks at 50 Hz); its
commands are replayed on a fresh ``Airship`` at 100 Hz and timed (the real-time
factor, RTF = simulated s / wall s). The baseline integrates the same model
(``sim.airship.derivatives``, the same compiled right-hand side) through the
same flight with ``scipy.integrate.solve_ivp`` (RK45), restarted wherever the
held inputs change (``Airship.last_inputs``), at the loosest tolerance that is
at least as accurate as RK4 at 0.01 s. Accuracy of both: the largest position
error at the step ends against RK4 at dt / 20 (RK4's error shrinks 20^4 times).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

from server.cli.benchmarks import BenchRow
from sim import AirshipParams, Command, make_task, sticks_to_command
from sim.airship import Airship, derivatives, pack_params, rk4_step
from sim.pilot import fly

RTF_GOAL = 500.0
#: the inputs held over one step: T_M, mu, T_T targets and the tail lag's tau (Airship.last_inputs)
Held = tuple[float, float, float, float]


def _pilot_commands(task_id: str, seconds: float) -> tuple[list[Command], float]:
    """The pilot's commands per 100 Hz step over the first ``seconds`` of a flight."""
    flight = fly(make_task(task_id), seed=0)
    p = AirshipParams()
    per_sample = [sticks_to_command(*us, params=p) for us in flight.sticks]
    n_steps = round(seconds / 0.01)
    return [per_sample[i // 2] for i in range(n_steps)], flight.states[-1].t


def _replay(cmds: list[Command]) -> tuple[float, np.ndarray, list[Held]]:
    """Wall time of the replay, states after each step (N, 15) and the held inputs."""
    ship = Airship()
    ship.reset()
    states = np.empty((len(cmds), 15))
    inputs = []
    start = time.perf_counter()
    for i, c in enumerate(cmds):
        ship.step(c)
        inputs.append(ship.last_inputs)
        states[i] = ship.state_vector
    wall = time.perf_counter() - start
    return wall, states, inputs


def _time_steps(cmds: list[Command], repeats: int) -> float:
    """Best wall time of stepping through ``cmds`` (nothing else in the loop)."""
    best = float("inf")
    for _ in range(repeats):
        ship = Airship()
        ship.reset()
        step = ship.step
        start = time.perf_counter()
        for c in cmds:
            step(c)
        best = min(best, time.perf_counter() - start)
    return best


def _reference(inputs: list[Held], sub: int = 20) -> np.ndarray:
    """RK4 at dt / sub through the same held inputs: states at each step end."""
    Pv = pack_params(AirshipParams())
    s = Airship().state_vector
    out = np.empty((len(inputs), 15))
    h = 0.01 / sub
    for i, (TM, mu, TT, tau) in enumerate(inputs):
        for _ in range(sub):
            s = rk4_step(s, Pv, h, TM, mu, TT, tau)
        out[i] = s
    return out


def _rhs(
    _t: float, y: np.ndarray, Pv: np.ndarray, TM: float, mu: float, TT: float, tau: float
) -> np.ndarray:
    return derivatives(y, Pv, TM, mu, TT, tau)


def _solve_ivp_flight(inputs: list[Held], rtol: float) -> tuple[float, np.ndarray]:
    """solve_ivp (RK45) through the flight, one call per run of equal inputs."""
    Pv = pack_params(AirshipParams())
    s = Airship().state_vector
    out = np.empty((len(inputs), 15))
    start = time.perf_counter()
    i = 0
    n = len(inputs)
    while i < n:
        j = i
        while j + 1 < n and inputs[j + 1] == inputs[i]:
            j += 1
        TM, mu, TT, tau = inputs[i]
        t_eval = 0.01 * np.arange(1, j - i + 2)
        sol = solve_ivp(
            _rhs,
            (0.0, t_eval[-1]),
            s,
            method="RK45",
            t_eval=t_eval,
            rtol=rtol,
            atol=rtol * 1e-3,
            args=(Pv, TM, mu, TT, tau),
        )
        out[i : j + 1] = sol.y.T
        s = sol.y[:, -1]
        i = j + 1
    return time.perf_counter() - start, out


def _position_error(a: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(a[:, :3] - ref[:, :3])))


def _import_time(cache_dir: str | None = None) -> float:
    """Seconds for `import sim` + the first step in a new process (own numba cache dir
    if given: an empty one measures the cold compile)."""
    code = (
        "import time; t = time.perf_counter(); import sim; "
        "s = sim.Airship(); s.step(sim.Command()); print(time.perf_counter() - t)"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir) if cache_dir else None
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    ).stdout
    return float(out)


def _numpy_import_time() -> float:
    code = "import time; t = time.perf_counter(); import numpy; print(time.perf_counter() - t)"
    return float(
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout
    )


def rows(quick: bool) -> list[BenchRow]:
    """Real-time factor of one airship at 100 Hz, vs solve_ivp on the same flight."""
    task_id = "waypoint-psi+45" if quick else "mission-3d"
    seconds = 60.0 if quick else 300.0
    cmds, _ = _pilot_commands(task_id, seconds)
    flight_s = len(cmds) * 0.01
    _, rk4_states, inputs = _replay(cmds)
    wall = _time_steps(cmds, 1 if quick else 3)
    rtf = flight_s / wall

    ref = _reference(inputs)
    rk4_err = _position_error(rk4_states, ref)
    # the loosest RK45 tolerance at least as accurate as RK4 at dt = 0.01 s
    chosen, ivp_wall, ivp_err = 1e-4, 0.0, 0.0
    for rtol in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        ivp_wall, ivp_states = _solve_ivp_flight(inputs, rtol)
        ivp_err = _position_error(ivp_states, ref)
        chosen = rtol
        if ivp_err <= rk4_err:
            break
    if not quick:  # best of two, as RK4 is best of three: both get a quiet moment
        ivp_wall = min(ivp_wall, _solve_ivp_flight(inputs, chosen)[0])
    ivp_rtf = flight_s / ivp_wall

    loop_start = time.perf_counter()
    fly(make_task(task_id), seed=0)
    loop_wall = time.perf_counter() - loop_start
    full_s = make_task(task_id).duration_s

    _import_time()  # make sure the kernel is in the cache
    import_s, numpy_s = _import_time(), _numpy_import_time()
    flight = f"{task_id}, {flight_s:g} s, sticks at 50 Hz"
    out = [
        BenchRow(
            "sim",
            "airship RK4 100 Hz, real-time factor",
            rtf,
            "x real time",
            baseline=f"solve_ivp RK45 rtol={chosen:g}",
            baseline_value=ivp_rtf,
            higher_is_better=True,
            goal=f">= {RTF_GOAL:g}x and > solve_ivp",
            met=rtf >= RTF_GOAL and rtf > ivp_rtf,
            note=f"{flight}; ratio = RTF / solve_ivp RTF; max position error vs "
            f"RK4 dt/20: RK4 {rk4_err:.1e} m, solve_ivp {ivp_err:.1e} m",
        ),
        BenchRow(
            "sim",
            "pilot flight loop (pilot + task + reward + physics)",
            full_s / loop_wall,
            "x real time",
            baseline="physics alone",
            baseline_value=rtf,
            higher_is_better=True,
            note=f"fly({task_id!r}), {full_s:g} s; ratio = loop RTF / physics RTF",
        ),
        BenchRow(
            "sim",
            "import sim + first step (cached numba kernel)",
            import_s,
            "s",
            baseline="import numpy",
            baseline_value=numpy_s,
            note="new process; ratio = numpy import / sim import",
        ),
    ]
    if not quick:
        with tempfile.TemporaryDirectory() as empty:
            cold_s = _import_time(empty)
        out.append(
            BenchRow(
                "sim",
                "import sim + first step, cold numba compile",
                cold_s,
                "s",
                baseline="cached kernel",
                baseline_value=import_s,
                note="empty NUMBA_CACHE_DIR: once per machine, then cached in sim/__pycache__; "
                "ratio = cached / cold",
            )
        )
    return out
