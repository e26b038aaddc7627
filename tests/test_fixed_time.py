"""The fixed-time signal: timing of its phases, and no two conflicting movements with priority."""

import numpy as np
import pytest

from harl_aim.control.fixed_time import FixedTime, FixedTimeConfig, phase_states

pytestmark = pytest.mark.sumo  # every test runs on the netconvert-built default junction


def _links(net):
    return np.array([m.index for m in net.movements])  # one link per movement


@pytest.mark.parametrize("plan", ["two-phase", "split"])
def test_no_conflicting_priority_greens(default_scenario, plan):
    net, cp = default_scenario.net, default_scenario.conflicts
    links = _links(net)
    for green, _, _ in phase_states(net, links, plan):
        priority = {int(m) for m, s in zip(links, green) if s == "G"}
        moving = {int(m) for m, s in zip(links, green) if s in "Gg"}
        assert moving  # every phase serves somebody
        for a, b in cp.movements:
            # two priority greens never conflict; a permissive 'g' only meets priority ones
            assert not (a in priority and b in priority)
            assert not ({int(a), int(b)} <= moving - priority)


def test_every_movement_gets_green_once_per_cycle(default_scenario):
    net = default_scenario.net
    ctrl = FixedTime(FixedTimeConfig(cycle=120.0, yellow=3.0, all_red=2.0))
    ctrl.reset(default_scenario, _links(net))
    states = [ctrl.state_at(t) for t in np.arange(0.0, 120.0, 0.1)]
    green_time = np.array([[s[i] in "Gg" for i in range(len(net.movements))] for s in states])
    assert np.allclose(green_time.sum(axis=0) * 0.1, 55.0, atol=0.11)  # (120 - 2 x 5) / 2
    assert states[0] == ctrl.state_at(120.0)  # periodic
    # yellow follows every green, then all-red
    assert ctrl.state_at(55.5).count("y") > 0 and set(ctrl.state_at(58.5)) == {"r"}
