"""Reservation AIM (fcfs-vtl, fcfs-vtl-platoon, reservation): rules without SUMO, then
behaviour in SUMO."""

import numpy as np
import pytest

from harl_aim.control import make_controller
from harl_aim.control.aim import (
    MAX_PLATOON,
    ConflictSchedule,
    motion_after,
    speed_after,
    travel_time,
)
from harl_aim.scenario import WINDOW_START_M, ScenarioConfig, build_scenario
from harl_aim.scenario.demand import Demand
from harl_aim.sim.snapshot import Snapshot


def test_travel_time_closed_forms():
    # from rest at 2.5 m/s^2 to 15 m/s: 45 m in 6 s, then cruising
    np.testing.assert_allclose(travel_time([0.0, 5.0, 45.0, 75.0], 0.0, 15.0, 2.5, 3.0),
                               [0.0, 2.0, 6.0, 8.0])
    # already cruising
    np.testing.assert_allclose(travel_time([30.0], 15.0, 15.0, 2.5, 3.0), [2.0])
    # slowing from 15 to 9 m/s at 3 m/s^2 takes 2 s over 24 m
    np.testing.assert_allclose(travel_time([24.0, 33.0], 15.0, 9.0, 2.5, 3.0), [2.0, 3.0])


@pytest.mark.parametrize(("v0", "v_cruise"), [(0.0, 15.0), (4.0, 12.0), (15.0, 9.0),
                                              (10.0, 10.0)])
def test_travel_time_speed_after_and_motion_after_are_one_motion(v0, v_cruise):
    s = np.array([[0.0, 3.0, 17.5], [40.0, 80.0, 120.0]])  # any shape, a 2-D one here
    t = travel_time(s, v0, v_cruise, 2.5, 3.0)
    assert t.shape == s.shape
    dist, speed = motion_after(t, v0, v_cruise, 2.5, 3.0)
    np.testing.assert_allclose(dist, s, atol=1e-9)
    np.testing.assert_allclose(speed_after(s, v0, v_cruise, 2.5, 3.0), speed, atol=1e-9)
    assert float(travel_time(-5.0, v0, v_cruise, 2.5, 3.0)) == 0.0  # behind: already there


def test_schedule_conflict_check():
    sched = ConflictSchedule(3)
    sched.reserve(7, np.array([0, 2]), np.array([10.0, 11.0]), np.array([12.0, 13.0]))
    assert not sched.is_free(np.array([0]), np.array([11.9]), np.array([14.0]))  # overlaps
    assert sched.is_free(np.array([0]), np.array([12.0]), np.array([14.0]))  # touches only
    assert sched.is_free(np.array([1]), np.array([10.0]), np.array([13.0]))  # other point
    assert not sched.is_free(np.array([1, 2]), np.array([0.0, 12.5]), np.array([1.0, 12.6]))


def test_with_a_human_driver_the_second_through_a_zone_enters_once_the_first_has_left():
    """The entry rule: in a pair with an HV, each interval counts from the vehicle's entry into
    the junction, so the second to pass a shared zone may enter only once the first has left
    it, even where the two would pass the zone at different times; two CAVs are checked on
    their zone intervals alone, and without `drivers` the rule is off."""
    drivers = np.array([False, True, False])  # vehicle 1 is an HV
    zone, start, end = np.array([0]), np.array([12.5]), np.array([13.0])
    hv = ConflictSchedule(1, drivers)
    hv.reserve(1, zone, np.array([10.0]), np.array([12.0]), entry=9.0)  # the HV passes first
    assert not hv.is_free(zone, start, end, vehicle=0, entry=11.0)  # a CAV in before 12
    assert hv.is_free(zone, start, end, vehicle=0, entry=12.0)  # once it has left
    cav = ConflictSchedule(1, drivers)
    cav.reserve(2, zone, np.array([10.0]), np.array([12.0]), entry=9.0)  # a CAV passes first
    assert cav.is_free(zone, start, end, vehicle=0, entry=11.0)  # two CAVs: zones alone
    assert not cav.is_free(zone, start, end, vehicle=1, entry=11.0)  # an HV in before 12
    early = (zone, np.array([7.0]), np.array([8.0]))  # an HV through the zone before the CAV
    assert cav.is_free(*early, vehicle=1, entry=6.0)  # ... and into the junction first
    long_way = ConflictSchedule(1, drivers)
    long_way.reserve(2, zone, np.array([10.0]), np.array([12.0]), entry=5.0)  # in at 5
    assert not long_way.is_free(*early, vehicle=1, entry=6.0)  # the CAV would be in first
    off = ConflictSchedule(1)
    off.reserve(1, zone, np.array([10.0]), np.array([12.0]), entry=9.0)
    assert off.is_free(zone, start, end, vehicle=0, entry=11.0)


def _snap(t, index, movement, dist, speed, is_hv=None):
    n = len(index)
    z = np.zeros(n)
    is_hv = np.zeros(n, bool) if is_hv is None else np.array(is_hv)
    return Snapshot(t, np.array(index), is_hv, np.array(movement), np.zeros((n, 2)),
                    np.array(speed, float), z, np.zeros(n, np.int64), np.array(dist, float),
                    z, np.zeros(0, np.int64), np.zeros(0, np.int64), (), 0)


def _blocked_first_request(tmp_path, method, settings=None):
    """CAV 0 (south, straight) and CAV 1 (east, straight, crossing it), and vehicle 2 standing
    just past the line on a movement of a third lane that crosses 0's but not 1's: it entered
    without a grant, so it is booked where it may still go, and cannot give that up. Returns
    the controller after CAV 0 has asked first, at t = 1 s, and the blocker's movement."""
    sc = build_scenario(ScenarioConfig(), tmp_path, end_time=10.0, seed=1)
    probe = make_controller(method)
    probe.reset(sc, np.array([m.index for m in sc.net_signalized.movements]))
    zones = [set(probe.zones.of_movement(m.index)[0].tolist()) for m in sc.net.movements]
    ms = sc.net.movements
    # (from another lane than 1's: a vehicle standing in front of 1 would hold it back anyway)
    blocker = next(m for m in range(len(zones)) if zones[m] & zones[1] and not zones[m] & zones[5]
                   and ms[m].from_lane != ms[5].from_lane)
    demand = Demand(depart=np.zeros(3), movement=np.array([1, 5, blocker]),
                    is_hv=np.zeros(3, bool))
    sc = build_scenario(ScenarioConfig(), tmp_path, end_time=10.0, seed=1, demand=demand)
    ctrl = make_controller(method, settings=settings)
    ctrl.reset(sc, np.array([m.index for m in sc.net_signalized.movements]))
    ctrl.act(_snap(1.0, [0, 2], [1, blocker], [50.0, -0.5], [15.0, 0.0]))  # 0 asks first
    return ctrl, blocker


@pytest.mark.sumo
@pytest.mark.parametrize(("method", "later_granted"), [("fcfs-vtl", False),
                                                        ("reservation", True)])
def test_strict_fcfs_holds_a_later_conflicting_request(tmp_path, method, later_granted):
    """CAV 0 asked first but its conflict points are taken; CAV 1 asks later and would fit.
    FCFS makes it wait; Dresner-Stone not."""
    ctrl, blocker = _blocked_first_request(tmp_path, method)
    assert ctrl.unbooked_entries[2]
    assert np.isnan(ctrl.granted_at[0])
    ctrl.act(_snap(1.1, [0, 1, 2], [1, 5, blocker], [48.5, 50.0, -0.5], [15.0, 15.0, 0.0]))
    assert np.isnan(ctrl.granted_at[0])
    assert (not np.isnan(ctrl.granted_at[1])) == later_granted


@pytest.mark.sumo
@pytest.mark.parametrize(("max_wait", "later_granted"), [(0.0, True), (30.0, False)])
def test_a_request_refused_for_max_wait_holds_back_later_conflicting_ones(tmp_path, max_wait,
                                                                         later_granted):
    """The case above under `reservation`, with CAV 0 refused since t = 1 s: at 31.5 s the
    later, crossing request of CAV 1 fits, and is granted only while no `max_wait` is set."""
    ctrl, blocker = _blocked_first_request(tmp_path, "reservation",
                                           {"aim": {"max_wait": max_wait}})
    assert np.isnan(ctrl.granted_at[0])
    ctrl.act(_snap(31.5, [0, 1, 2], [1, 5, blocker], [50.0, 50.0, -0.5], [15.0, 15.0, 0.0]))
    assert np.isnan(ctrl.granted_at[0])
    assert (not np.isnan(ctrl.granted_at[1])) == later_granted


@pytest.mark.sumo
@pytest.mark.parametrize("method", ["fcfs-vtl", "fcfs-vtl-platoon", "reservation"])
def test_no_vehicle_enters_without_a_grant_and_none_collides(run_controller, method):
    _, ctrl, rec, entered = run_controller(method, hv_share=0.5)
    went_in = ~np.isnan(entered)
    assert went_in.sum() > 50
    assert np.all(ctrl.granted_at[went_in] <= entered[went_in])
    assert rec.collisions == []
    assert ctrl.group_size.max() <= 8


@pytest.mark.sumo
def test_platoons_form_and_never_exceed_eight(run_controller):
    _, ctrl, _, _ = run_controller("fcfs-vtl-platoon", flow=1200.0, hv_share=0.5)
    assert ctrl.group_size.max() > 1  # platoons did form
    assert ctrl.group_size.max() <= MAX_PLATOON


@pytest.mark.sumo
def test_lone_cav_under_reservation_crosses_near_free_flow(run_controller):
    movement = 1  # straight
    demand = Demand(depart=np.array([1.0]), movement=np.array([movement]),
                    is_hv=np.array([False]))
    sc, _, rec, _ = run_controller("reservation", demand=demand, duration=60.0)
    free_flow = (WINDOW_START_M + sc.net.movements[movement].path_length) / 15.0
    assert rec.t_exit[0] - rec.t_enter[0] == pytest.approx(free_flow, abs=0.2)


@pytest.mark.sumo
def test_platoon_forming_without_a_simulation(tmp_path):
    """Ten CAVs queued 7 m apart in one lane, then one far behind: the platoon takes the
    first eight (the cap), and a follower after a long gap never joins."""
    n = 11
    demand = Demand(depart=np.zeros(n), movement=np.full(n, 1), is_hv=np.zeros(n, bool))
    sc = build_scenario(ScenarioConfig(), tmp_path, end_time=10.0, seed=1, demand=demand)
    ctrl = make_controller("fcfs-vtl-platoon")
    ctrl.reset(sc, np.array([m.index for m in sc.net_signalized.movements]))
    dist = [1.0 + 7.0 * i for i in range(10)] + [200.0]
    snap = _snap(1.0, list(range(n)), [1] * n, dist, [0.0] * n)
    lane = ctrl.lane_of_movement[snap.movement]
    order = np.lexsort((snap.dist_to_stop, lane))
    group = ctrl._group(0, snap, lane, order, np.zeros(n, bool))
    assert group == list(range(8))
    short = _snap(1.0, [0, 1, 10], [1, 1, 1], [1.0, 8.0, 200.0], [0.0] * 3)
    lane = ctrl.lane_of_movement[short.movement]
    order = np.lexsort((short.dist_to_stop, lane))
    assert ctrl._group(0, short, lane, order, np.zeros(3, bool)) == [0, 1]


@pytest.mark.sumo
@pytest.mark.parametrize(("method", "on_approach"), [("fcfs-vtl", False),
                                                      ("reservation", True)])
def test_the_front_hv_asks_on_its_approach_under_reservation(tmp_path, method, on_approach):
    """An HV alone on its lane, 50 m out at 12 m/s: `reservation` grants it on its approach
    (its driver never brakes for the light); `fcfs-vtl` (the paper's) waits until it stands
    at the line. `--set aim.hv_request_distance=0` gives `reservation` the paper's rule."""
    demand = Demand(depart=np.zeros(1), movement=np.array([1]), is_hv=np.ones(1, bool))
    sc = build_scenario(ScenarioConfig(), tmp_path, end_time=10.0, seed=1, demand=demand)
    links = np.array([m.index for m in sc.net_signalized.movements])
    for settings, granted in (({}, on_approach), ({"aim": {"hv_request_distance": 0}}, False)):
        ctrl = make_controller(method, settings=settings)
        ctrl.reset(sc, links)
        ctrl.act(_snap(1.0, [0], [1], [50.0], [12.0], [True]))
        assert (not np.isnan(ctrl.granted_at[0])) == granted
        far = make_controller(method, settings=settings)  # beyond the distance: not yet
        far.reset(sc, links)
        far.act(_snap(1.0, [0], [1], [100.0], [12.0], [True]))
        assert np.isnan(far.granted_at[0])
        ctrl.act(_snap(2.0, [0], [1], [1.0], [0.0], [True]))  # standing at the line: asks
        assert not np.isnan(ctrl.granted_at[0])


@pytest.mark.sumo
@pytest.mark.parametrize(("leader_is_hv", "asks"), [(False, True), (True, False)])
def test_a_cav_asks_behind_another_movements_granted_cav_it_stays_clear_of(tmp_path,
                                                                          leader_is_hv, asks):
    """Two movements from one entrance lane share no zone, so the one behind waits until the
    one ahead has left their shared stretch, unless the one ahead is a CAV on a granted
    trajectory that its own trajectory stays well behind: it asks, and is granted."""
    sc = build_scenario(ScenarioConfig(), tmp_path, end_time=10.0, seed=1)
    probe = make_controller("reservation")
    probe.reset(sc, np.array([m.index for m in sc.net_signalized.movements]))
    ms = sc.net.movements
    lead, follow = next((a.index, b.index) for a in ms for b in ms if a.index != b.index
                        and a.from_lane == b.from_lane
                        and probe.following.shared[a.index, b.index] > 0)
    demand = Demand(depart=np.zeros(2), movement=np.array([lead, follow]),
                    is_hv=np.array([leader_is_hv, False]))
    sc = build_scenario(ScenarioConfig(), tmp_path, end_time=10.0, seed=1, demand=demand)
    ctrl = make_controller("reservation")
    ctrl.reset(sc, np.array([m.index for m in sc.net_signalized.movements]))
    ctrl.act(_snap(1.0, [0], [lead], [1.0 if leader_is_hv else 30.0],
                   [0.0 if leader_is_hv else 10.0], [leader_is_hv]))  # the one ahead, alone
    assert not np.isnan(ctrl.granted_at[0])
    v_lead = float(ctrl.v_cruise[lead])
    # it is 2 m past the line, its rear in the stretch; the other 60 m back, at its speed
    ctrl.act(_snap(2.0, [0, 1], [lead, follow], [-2.0, 60.0], [v_lead, v_lead],
                   [leader_is_hv, False]))
    assert (not np.isnan(ctrl.first_asked[1])) == asks
    assert (not np.isnan(ctrl.granted_at[1])) == asks
