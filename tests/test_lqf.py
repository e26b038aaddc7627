"""Longest-queue-first: its rule without SUMO, and its signal timing in SUMO."""

import numpy as np
import pytest

from harl_aim.control import make_controller
from harl_aim.control.lqf import LongestQueueFirst, LQFConfig, choose_phase, queue_lengths
from harl_aim.evaluate import RunConfig
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.sim.simulation import Simulation
from harl_aim.sim.snapshot import Snapshot


def test_choose_phase_longest_queue_and_ties_keep_current():
    assert choose_phase(np.array([3, 5]), current=0) == 1
    assert choose_phase(np.array([5, 5]), current=0) == 0
    assert choose_phase(np.array([5, 5]), current=1) == 1
    assert choose_phase(np.array([0, 0, 7, 1]), current=3) == 2


def _snap(t, movement, dist, speed):
    n = len(movement)
    z = np.zeros(n)
    return Snapshot(t, np.arange(n), np.ones(n, bool), np.array(movement, dtype=np.int64),
                    np.zeros((n, 2)), np.array(speed, float), z, np.zeros(n, np.int64),
                    np.array(dist, float), z, np.zeros(0, np.int64), np.zeros(0, np.int64),
                    (), 0)


def test_queue_counts_only_slow_vehicles_in_range_before_the_line():
    serves = np.array([[1, 1, 0, 0], [0, 0, 1, 1], [1, 0, 1, 0]], dtype=bool)
    snap = _snap(0.0, [0, 0, 2, 2, 3, 1], [10, 50, 20, 150, -5, 30], [0, 0.5, 1, 0, 0, 9])
    # movement 0 at 10 m and 50 m, slow: 2 for phase 0; movement 1 at 9 m/s is moving;
    # movement 2 at 150 m is out of range; movement 3 is past its line; phase 2 serves the
    # movements 0 and 2 (a movement may be green in several phases of a net's program)
    assert list(queue_lengths(snap, serves, LQFConfig())) == [2, 1, 3]


@pytest.mark.sumo
def test_switches_only_after_min_green_through_yellow_and_all_red(default_scenario):
    ctrl = LongestQueueFirst(LQFConfig(min_green=10.0, yellow=3.0, all_red=2.0))
    links = np.array([m.index for m in default_scenario.net.movements])
    ctrl.reset(default_scenario, links)
    # a queue on the phase that is not green (movement of approach E belongs to phase 1)
    movement = [m.index for m in default_scenario.net.movements if m.from_edge == "E2C"][:1]
    states = []
    for k in range(1, 200):
        cmd = ctrl.act(_snap(k * 0.1, movement, [5.0], [0.0]))
        states.append(cmd.signal or states[-1])
    green0, yellow0, red = ctrl.states[0]
    green1 = ctrl.states[1][0]
    t = np.arange(1, 200) * 0.1
    assert all(s == green0 for s, tt in zip(states, t) if tt < 10.0 - 1e-9)
    assert all(s == yellow0 for s, tt in zip(states, t) if 10.05 < tt < 12.95)
    assert all(s == red for s, tt in zip(states, t) if 13.05 < tt < 14.95)
    assert states[-1] == green1


@pytest.mark.sumo
def test_lqf_in_sumo_serves_both_phases_and_never_crashes(tmp_path):
    run = RunConfig(duration=300.0, warmup=0.0)
    sc = build_scenario(ScenarioConfig(flow=600.0), tmp_path, end_time=run.end_time, seed=4)
    ctrl = make_controller("lqf")
    seen = set()
    with Simulation(sc, signalized=True) as sim:
        ctrl.reset(sc, sim.signal_links)
        for _ in range(3000):
            snap = sim.step()
            assert not snap.collisions
            cmd = ctrl.act(snap)
            if cmd.signal:
                sim.set_signal(cmd.signal)
                seen.add(cmd.signal)
    assert {s[0] for s in ctrl.states} <= seen  # both greens were given
