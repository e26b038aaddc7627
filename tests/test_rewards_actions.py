"""Rewards, zones and the action composition on hand-computed cases."""

import numpy as np
import pytest

from harl_aim.errors import UsageError
from harl_aim.reservation import ASSIGNED, HOLD, UNASSIGNED
from harl_aim.rl.hierarchy import AGENTS, AREA, JUNCTION, N_RATIO, OUTSIDE, compose_action, zone_of
from harl_aim.rl.process import DecisionConfig, reward_scheme
from harl_aim.rl.rewards import lower_reward, upper_step_reward
from harl_aim.scenario import VehicleSpec


def test_table_one():
    assert [(a.action_length, a.low, a.high) for a in AGENTS.values()] == [
        (2.0, 0.0, 2.0), (0.5, -0.55, 0.4), (2.0, 0.0, 2.0), (0.5, -0.55, 0.4)]
    assert N_RATIO == 4
    assert [a.zone for a in AGENTS.values()] == [AREA, AREA, JUNCTION, JUNCTION]


def test_zones():
    z = zone_of(np.array([200.0, 150.0, 0.5, 0.0, -20.0, -21.0]), np.full(6, 20.8), 150.0)
    assert list(z) == [OUTSIDE, AREA, AREA, JUNCTION, JUNCTION, OUTSIDE]


def test_upper_step_reward_cases():
    in_zone = np.array([True, True, False, False])
    left = np.array([False, False, True, False])
    clashed = np.array([False, True, False, True])
    assert list(upper_step_reward(in_zone, left, clashed)) == [-1.0, -300.0, 50.0, 0.0]


def test_lower_reward():
    assert list(lower_reward(np.array([True, True, False]), np.array([True, False, True]))) == \
        [-50.0, 0.0, 0.0]


def test_action_composition_and_limits():
    speed = np.array([10.0, 10.0, 14.5, 0.2, 10.0])
    a_up = np.array([2.0, 0.0, 2.0, 0.0, 2.0])
    a_low = np.array([0.4, -0.55, 0.4, -0.55, 0.4])
    hold = np.array([False, False, False, False, True])
    a = compose_action(a_up, a_low, speed, hold, VehicleSpec())
    # 2/4 + 0.4 = 0.9 (inside [-2.5, 1.25]); -0.55; capped by v_max 15 -> 0.5; by v_min 0 -> -0.2;
    # held after an adaptive clash -> 0
    np.testing.assert_allclose(a, [0.9, -0.55, 0.5, -0.2, 0.0])
    # the bounds over dt = 0.5 s: at most +2.5 x 0.5 and -5 x 0.5 m/s
    big = compose_action(np.array([8.0, -20.0]), np.array([1.0, -1.0]), np.array([5.0, 10.0]),
                         np.array([False, False]), VehicleSpec())
    np.testing.assert_allclose(big, [1.25, -2.5])


def test_reward_schemes():
    paper, safety = reward_scheme("paper"), reward_scheme("safety")
    waited = np.array([0.5, 10.0, 1000.0])
    np.testing.assert_array_equal(paper.waiting(waited), 0.0)
    np.testing.assert_array_equal(paper.collided(np.array([True, False])), 0.0)
    np.testing.assert_allclose(safety.waiting(waited), [-0.05, -1.0, -safety.wait_cap])
    np.testing.assert_array_equal(safety.collided(np.array([True, False])), [-1000.0, 0.0])
    with pytest.raises(UsageError, match="--rewards must be one of paper, safety, slots, time"):
        reward_scheme("fast")
    # `time` (behind the shield): the table's clash terms are gone, the lower agents pay time
    time, in_zone, left = reward_scheme("time"), np.array([True, True, False]), \
        np.array([False, False, True])
    flags = np.array([True, False, True])
    np.testing.assert_array_equal(time.upper_step(in_zone, left, flags), [-1.0, -1.0, 50.0])
    np.testing.assert_array_equal(paper.upper_step(in_zone, left, flags), [-300.0, -1.0, 50.0])
    np.testing.assert_array_equal(time.lower(in_zone, flags), [-1.0, -1.0, 0.0])
    np.testing.assert_array_equal(paper.lower(in_zone, flags), [-50.0, 0.0, 0.0])
    np.testing.assert_allclose(time.waiting(waited), safety.waiting(waited))
    # `slots`: safety's terms, and an unbooked entry costs what a collision costs
    slots, entered = reward_scheme("slots"), np.array([True, False])
    np.testing.assert_array_equal(slots.entered(entered), [-1000.0, 0.0])
    np.testing.assert_array_equal(safety.entered(entered), 0.0)
    np.testing.assert_allclose(slots.waiting(waited), safety.waiting(waited))
    assert slots.collision == safety.collision and slots.table


def test_hold_rule_switch():
    status = np.array([ASSIGNED, HOLD, UNASSIGNED])
    np.testing.assert_array_equal(DecisionConfig().held(status), [False, True, False])
    np.testing.assert_array_equal(DecisionConfig(hold_rule=0).held(status), False)
    # a policy file from before the switch was trained with the paper's rule
    old = {"control_zone": 150.0, "observation": {}, "reservation": {}}
    assert DecisionConfig.from_dict(old).hold_rule == 1
