"""Seeded Poisson demand: rates, shares, determinism, and lane/movement consistency."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harl_aim.scenario.demand import lane_choices, poisson_demand

pytestmark = pytest.mark.sumo  # every test draws on the netconvert-built default junction


def test_rate_and_shares(default_scenario):
    net = default_scenario.net
    d = poisson_demand(net, flow=900.0, hv_share=0.8, turn_share=0.25, end_time=36000.0, seed=4)
    per_lane_per_h = len(d) / 8 / 10.0
    assert abs(per_lane_per_h - 900.0) < 3 * np.sqrt(900.0 * 80) / 80  # 3 sigma of the count
    assert abs(d.is_hv.mean() - 0.8) < 0.01
    turning = np.array([net.movements[m].direction != "s" for m in d.movement])
    # every lane has one straight and one turning movement: a quarter of its vehicles turn
    assert abs(turning.mean() - 0.25) < 0.01
    gaps = np.diff(np.sort(d.depart[d.movement < 2]))  # lane S2C_0 only
    assert abs(gaps.mean() - 4.0) < 0.15  # 3600 / 900 s


def test_same_seed_same_demand_other_seed_other_demand(default_scenario):
    args = (default_scenario.net, 450.0, 0.8, 0.25, 600.0)
    a, b, c = poisson_demand(*args, seed=1), poisson_demand(*args, seed=1), \
        poisson_demand(*args, seed=2)
    assert np.array_equal(a.depart, b.depart) and np.array_equal(a.is_hv, b.is_hv)
    assert not np.array_equal(a.depart[:10], c.depart[:10])


@settings(max_examples=30, deadline=None)
@given(flow=st.floats(1.0, 3600.0), hv=st.floats(0.0, 1.0), turn=st.floats(0.0, 1.0),
       seed=st.integers(0, 2**31 - 1))
def test_demand_invariants(default_scenario, flow, hv, turn, seed):
    net = default_scenario.net
    d = poisson_demand(net, flow, hv, turn, end_time=120.0, seed=seed)
    assert np.all(np.diff(d.depart) >= 0) and np.all((d.depart >= 0) & (d.depart < 120.0))
    assert set(d.movement.tolist()) <= {m.index for m in net.movements}
    for lane, (movements, p) in lane_choices(net, turn).items():
        assert np.isclose(p.sum(), 1.0)
        assert all(net.movements[m].from_lane == lane for m in movements)
