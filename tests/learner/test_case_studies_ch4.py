"""Ch. 4 on the UGV model: features, the learned single-action case, the multi-action case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from learner.case_studies import ch4
from learner.case_studies.gnc import drive


def test_multi_state_uses_the_body_frame() -> None:
    # Facing east (θ = π/2), a waypoint 1 m east is 1 m ahead (Δx_B = 1, Δy_B = 0);
    # at rest, ΔV = 0 − V_c = −min(V_max, k_V · 1 m) (the guidance speed law).
    s = ch4.multi_state(np.array(0.0), np.array(1.0), np.array(math.pi / 2), np.array(0.0))
    expected_dV = -min(ch4.EXPERT.V_max_m_s, ch4.EXPERT.k_V_1_s * 1.0)
    np.testing.assert_allclose(s, [1.0, 0.0, expected_dV], atol=1e-12)


def test_rewards_are_eqs_4_4_and_4_6() -> None:
    # Eq. (4.4): −(Δx² + 0.2 V²) = −(4 + 0.2·0.25) = −4.05; Eq. (4.6): −(1 + 4 + 0.25) = −5.25.
    assert ch4.single_reward(np.array([2.0, 0.5])) == pytest.approx(-4.05)
    assert ch4.multi_reward(np.array([1.0, -2.0, 0.5])) == pytest.approx(-5.25)


def test_transitions_score_the_waypoint_the_action_was_taken_for() -> None:
    run = drive(ch4.EXPERT, [(1.0, 0.0), (2.0, 0.0)])
    ts = ch4.SINGLE.transitions(run)
    switch = int(np.argmax(run.active == 1))
    # the step that enters the 0.1 m circle of waypoint 1 still measures Δx to waypoint 1
    assert 0.0 <= ts[switch - 1].s_next[0] <= 0.1
    assert ts[switch].s[0] == pytest.approx(2.0 - run.x[switch])


def test_mirrored_dataset_is_symmetric() -> None:
    # Sec. 4.1.1: backward demonstrations are the forward ones with Δx, V and a reversed,
    # same action values → Q(−s, −a) = Q(s, a) at the stored entries.
    learner, raw = ch4.learn_single(ch4.demonstrate(ch4.SINGLE_DEMOS))
    s, a = learner.states, learner.actions
    np.testing.assert_allclose(learner.predict(-s, -a), learner.predict(s, a), atol=1e-9)
    # both demonstrations drive the same first leg to (1, 0): the 0.001 threshold merges
    # the second copy of each of its entries (and of their mirror images)
    first_leg = int(np.sum(ch4.demonstrate(ch4.SINGLE_DEMOS[:1])[0].active == 0))
    assert len(learner) <= raw - 2 * first_leg


def test_single_action_learner_reaches_every_waypoint() -> None:
    # Issue 4 "must show": the three tasks of Figs. 4.5–4.8, one dataset, within 0.1 m.
    result = ch4.ch4_single_action(quick=True, seed=0)
    for name, task in result.numbers["tasks"].items():
        assert all(task["reached_within_0.1m"]), name
        assert task["final_error_m"] <= 0.1, name


def test_multi_action_learner_drives_triangle_and_square() -> None:
    # Issue 4 "must show": triangle and square of Figs. 4.18–4.19 within 0.1 m (quick:
    # 2 replay passes instead of 25).
    result = ch4.ch4_multi_action(quick=True, seed=0)
    for name in ("triangle", "square"):
        task = result.numbers["tasks"][name]
        assert all(task["reached_within_0.1m"]), name
    assert result.numbers["dataset_sparsified"] < result.numbers["dataset_raw"]
    assert result.numbers["replay_passes"] == 2
