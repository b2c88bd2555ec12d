"""The airship learning units of Ch. 6.1 (learner/airship/)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from learner.airship import (
    FORMAT_VERSION,
    UNITS,
    AirshipLearner,
    AirshipLearnerParams,
    AirshipUnit,
    Demonstration,
    Transitions,
    action_cv_error,
    action_replay,
    actuator_limits,
    choose_weights,
    demonstration_transitions,
    lateral_reward,
    lateral_state,
    longitudinal_reward,
    longitudinal_state,
    make_unit,
)
from learner.kernel import REGRESSION, VISITED
from learner.lwrq import LWRQ
from sim import AirshipParams, AirshipState, Command, TaskError, command_to_sticks, reward
from sim.flight_data import ERROR_FIELDS, STATE_FIELDS

DATA = Path(__file__).parent / "data"


def random_rows(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.normal(0, 1, (n, len(STATE_FIELDS))), rng.normal(0, 1, (n, len(ERROR_FIELDS)))


def test_unit_rewards_are_sim_reward_split_by_mode() -> None:
    # reference: sim.reward, the project's one reward (scalar implementation in sim/tasks.py);
    # the rest is the sway/roll part -(w_p dy^2 + w_s dv^2 + w_r p^2) with the sim's weights
    from sim.flight_data import REWARD_WEIGHTS as W

    state, error = random_rows(50)
    lon, lat = longitudinal_reward(state, error), lateral_reward(state, error)
    for i in range(50):
        s = AirshipState(*state[i])
        e = TaskError(*error[i])
        rest = -(W["position"] * e.dy**2 + W["speed"] * e.dv**2 + W["rate"] * s.p**2)
        assert lon[i] + lat[i] + rest == pytest.approx(reward(e, s), rel=1e-12, abs=1e-12)


def test_both_unit_rewards_at_once_are_each_units_reward_bit_for_bit() -> None:
    # reference: longitudinal_reward and lateral_reward (sim.flight_data.reward_rate, the
    # test above against sim.reward); a period of the controller and a long run of rows
    from learner.airship.features import unit_rewards

    for n in (20, 500):
        state, error = random_rows(n, seed=n)
        lon, lat = unit_rewards(state * 3.0, error * 3.0)
        np.testing.assert_array_equal(lon, longitudinal_reward(state * 3.0, error * 3.0))
        np.testing.assert_array_equal(lat, lateral_reward(state * 3.0, error * 3.0))


def test_state_features_are_the_ch6_states_relative_to_the_box() -> None:
    state, error = random_rows(3, seed=1)
    lon, lat = longitudinal_state(state, error), lateral_state(state, error)
    for i in range(3):  # one step (a decision's) alone: the same numbers
        np.testing.assert_array_equal(longitudinal_state(state[i], error[i]), lon[i])
        np.testing.assert_array_equal(lateral_state(state[i], error[i]), lat[i])
    e = {k: error[:, i] for i, k in enumerate(ERROR_FIELDS)}
    s = {k: state[:, i] for i, k in enumerate(STATE_FIELDS)}
    np.testing.assert_array_equal(
        lon,
        np.stack(
            [-e["du"], -e["dw"], s["q"], s["theta"], e["dx"], e["dz"], 1 - np.cos(e["dpsi"])],
            axis=1,
        ),
    )
    np.testing.assert_array_equal(lat, np.stack([e["dpsi"], -e["dr"]], axis=1))


def constant_demo(duration_s: float = 3.0, dt: float = 0.01) -> Demonstration:
    """A made-up flight: constant errors, commands ramping with time (closed forms below)."""
    t = np.arange(1, round(duration_s / dt) + 1) * dt
    state = np.zeros((t.size, len(STATE_FIELDS)))
    error = np.zeros((t.size, len(ERROR_FIELDS)))
    error[:, 0] = 2.0  # dx = 2 m: r_lon = -w_p * 4 = -4 / s
    error[:, 3] = 0.5  # dpsi = 0.5 rad: r_lat = -w_h * 0.25 = -0.25 / s
    t_cmd = t - dt
    cmd = np.stack([t_cmd, np.zeros_like(t_cmd), -t_cmd], axis=1)  # T_M = t, T_T = -t
    return Demonstration("made-up", t, state, error, t_cmd, cmd)


def test_transitions_integrate_rewards_and_average_the_apply_window() -> None:
    demo = constant_demo()
    lon, lat = demonstration_transitions(demo, decision_period_s=0.5, hold_s=0.2)
    # closed forms: decisions at t0 + 0.5 k, k = 0..5 -> 5 transitions
    assert len(lon) == len(lat) == 5
    np.testing.assert_allclose(lon.R, -4.0 * 0.5, rtol=1e-9)
    np.testing.assert_allclose(lat.R, -0.25 * 0.5, rtol=1e-9)
    # action = mean command over [t_k, t_k + 0.2): T_M = t -> t_k + 0.095 (20 samples, 10 ms)
    t_k = demo.t[0] + 0.5 * np.arange(5)
    np.testing.assert_allclose(lon.a[:, 0], t_k + 0.095, atol=1e-9)
    np.testing.assert_allclose(lat.a[:, 0], -(t_k + 0.095), atol=1e-9)
    np.testing.assert_array_equal(lon.s_next[:-1], lon.s[1:])


def test_a_demonstration_its_start_value_outvalues_is_left_out() -> None:
    # closed forms (rewards of constant_demo, gamma 0.995, decisions every 0.2 s): a constant
    # period reward R has G_k = R / (1 - gamma) (the tail included). The good flight: R_lon
    # = -4 * 0.2, R_lat = -0.25 * 0.2 -> V_0 = -0.85 / 0.005 = -170. The late one: same start
    # state, dx = 3 m after the first period (R_lon = -9 * 0.2) -> V_0 = -0.8 + 0.995 *
    # (-1.8 / 0.005) - 10 = -369.0
    good = replace(constant_demo(), name="good", task="waypoint-x+7.0")
    error = good.error.copy()
    error[good.t > 0.205, 0] = 3.0
    late = replace(good, name="late", error=error)
    elsewhere = replace(late, name="elsewhere", error=np.where(error == 2.0, 2.5, error))
    untold = replace(late, name="untold", task=None)
    learner = AirshipLearner(AirshipLearnerParams(demo_tolerance=0.03))
    learner.train([good, late, elsewhere, untold])
    assert learner.info["left_out"] == [
        {
            "name": "late",
            "task": "waypoint-x+7.0",
            "start_value": pytest.approx(-369.0, rel=1e-9),
            "best_value": pytest.approx(-170.0, rel=1e-9),
        }
    ]
    assert learner.info["demonstrations"] == ["good", "elsewhere", "untold"]
    assert learner.info["transitions"]["longitudinal"] == 3 * 14
    # within the tolerance (-170 - 2 * 170 = -510 < -369): every flight is kept
    tolerant = AirshipLearner(AirshipLearnerParams(demo_tolerance=2.0))
    tolerant.train([good, late])
    assert "left_out" not in tolerant.info
    assert tolerant.info["demonstrations"] == ["good", "late"]


def test_too_short_demonstration_is_refused() -> None:
    demo = constant_demo(duration_s=0.2)
    with pytest.raises(ValueError, match="shorter than one decision period"):
        demonstration_transitions(demo, 0.5, 0.5)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"decision_period_s": 0.0}, "decision_period_s"),
        ({"hold_s": 1.0}, "hold_s"),
        ({"replay_sweeps": 0}, "replay_sweeps"),
        ({"demo_tolerance": 0.0}, "demo_tolerance"),
        ({"axis_distance": -0.1}, "axis_distance"),
        ({"longitudinal": {"h": -1.0}}, "longitudinal.h"),
        ({"lateral": {"state_weights": [1.0]}}, "lateral.state_weights must have 2"),
        ({"lateral": {"action_weights": [float("nan")]}}, "finite"),
        ({"longitudinal": {"selector": "magic"}}, "selector"),
        ({"lateral": {"trust_region": 0.9}}, "lateral.trust_region"),
        ({"warp": 9}, "unknown learner parameter"),
        ({"lateral": {"bandwidth": 1}}, "unknown lateral parameter"),
    ],
)
def test_absurd_parameters_are_refused_by_name(params: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AirshipLearnerParams.from_dict(params)


def test_params_round_trip_through_a_dict() -> None:
    p = AirshipLearnerParams.from_dict(
        {"decision_period_s": 0.5, "hold_s": 0.25, "lateral": {"h": 0.7}}
    )
    assert p.lateral.h == 0.7 and p.hold_s == 0.25
    assert AirshipLearnerParams.from_dict(p.as_dict()) == p


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("capacity", 0),
        ("k", 1),
        ("k_select", 0),
        ("alpha", 0.0),
        ("gamma", 1.0),
        ("h", 2e3),
        ("sparsify_distance", 10.0),
        ("action_weights", (-1.0,)),
    ],
)
def test_a_unit_and_its_lwrq_refuse_the_same_values_in_the_same_words(
    field: str, value: object
) -> None:
    # one rule set (learner.lwrq_params.LWRQParams): the request's refusal is the LWRQ's,
    # prefixed with the unit's name
    with pytest.raises(ValueError) as by_request:
        AirshipLearnerParams.from_dict({"lateral": {field: value}})
    lwrq = AirshipLearnerParams().lateral.lwrq("lateral", actuator_limits()).as_dict()
    with pytest.raises(ValueError) as by_lwrq:
        LWRQ(**{**lwrq, "selector": "quadratic", field: value})
    assert str(by_request.value) == f"lateral.{by_lwrq.value}"
    assert str(by_lwrq.value).startswith(field)


def test_actuator_limits_come_from_the_simulator_tables() -> None:
    p = AirshipParams()
    lim = actuator_limits(p)
    assert lim["T_M"] == (0.0, max(p.main_table_N))
    assert lim["mu"] == (p.mu_min, p.mu_max)
    assert lim["T_T"] == (min(p.tail_table_N), max(p.tail_table_N))


def lateral_unit(**changes: float) -> AirshipUnit:
    params = replace(AirshipLearnerParams().lateral, **changes)
    unit = make_unit("lateral", params, actuator_limits())
    assert isinstance(unit, AirshipUnit)
    return unit


def test_neighbour_selection_takes_the_nearest_state_and_breaks_ties_by_value() -> None:
    unit = lateral_unit(sparsify_distance=0.0)
    s = np.array([[0.3, 0.0], [0.3, 0.0], [-0.3, 0.0], [0.0, 0.1]])
    a = np.array([[0.05], [0.1], [-0.1], [0.0]])
    unit.add(s, a, np.array([-2.0, -1.0, -1.0, 5.0]))
    # two entries share the nearest state (0.3, 0): the higher value's action wins, although
    # the entry at (0, 0.1) has the highest value of all
    action, value = unit.best_action(np.array([0.31, 0.0]))
    assert action[0] == pytest.approx(0.1) and value == pytest.approx(-1.0)
    # a wide select_radius lets the stored values decide among the k_select nearest
    unit.select_radius = 10.0
    action, value = unit.best_action(np.array([0.31, 0.0]))
    assert action[0] == pytest.approx(0.0) and value == pytest.approx(5.0)


def surge_and_descent_learner(**params: float) -> AirshipLearner:
    """Three longitudinal pairs: a surge braking at (u 0.15 m/s, Δx 0.5 m), a descent from
    rest (Δz 2 m), rest; one lateral pair."""
    learner = AirshipLearner(AirshipLearnerParams(**params))
    s = np.zeros((3, 7))
    s[0, [0, 4]] = 0.15, 0.5
    s[1, 5] = 2.0
    a = np.array([[0.2, 2.0], [0.43, -1.5], [0.0, 0.0]])
    learner.add_transitions("longitudinal", s, a, np.array([-1.0, -1.0, 0.0]), sparsify=False)
    learner.add_transitions("lateral", np.zeros((1, 2)), np.zeros((1, 1)), np.zeros(1))
    return learner


def test_a_surge_far_from_every_stored_state_is_finished_before_the_height() -> None:
    # hand-worked d_s (Eq. 3.1, u scaled by 1/0.3, Δx and Δz by 1 m): the state surging at
    # u 0.15 with Δx 0.5 and Δz 2 lies sqrt(0.5² + 0.5²) = 0.707 from the descent from rest
    # and 2.0 from the braking pair; its surge state (w, Δz at rest) lies 0.707 from rest
    # (surge left to finish) and 0 from the braking pair: asked there, the unit brakes
    learner = surge_and_descent_learner()
    assert learner.params.axis_distance == 0.5
    s = np.array([0.15, 0.0, 0.0, 0.0, 0.5, 2.0, 0.0])
    assert learner.state_distance("longitudinal", s) == pytest.approx(math.sqrt(0.5), abs=1e-12)
    surge = learner.longitudinal_query(s)
    np.testing.assert_array_equal(surge, [0.15, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0])
    state, error = np.zeros(len(STATE_FIELDS)), np.zeros(len(ERROR_FIELDS))
    error[[ERROR_FIELDS.index("du"), ERROR_FIELDS.index("dx"), ERROR_FIELDS.index("dz")]] = (
        -0.15,
        0.5,
        2.0,
    )
    np.testing.assert_array_equal(longitudinal_state(state, error), s)
    np.testing.assert_allclose(learner.decide(state, error)[0], [0.2, 2.0])
    # never with axis_distance 0, nor when the state lies within it of a stored one
    # (Δx 0.3 instead of 0.5: 0.583 from the descent, with axis_distance 0.6)
    never = surge_and_descent_learner(axis_distance=0.0)
    np.testing.assert_array_equal(never.longitudinal_query(s), s)
    near = s.copy()
    near[4] = 0.3
    wide = surge_and_descent_learner(axis_distance=0.6)
    assert learner.state_distance("longitudinal", near) == pytest.approx(math.sqrt(0.34))
    np.testing.assert_array_equal(wide.longitudinal_query(near), near)
    np.testing.assert_array_equal(learner.longitudinal_query(near), [0.15, 0, 0, 0, 0.3, 0, 0])


def test_a_height_change_from_rest_far_from_the_data_is_not_cut_to_nothing() -> None:
    # at rest with Δz 3 m, 1.0 from the descent from rest: far, but its surge state is rest
    # itself (no surge to finish), so the state is asked as it is and the unit descends
    learner = surge_and_descent_learner()
    s = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0])
    assert learner.state_distance("longitudinal", s) == pytest.approx(1.0)
    np.testing.assert_array_equal(learner.longitudinal_query(s), s)
    action, _ = learner.longitudinal.best_action(learner.longitudinal_query(s))
    np.testing.assert_allclose(action, [0.43, -1.5])


def test_trust_region_search_climbs_a_linear_q_within_its_lattice() -> None:
    # stored values linear in the action, Q = 10 T_T at every state: the local linear fit
    # (Eq. 3.31) is exact, so the search about the nearest state's action a0 = 0 takes the
    # top of its lattice, a0 + trust_region x range (closed form), with Q = 10 a (tol 1e-6)
    unit = lateral_unit(sparsify_distance=0.0, trust_region=0.1)
    # the plain Eq. 3.31: T_T spreads +-0.05 N among states spread over +-0.5, below the
    # default spread tolerance of learner.lwr.LWR, which would drop it from the fit
    unit.lwr.spread_tol = 0.0
    rng = np.random.default_rng(3)
    s = rng.uniform(-0.5, 0.5, (60, 2))
    a = rng.uniform(-0.05, 0.05, (60, 1))
    a[0] = 0.0
    unit.add(s, a, 10.0 * a[:, 0])
    low, high = unit.action_low[0], unit.action_high[0]
    action, value = unit.best_action(s[0] + 1e-4)
    assert action[0] == pytest.approx(0.1 * (high - low), abs=1e-9)
    assert value == pytest.approx(10.0 * action[0], abs=1e-6)
    unit.trust_region = 0.0  # no search: the nearest state's action itself
    assert unit.best_action(s[0] + 1e-4)[0][0] == pytest.approx(0.0)


def test_replay_of_a_self_loop_settles_at_the_closed_form_value() -> None:
    # s -> s with reward R forever: the fixed point of Eq. (3.33) is Q = R / (1 - gamma)
    unit = lateral_unit(gamma=0.5, alpha=0.5)
    s = np.array([[0.2, 0.0]])
    tr = Transitions(s, np.array([[0.05]]), np.array([-1.0]), s.copy())
    changes = action_replay(unit, [tr] * 3, sweeps=200, tol=1e-6)
    assert len(unit) == 1  # the same pair every time: one entry, updated (Sec. 3.1)
    assert float(unit.values[0]) == pytest.approx(-1.0 / (1 - 0.5), abs=1e-4)
    assert changes[-1] < 1e-6 and len(changes) < 200  # settled before the last sweep


def test_action_cv_error_matches_a_hand_computation() -> None:
    # two demonstrations of one transition each: each predicts the other's action
    t1 = Transitions(np.array([[0.0, 0.0]]), np.array([[0.1]]), np.zeros(1), np.zeros((1, 2)))
    t2 = Transitions(np.array([[1.0, 0.0]]), np.array([[-0.1]]), np.zeros(1), np.zeros((1, 2)))
    err = action_cv_error([t1, t2], np.array([1.0, 1.0]), np.array([4.0]))
    assert err == pytest.approx(4.0 * 0.2**2)  # w (a1 - a2)^2, both ways, mean
    base = AirshipLearnerParams().lateral
    weights, scores = choose_weights("lateral", [t1, t2], base)
    # with one entry per demonstration the nearest is the only one, whatever the weights
    assert all(v == pytest.approx(base.action_weights[0] * 0.2**2) for v in scores.values())
    assert weights == base.state_weights  # no candidate is strictly better: hand-picked kept


def test_weight_choice_finds_the_feature_the_actions_follow() -> None:
    # three one-transition demos, s = (dpsi, r): A (0, 0) -> 0, B (0.1, 1) -> 1,
    # C (1, 0.2) -> 0; the action follows r. Leave-one-out by hand: with equal weights
    # A's nearest is B (d^2 1.01 < 1.04) and B's is A: errors 1, 1, 0 -> mean 2/3 (x w_a);
    # B is unlike both others, so 1/3 is the least possible, reached when r weighs
    # enough that A and C pick each other (e.g. the spread weights with dpsi x 1/4)
    demos = [
        Transitions(np.array([s]), np.array([[a]]), np.zeros(1), np.zeros((1, 2)))
        for s, a in (([0.0, 0.0], 0.0), ([0.1, 1.0], 1.0), ([1.0, 0.2], 0.0))
    ]
    base = replace(AirshipLearnerParams().lateral, state_weights=(1.0, 1.0))
    w_a = base.action_weights[0]
    weights, scores = choose_weights("lateral", demos, base)
    assert scores["hand-picked"] == pytest.approx(w_a * 2 / 3, rel=1e-12)
    chosen = action_cv_error(demos, np.array(weights), np.array(base.action_weights))
    assert chosen == pytest.approx(w_a / 3, rel=1e-12)
    assert chosen == min(scores.values())  # the pass keeps a step only when it helps
    assert weights[1] / weights[0] > 1.0  # r weighs more than dpsi


def small_demos() -> list[Demonstration]:
    """Two short synthetic-pilot flights (sim.SyntheticPilot through the stick path)."""
    from sim import Airship, SyntheticPilot, make_task, sticks_to_command

    out = []
    for task_id in ("waypoint-psi+45", "waypoint-z-3.5"):
        task = make_task(task_id)
        ship, pilot = Airship(), SyntheticPilot(task, seed=0)
        st = ship.reset()
        run = task.start(st)
        pose = run.update(st)
        rows, errs, t_cmd, cmds = [], [], [], []
        for _ in range(1500):  # 15 s
            cmd = sticks_to_command(*pilot.act(st, pose))
            t_cmd.append(st.t)
            cmds.append((cmd.thrust_main, cmd.tilt, cmd.thrust_tail))
            st = ship.step(cmd)
            pose = run.update(st)
            e = run.error(st)
            rows.append(st.as_array())
            errs.append([getattr(e, k) for k in ERROR_FIELDS])
        rows_a = np.array(rows)
        out.append(
            Demonstration(
                task_id, rows_a[:, 0], rows_a, np.array(errs), np.array(t_cmd), np.array(cmds)
            )
        )
    return out


@pytest.fixture(scope="module")
def trained() -> AirshipLearner:
    learner = AirshipLearner(AirshipLearnerParams(replay_sweeps=3))
    learner.train(small_demos())
    return learner


def test_training_fills_both_units_and_records_its_history(trained: AirshipLearner) -> None:
    sizes = trained.dataset_sizes()
    assert sizes["longitudinal"] > 10 and sizes["lateral"] > 1
    # decisions at 0.01 + 0.2 k s up to 15 s: 75 edges, 74 transitions per demonstration
    assert trained.info["transitions"]["longitudinal"] == 2 * 74
    assert trained.info["demonstrations"] == ["waypoint-psi+45", "waypoint-z-3.5"]
    assert "replay_change" not in trained.info  # return-to-go values: no replay


def test_q_learning_values_replay_until_they_settle() -> None:
    learner = AirshipLearner(AirshipLearnerParams(values="q-learning", replay_sweeps=3))
    learner.train(small_demos())
    assert 1 <= len(learner.info["replay_change"]["longitudinal"]) <= 3


def test_return_to_go_values_are_the_demonstrations_returns() -> None:
    from learner.airship.values import return_to_go

    demo = small_demos()[:1]
    learner = AirshipLearner(
        AirshipLearnerParams.from_dict({"lateral": {"sparsify_distance": 0.0}})
    )
    learner.train(demo)
    lateral = learner.transitions(demo)["lateral"][0]
    np.testing.assert_allclose(
        learner.lateral.values, return_to_go(lateral.R, learner.lateral.gamma), rtol=1e-12
    )


def test_save_and_load_give_the_same_decisions(trained: AirshipLearner, tmp_path: Path) -> None:
    trained.save(tmp_path / "L")
    again = AirshipLearner.load(tmp_path / "L")
    assert again.params == trained.params and again.info == trained.info
    state, error = random_rows(20, seed=3)
    for s, e in zip(state, error, strict=True):
        for a, b in zip(trained.decide(s, e), again.decide(s, e), strict=True):
            np.testing.assert_array_equal(a, b)
    (tmp_path / "L" / "learner.json").write_text("{}")
    with pytest.raises(ValueError, match="not an airship learner"):
        AirshipLearner.load(tmp_path / "L")


def test_trust_region_is_kept_through_save_and_load(tmp_path: Path) -> None:
    learner = AirshipLearner(
        AirshipLearnerParams.from_dict({"longitudinal": {"trust_region": 0.05}})
    )
    learner.save(tmp_path / "L")
    again = AirshipLearner.load(tmp_path / "L")
    assert isinstance(again.longitudinal, AirshipUnit) and isinstance(again.lateral, AirshipUnit)
    assert (again.longitudinal.trust_region, again.lateral.trust_region) == (0.05, 0.0)


def test_a_unit_file_names_its_selector_and_must_match_the_learner(tmp_path: Path) -> None:
    learner = AirshipLearner(AirshipLearnerParams.from_dict({"lateral": {"select_radius": 0.5}}))
    learner.save(tmp_path / "L")
    unit = AirshipUnit.load(tmp_path / "L" / "lateral.npz")  # the file alone describes the unit
    assert unit.selector == "neighbour" and unit.select_radius == 0.5
    with pytest.raises(ValueError, match="bad learner parameters"):
        LWRQ.load(tmp_path / "L" / "lateral.npz")  # not a plain LWRQ
    meta = json.loads((tmp_path / "L" / "learner.json").read_text())
    meta["params"]["lateral"]["h"] = 0.7
    (tmp_path / "L" / "learner.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="lateral.npz: the unit's parameters are not the"):
        AirshipLearner.load(tmp_path / "L")


def test_a_format_2_learner_still_loads_and_decides_as_it_did(tmp_path: Path) -> None:
    # reference: data/learner-v2 and the decisions it took, both written by the format-2 code
    # (learner/airship.py at commit abbbb76: neighbour units stored as selector "quadratic")
    ref = json.loads((DATA / "learner-v2-decisions.json").read_text())
    learner = AirshipLearner.load(DATA / "learner-v2")
    assert all(isinstance(unit, AirshipUnit) for unit in learner.units.values())
    assert (learner.longitudinal.trust_region, learner.lateral.trust_region) == (0.05, 0.0)
    assert learner.dataset_sizes() == {"longitudinal": 12, "lateral": 12}
    for row in ref["rows"]:
        lon, lat = learner.decide(np.array(row["state"]), np.array(row["error"]))
        np.testing.assert_array_equal(lon, row["longitudinal"])
        np.testing.assert_array_equal(lat, row["lateral"])
    learner.save(tmp_path / "L")  # written again: the current format
    assert json.loads((tmp_path / "L" / "learner.json").read_text())["version"] == FORMAT_VERSION
    again = AirshipLearner.load(tmp_path / "L")
    np.testing.assert_array_equal(again.longitudinal.values, learner.longitudinal.values)


def stick_frame(cmd: Command) -> tuple[int, ...]:
    return tuple(round(v) for v in command_to_sticks(cmd))


def test_controller_holds_then_goes_neutral_and_learns_only_if_asked(
    trained: AirshipLearner,
) -> None:
    params = replace(trained.params, decision_period_s=0.3, hold_s=0.1)
    state, error = random_rows(1, seed=4)
    sizes: list[int] = []
    values: list[np.ndarray] = []
    for learn in (False, True):
        learner = AirshipLearner(params, info=trained.info)
        learner.units = {k: make_unit(k, getattr(params, k), learner.limits) for k in learner.units}
        for name, unit in learner.units.items():
            src = trained.units[name]
            unit.add(src.states, src.actions, src.values)
        before = len(learner.longitudinal)
        ctl = learner.controller(learn)
        err = TaskError(*map(float, error[0]))
        out = [
            ctl.sticks(0.01 * i, AirshipState(*map(float, state[0] + 0.01 * i)), err)
            for i in range(90)
        ]
        assert ctl.decisions == 3  # t = 0, 0.3, 0.6 s
        (T_M, mu), (T_T,) = learner.decide(state[0], error[0])
        # the decided command as the whole-µs pulse widths of an RC frame (DESIGN.md §3)
        assert out[0] == out[9] == stick_frame(Command(T_M, mu, T_T))
        # after hold_s the thrusters are neutral, the tilt is kept (Sec. 3.5.3.3)
        assert out[15] == stick_frame(Command(0.0, mu, 0.0))
        sizes.append(len(learner.longitudinal) - before)
        values.append(learner.longitudinal.values)
    # learning (Eq. 3.33 after each of the 2 finished periods) changes stored values but adds
    # no entry (Ch. 6.3, AirshipUnit.mission_update)
    assert sizes == [0, 0]
    assert np.array_equal(values[0], trained.longitudinal.values)
    assert np.count_nonzero(values[1] != trained.longitudinal.values) in (1, 2)


def test_automatic_choice_reports_its_cross_validation(tmp_path: Path) -> None:
    learner = AirshipLearner(AirshipLearnerParams(replay_sweeps=1, auto=True))
    learner.train(small_demos())
    auto = learner.info["auto"]
    for name in ("longitudinal", "lateral"):
        scores = auto[name]["weights_cv"]
        # 4 starting candidates, then each feature's weight x 1/4 and x 4 (COORDINATE_STEPS)
        assert "hand-picked" in scores and len(scores) == 4 + 2 * len(UNITS[name][0])
        h_scores = auto[name]["h_cv_rmse"]
        assert auto[name]["h"] == pytest.approx(float(min(h_scores, key=h_scores.get)))
        assert getattr(learner.params, name).h == auto[name]["h"]
    assert math.isfinite(auto["longitudinal"]["weights_cv"]["hand-picked"])


def test_a_unit_reads_q_by_regression_beside_a_stored_pair() -> None:
    # Q = 1 + 2 dpsi - 3 r + 5 T_T stored on a lattice, 0.05 apart in every scaled
    # coordinate (dpsi / 0.5 rad, r / 0.2 rad/s, T_T / 0.22 N): an isotropic neighbourhood,
    # no column is dropped for its spread. A query 0.01 (d_sa) from a stored pair, inside
    # the sparsification distance 0.02, is no visited pair of the unit (exact matches
    # only): the local linear fit reproduces the plane (closed form, 1e-9); at the stored
    # pair itself it is visited and gets the stored value
    unit = lateral_unit()
    assert unit.sparsify_distance == 0.02 and unit.lwr.visited_distance == 0.0
    assert unit.lwr.spread_tol == pytest.approx(math.sqrt(0.5 / 3))
    steps = 0.05 * np.arange(-2, 3)
    z = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), -1).reshape(-1, 3)
    x = z * [0.5, 0.2, 0.22]
    unit.add(x[:, :2], x[:, 2:], 1.0 + 2.0 * x[:, 0] - 3.0 * x[:, 1] + 5.0 * x[:, 2])
    assert len(unit) == 125
    xq = np.array([0.0, 0.0, 0.01 * 0.22])
    pred = unit.explain(xq[None, :2], xq[None, 2:])
    assert pred.source[0] == REGRESSION
    assert pred.value[0] == pytest.approx(1.0 + 5.0 * xq[2], abs=1e-9)
    at = unit.explain(np.zeros((1, 2)), np.zeros((1, 1)))
    assert at.source[0] == VISITED and at.value[0] == 1.0


def test_a_unit_updates_the_stored_pair_within_the_sparsify_distance() -> None:
    # Eq. 3.33 at a pair 0.01 (d_sa) from the one stored entry, inside the sparsify
    # distance 0.02: that entry is the visited one (Sec. 3.1) and is updated, no entry is
    # added; Q(s, a) = 1 is its stored value, max Q(s', .) = 1 (s' is its state), so
    # Q <- 1 + 0.45 (0.5 + 0.995 - 1) = 1.22275 (closed form)
    unit = lateral_unit()
    unit.add(np.zeros((1, 2)), np.zeros((1, 1)), np.array([1.0]))
    q = unit.update(np.zeros(2), np.array([0.01 * 0.22]), 0.5, np.zeros(2))
    assert len(unit) == 1
    assert q == pytest.approx(1.22275, abs=1e-12)
    assert unit.lwr.labels[0] == pytest.approx(1.22275, abs=1e-12)
