"""Following a vehicle of another movement from the same lane into the junction
(sim/following.py), and the learned methods' cap by it (`DecisionConfig.follow_lanes`)."""

import numpy as np
import pytest

from harl_aim.rl.process import DecisionConfig
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.sim.following import LaneFollowing
from harl_aim.sim.snapshot import Snapshot


def _snap(movement, dist, speed):
    n = len(movement)
    z = np.zeros(n)
    return Snapshot(0.0, np.arange(n), np.zeros(n, bool), np.array(movement), np.zeros((n, 2)),
                    np.array(speed, float), z, np.zeros(n, np.int64), np.array(dist, float),
                    z, np.zeros(0, np.int64), np.zeros(0, np.int64), (), 0)


@pytest.fixture(scope="module")
def lanes(tmp_path_factory):
    """The generated junction's following, and a straight and a left turn from one lane."""
    sc = build_scenario(ScenarioConfig(), tmp_path_factory.mktemp("net"), end_time=10.0, seed=1)
    follow = LaneFollowing(sc.net, sc.vehicles.width + 0.5, sc.vehicles.length,
                           sc.vehicles.decel)
    ms = sc.net.movements
    straight, left = next((a.index, b.index) for a in ms for b in ms if a.from_lane == b.from_lane
                          and a.direction == "s" and b.direction == "l")
    other = next(m.index for m in ms if m.from_lane != ms[left].from_lane)
    return follow, straight, left, other


def test_a_follower_stops_behind_a_vehicle_of_its_lane_until_their_paths_part(lanes):
    """A straight vehicle stands with its front 6 m past the line, its rear 1 m in; a left-turner
    of its lane 2 m before the line follows it (its rear 3 m ahead) and may go no faster
    than it can stop 0.5 m behind it, a period late; once the rear has left their shared
    stretch, or for a vehicle of another lane, nothing holds it."""
    follow, straight, left, other = lanes
    shared = follow.shared[straight, left]
    assert 1.0 < shared < 19.0  # the two paths part inside the junction
    snap = _snap([straight, left], [-6.0, 2.0], [0.0, 4.0])
    r, q, to_rear = follow.ahead(snap, 0.5)
    assert list(r) == [1] and list(q) == [0] and to_rear[0] == pytest.approx(3.0)
    cap = follow.allowed(snap, np.array([0, 1]), (r, q, to_rear), 0.5, 0.2)
    assert cap[0] == np.inf
    assert cap[1] == pytest.approx(np.sqrt(2 * follow.decel * (3.0 - 0.5 - 4.0 * 0.2)))
    gone = _snap([straight, left], [-(shared + follow.length + 0.1), 2.0], [0.0, 4.0])
    assert len(follow.ahead(gone, 0.5)[0]) == 0
    elsewhere = _snap([straight, other], [-6.0, 2.0], [0.0, 4.0])
    assert len(follow.ahead(elsewhere, 0.5)[0]) == 0


def test_a_policy_file_from_before_follow_lanes_leaves_following_to_sumo():
    old = {"control_zone": 150.0, "observation": {}, "reservation": {}}
    assert DecisionConfig.from_dict(old).follow_lanes == 0
    assert DecisionConfig.from_dict({**old, "follow_lanes": 1}).follow_lanes == 1
