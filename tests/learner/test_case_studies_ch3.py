"""Sec. 3.5.1–3.5.2 case studies: the discrete UGV world, Q-learning stages, missions."""

from __future__ import annotations

import numpy as np
import pytest

from learner.case_studies.ch3_tabular import (
    EXPLORATION_MOVES,
    linear_policy_states,
    mission,
    train,
)
from learner.case_studies.ch3_worlds import DUTIES, DiscreteWorld, UGVWorld, delta_s, demo_duty

# Table 3.1, "action" and "Δs" columns (duty in %, Δs in δ units).
TABLE_3_1_DS = {0: 0, 10: 0, 20: 0, 30: 0, 40: 1, 50: 2, 60: 3, 70: 4, 80: 5, 90: 6, 100: 7}


def test_transition_map_is_table_3_1() -> None:
    for pct, ds in TABLE_3_1_DS.items():
        assert delta_s(pct / 100) == ds
        assert delta_s(-pct / 100) == -ds
    assert len(DUTIES) == 21


def test_settling_ugv_world_matches_the_discrete_one() -> None:
    # Sec. 3.5.2: duty for 0.1 s, decision every 0.3 s → the UGV moves by T(a) δ
    # (Table 3.1); the residual speed after 0.2 s of pause (≈ 2 % of the peak) leaves
    # at most ≈ 0.05 δ un-travelled, so pin to 0.06 δ.
    ugv, disc = UGVWorld(period_s=0.3, pulse_s=0.1), DiscreteWorld()
    for duty in DUTIES:
        ugv.reset(0.0)
        disc.reset(0.0)
        assert ugv.step(float(duty)) == pytest.approx(disc.step(float(duty)), abs=0.06)


def test_discrete_world_clips_at_8() -> None:
    world = DiscreteWorld()
    world.reset(-5)
    assert world.step(1.0) == -8  # -5 - 7 = -12 → "farther than 7δ"


def test_demonstration_returns_closed_form() -> None:
    # ±40 % moves 1 δ a move: from +4 the rewards are -3, -2, -1, 0, … → -6; from -3 → -3.
    world = DiscreteWorld()
    assert mission(world, demo_duty, 4.0).ret == -6.0
    assert mission(world, demo_duty, -3.0).ret == -3.0


def test_converged_policy_is_linear_and_beats_demonstration() -> None:
    # Fig. 3.14: after 5000 ε-greedy moves the greedy action puts the vehicle on the
    # target in one move (T(a) = s, Table 3.1) — for seed 0 on all 15 states -7 … 7;
    # Fig. 3.15: its missions beat the demonstration (optimum return 0, one move).
    tables, demos = train(DiscreteWorld(), seed=0)
    assert sorted(tables) == [0, *EXPLORATION_MOVES]
    assert linear_policy_states(tables[5000]) == list(range(-7, 8))
    for s0 in (4.0, -3.0):
        assert mission(DiscreteWorld(), tables[5000].best_duty, s0).ret == 0.0
    # the demonstrations end on the target
    assert [d[-1] for d in demos] == [0.0, 0.0]


def test_demo_only_table_knows_only_the_demonstration() -> None:
    # Fig. 3.11: after stage 1 only the demonstrated pairs are stored; the greedy
    # policy repeats the pilot.
    tables, _ = train(DiscreteWorld(), seed=0, snapshots=())
    visited = tables[0].visited
    assert visited.sum() == 8  # s = -3, -2, -1 (-40 %); 4, 3, 2, 1 (+40 %); 0 (0 %)
    for s in (-3, -1, 1, 4):
        assert tables[0].best_duty(float(s)) == demo_duty(float(s))


def test_training_is_seeded() -> None:
    a, _ = train(DiscreteWorld(), seed=3, snapshots=(500,))
    b, _ = train(DiscreteWorld(), seed=3, snapshots=(500,))
    np.testing.assert_array_equal(a[500].q, b[500].q)


def test_held_duty_leaves_speed_as_a_hidden_state() -> None:
    # Sec. 3.5: with the duty held for the whole 0.1 s period the speed at the next decision
    # is 1 − e^{−2} ≈ 86 % of its settled value (τ = 0.05 s); with a 0.1 s pulse every 0.3 s
    # it has decayed to e^{−4} of that, < 2 %.
    from sim.ugv import duty_to_track_speed

    v_ss = float(duty_to_track_speed(0.4, UGVWorld().ugv.params))
    held, pulsed = UGVWorld(period_s=0.1, pulse_s=0.1), UGVWorld(period_s=0.3, pulse_s=0.1)
    for world in (held, pulsed):
        world.reset(4.0)
        world.step(0.4)
    assert held.V == pytest.approx(v_ss * (1 - np.exp(-2)), rel=1e-3)
    assert pulsed.V < 0.02 * v_ss


def test_continuous_action_learner_repeats_the_demonstration() -> None:
    # Sec. 3.5.3.3 / Fig. 3.34: from the two demonstrations alone the LWR greedy policy
    # (quadratic selection) flies the demonstrated task like the pilot: same return.
    from learner.case_studies.ch3_continuous import run_variant

    run = run_variant(0.3, 0.1, h=0.5, seed=0, snapshots=())
    pilot = run.missions[("demonstration", 4.0)].ret
    assert run.missions[("0 exploration moves", 4.0)].ret == pytest.approx(pilot, abs=1e-9)
    assert run.numbers["dataset"]["0"] > 0


def test_discrete_policy_tracks_targets_on_the_continuous_ugv() -> None:
    # Fig. 3.16: the 5000-move table of the discrete case drives the UGV (0.1 s pulse every
    # 0.3 s) onto each commanded target. A first-order lag conserves the integral of its
    # input, so at rest the position is a whole number of δ (Table 3.1): pin to 1e-6 δ.
    from learner.case_studies.ch3_tabular import TRACKING_TARGETS, track_targets

    tables, _ = train(DiscreteWorld(), seed=0)
    t, pos, tgt = track_targets(UGVWorld(period_s=0.3, pulse_s=0.1), tables[5000].best_duty)
    ends = pos[10::10]  # 10 moves per target
    np.testing.assert_allclose(ends, TRACKING_TARGETS, atol=1e-6)
    assert t[1] == pytest.approx(0.3)
