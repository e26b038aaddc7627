"""Algorithm 1 (the expected reservation table) on hand-made cases, then its invariants."""

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harl_aim.reservation import (
    ASSIGNED,
    HOLD,
    UNASSIGNED,
    ReservationBuilder,
    ReservationConfig,
)
from harl_aim.reservation.table import earliest_arrival
from harl_aim.scenario.conflicts import CROSSING, ConflictPoints

CFG = ReservationConfig(slot_length=0.1, horizon=100, stopped_speed=0.1)


def build_table(conflicts, movement, dist, speed, length, cfg, assigned_before=None):
    return ReservationBuilder(conflicts, cfg).build(movement, dist, speed, length,
                                                    assigned_before)


def one_point(n_movements: int = 3, at: float = 5.0) -> ConflictPoints:
    """A single conflict point, 5 m past the stop line of every movement."""
    return ConflictPoints(np.zeros((1, 2)), np.array([[0, 1]]), np.array([CROSSING]),
                          np.full((n_movements, 1), at))


def test_two_vehicles_meeting_at_one_point():
    # A: 5 m before the line, 10 m/s -> point 10 m ahead: 1.0 s to 1.5 s -> slots 10..15
    # B: 7 m before the line, 10 m/s -> 12 m ahead: 1.2 s to 1.7 s -> slots 12..17
    t = build_table(one_point(), np.array([0, 1]), np.array([5.0, 7.0]), np.array([10.0, 10.0]),
                    5.0, CFG)
    expected = np.zeros((1, 100), dtype=bool)
    expected[0, 10:18] = True
    np.testing.assert_array_equal(t.occupied, expected)
    assert list(t.holder[0, 10:18]) == [0] * 6 + [1] * 2  # A first; B holds what is left
    assert list(t.rank) == [0, 1]
    assert list(t.clash) == [False, True] and list(t.clashed) == [True, False]
    assert list(t.in_conflict) == [True, True]
    assert list(t.status) == [ASSIGNED, UNASSIGNED]


def test_chain_of_three():
    # slots: A 10..15, B 14..19, C 18..23 -> A meets B, B meets C, A and C never meet
    t = build_table(one_point(), np.array([0, 1, 2]), np.array([5.0, 9.0, 13.0]),
                    np.full(3, 10.0), 5.0, CFG)
    assert list(t.clash) == [False, True, True]
    assert list(t.clashed) == [True, True, False]
    assert list(t.holder[0, [10, 14, 16, 18, 22]]) == [0, 0, 1, 1, 2]
    # B was assigned at the previous step: it keeps that assignment and holds its speed
    held = build_table(one_point(), np.array([0, 1, 2]), np.array([5.0, 9.0, 13.0]),
                       np.full(3, 10.0), 5.0, CFG, assigned_before=np.array([True, True, False]))
    assert list(held.status) == [ASSIGNED, HOLD, UNASSIGNED]


def test_stopped_vehicle_on_the_point_holds_the_whole_horizon():
    # front 2 m past the point (d = -2 m), rear still on it, standing still
    t = build_table(one_point(), np.array([0, 1]), np.array([-7.0, 5.0]), np.array([0.0, 10.0]),
                    5.0, CFG)
    assert t.occupied[0].all() and (t.holder[0] == 0).all()
    assert list(t.clash) == [False, True]
    # a stopped vehicle 20 m before the point expects it only beyond the horizon
    far = build_table(one_point(), np.array([0]), np.array([15.0]), np.array([0.0]), 5.0, CFG)
    assert not far.occupied.any() and not far.in_conflict.any()


def test_horizon_clipping():
    # 9.5 s away at 10 m/s: slots 95..100, clipped to 95..99; 12 s away: outside, dropped
    t = build_table(one_point(), np.array([0, 1]), np.array([90.0, 115.0]),
                    np.array([10.0, 10.0]), 5.0, CFG)
    assert list(np.flatnonzero(t.occupied[0])) == [95, 96, 97, 98, 99]
    assert (t.holder[0, 95:] == 0).all() and not t.clash.any()
    # a vehicle already past the point (rear too) occupies nothing
    past = build_table(one_point(), np.array([0]), np.array([-11.0]), np.array([10.0]), 5.0, CFG)
    assert not past.occupied.any()


vehicles = st.lists(st.tuples(st.integers(0, 15), st.floats(-30.0, 250.0),
                              st.floats(0.0, 15.0)), min_size=1, max_size=40)


@pytest.mark.sumo
@settings(max_examples=60, deadline=None)
@given(vehicles, st.sampled_from([0.0, 2.3]))
def test_invariants_on_the_default_junction(default_scenario, vs, clearance):
    movement = np.array([m for m, _, _ in vs])
    dist = np.array([d for _, d, _ in vs])
    speed = np.array([v for _, _, v in vs])
    cp = default_scenario.conflicts
    cfg = ReservationConfig(slot_length=0.1, horizon=100, stopped_speed=0.1,
                            clearance=clearance)
    builder = ReservationBuilder(cp, cfg, net=default_scenario.net)
    t = builder.build(movement, dist, speed, 5.0)
    # assignment order is by distance to the last conflict point of the path
    last = np.array([cp.of_movement(m)[1][-1] for m in movement]) + dist
    assert np.all(np.diff(last[np.argsort(t.rank)]) >= 0)
    # an assigned vehicle never shares a slot with another assigned vehicle: every slot it
    # expects is held by itself (it was first) -- so no two assigned vehicles meet
    assigned = np.flatnonzero(t.status == ASSIGNED)
    again = builder.build(movement[assigned], dist[assigned], speed[assigned], 5.0)
    assert not again.clash.any()
    # the table is rebuilt identically from the same snapshot
    same = builder.build(movement, dist, speed, 5.0)
    for field in ("occupied", "holder", "rank", "clash", "clashed", "status"):
        np.testing.assert_array_equal(getattr(t, field), getattr(same, field))
    # every clash has a partner: Lc never holds a vehicle alone
    assert t.clash.sum() == 0 or t.clashed.sum() >= 1


@pytest.mark.sumo
def test_a_clearance_sees_bodies_that_pass_a_point_a_slot_apart(default_scenario):
    # A straight north-south and B straight east-west cross at a right angle, both at 10 m/s.
    # A's front is 10 m before the point, B's 17 m: by the points alone A holds it from 1.0 s
    # to 1.5 s (its 5 m pass) and B from 1.7 s, so nobody clashes, though B's front is only
    # 2 m before the point as A's rear leaves it. With a 2.3 m clearance A holds the point
    # from when its front is 2.3 m before it (0.77 s) until its rear is 2.3 m past (1.73 s),
    # and B asks for it from 1.47 s: B clashes with A.
    net, cp = default_scenario.net, default_scenario.conflicts
    ms = net.movements
    p = next(p for p, (i, j) in enumerate(cp.movements)
             if ms[i].direction == ms[j].direction == "s"
             and ms[i].from_edge[0] in "NS" and ms[j].from_edge[0] in "EW")
    i, j = cp.movements[p]
    movement = np.array([i, j])
    dist = np.array([10.0 - cp.distance[i, p], 17.0 - cp.distance[j, p]])
    speed = np.array([10.0, 10.0])
    paper = ReservationBuilder(cp, CFG).build(movement, dist, speed, 5.0)
    assert list(np.flatnonzero(paper.holder[p] == 0)) == list(range(10, 16))
    assert np.flatnonzero(paper.holder[p] == 1).min() == 17
    assert not paper.clash.any()
    cfg = ReservationConfig(slot_length=0.1, horizon=100, stopped_speed=0.1, clearance=2.3)
    wide = ReservationBuilder(cp, cfg, net=net).build(movement, dist, speed, 5.0)
    held = np.flatnonzero(wide.holder[p] == 0)
    assert held[0] in (7, 8) and held[-1] in (17, 18)
    assert list(wide.clash) == [False, True] and list(wide.clashed) == [True, False]
    with pytest.raises(ValueError, match="clearance needs the net"):
        ReservationBuilder(cp, cfg)
    with pytest.raises(Exception, match="clearance"):
        ReservationConfig(clearance=-1.0)


def test_window_arrivals_keep_a_stopped_vehicles_claim():
    # A stands 3 m before the line (the point is 8 m ahead), B comes at 10 m/s from 15 m
    # (20 m ahead). By d/v (the paper) A is on the point from 80 s on, out of the 10 s
    # horizon, and B from 2.0 s to 2.5 s: nobody clashes. With windows each may be there from
    # the earliest time it can get there, accelerating at 2.5 m/s^2: A from
    # sqrt(2 * 8 / 2.5) = 2.53 s (and 13 m at 0.1 m/s is beyond the horizon), B from
    # (sqrt(10^2 + 2 * 2.5 * 20) - 10) / 2.5 = 1.66 s to 2.5 s. So A holds slots 25..99, B
    # 16..24, and B, assigned after A, clashes with it.
    from harl_aim.scenario.config import VehicleSpec
    vehicles = VehicleSpec()
    assert vehicles.accel == 2.5 and vehicles.max_speed == 15.0
    args = (one_point(), np.array([0, 1]), np.array([3.0, 15.0]), np.array([0.0, 10.0]), 5.0)
    paper = build_table(*args, CFG)
    assert not paper.clash.any() and not paper.clashed.any()
    window = ReservationBuilder(args[0], ReservationConfig(arrival="window"), vehicles).build(
        *args[1:], None)
    assert (window.holder[0, 25:] == 0).all() and (window.holder[0, 16:25] == 1).all()
    assert not window.occupied[0, :16].any()
    assert list(window.clash) == [False, True] and list(window.clashed) == [True, False]


def test_earliest_arrival_accelerates_then_cruises():
    t = earliest_arrival(np.array([0.0, -2.0, 8.0, 45.0, 100.0]), np.array([0, 0, 0, 0, 15.0]),
                         accel=2.5, max_speed=15.0)
    # 45 m from rest: 6 s to reach 15 m/s (45 m), so exactly 6 s; at top speed 100 m: 6.67 s
    np.testing.assert_allclose(t, [0.0, 0.0, np.sqrt(2 * 8 / 2.5), 6.0, 100 / 15])
    with pytest.raises(Exception, match="arrival"):
        ReservationConfig(arrival="soon")


def test_entered_order_puts_the_vehicles_inside_the_junction_first():
    """A has crossed its stop line, but its point lies farther on its path than B's on B's, so
    the paper assigns B first (9.5 m from its last point against 10 m) and A clashes; in the
    `entered` order A, who can no longer stop short of the junction, comes first and B, still
    before its line, clashes."""
    points = ConflictPoints(np.zeros((1, 2)), np.array([[0, 1]]), np.array([CROSSING]),
                            np.array([[12.0], [3.0]]))
    movement, dist, speed = np.array([0, 1]), np.array([-2.0, 6.5]), np.array([5.0, 5.0])
    paper = build_table(points, movement, dist, speed, 5.0, CFG)
    assert list(paper.rank) == [1, 0] and list(paper.clash) == [True, False]
    entered = build_table(points, movement, dist, speed, 5.0,
                          ReservationConfig(order="entered"))
    assert list(entered.rank) == [0, 1] and list(entered.clash) == [False, True]
    with pytest.raises(ValueError, match="order"):
        ReservationConfig(order="arrival")


def test_window_yielding_hvs_books_a_standing_hv_at_d_over_v_and_a_moving_one_by_window():
    """The case above with A an HV: standing, it is yielding, so it gets the paper's d/v and B
    goes clear; the same HV moving keeps its window and B clashes; a CAV standing there keeps
    its window too. A standing HV on the point still holds it."""
    from harl_aim.scenario.config import VehicleSpec
    cfg = ReservationConfig(arrival="window-yielding-hvs")
    builder = ReservationBuilder(one_point(), cfg, VehicleSpec())
    movement, dist = np.array([0, 1]), np.array([3.0, 15.0])
    standing_hv = builder.build(movement, dist, np.array([0.0, 10.0]), 5.0, None,
                                np.array([True, False]))
    assert not standing_hv.clash.any() and not standing_hv.clashed.any()
    moving_hv = builder.build(movement, dist, np.array([0.5, 10.0]), 5.0, None,
                              np.array([True, False]))
    assert list(moving_hv.clash) == [False, True]
    standing_cav = builder.build(movement, dist, np.array([0.0, 10.0]), 5.0, None,
                                 np.array([False, False]))
    assert list(standing_cav.clash) == [False, True]
    on_point = builder.build(movement, np.array([-6.0, 15.0]), np.array([0.0, 10.0]), 5.0,
                             None, np.array([True, False]))
    assert (on_point.holder[0] == 0).all() and list(on_point.clash) == [False, True]
    with pytest.raises(ValueError, match="HVs"):
        builder.build(movement, dist, np.array([0.0, 10.0]), 5.0)


def test_go_now_claims_end_when_going_now_would_leave_the_point():
    """A, a CAV standing 3 m before its line, is assigned first. Under the paper's claim it
    holds the point from when it could get there to (d + l)/v at the stopped speed, past the
    horizon, so B, arriving at 10 m/s, clashes; under `go-now` A can still stop, so it holds
    the point from when it could get there (8 m from rest at 2.5 m/s^2: slot 25) until going
    now at 1.875 m/s^2 would have taken it 13 m (slot 37), and B, there from slot 46, is clear,
    holding it only until it would have left going now (slot 51). An HV standing there (with
    window arrivals), which the table cannot start, and A past its line, which can no longer
    stop, keep the long claim; a turn's lower speed limit makes the claim longer."""
    from harl_aim.scenario.config import VehicleSpec
    movement, dist, cav = np.array([0, 1]), np.array([3.0, 60.0]), np.array([False, False])
    net = SimpleNamespace(junction_speeds=np.full(3, 20.0))  # no turn slower than the cars
    paper = ReservationBuilder(one_point(), ReservationConfig(arrival="window"), VehicleSpec())
    go_now = ReservationBuilder(one_point(), ReservationConfig(arrival="window", claim="go-now"),
                                VehicleSpec(), net)
    standing = np.array([0.0, 10.0])
    assert list(paper.build(movement, dist, standing, 5.0, None, cav).clash) == [False, True]
    table = go_now.build(movement, dist, standing, 5.0, None, cav)
    assert not table.clash.any()
    assert list(np.flatnonzero(table.holder[0] == 0)) == list(range(25, 38))
    assert list(np.flatnonzero(table.holder[0] == 1)) == list(range(46, 52))
    hv = go_now.build(movement, dist, standing, 5.0, None, np.array([True, False]))
    assert list(hv.clash) == [False, True]
    inside = go_now.build(movement, np.array([-2.0, 60.0]), np.array([1.0, 10.0]), 5.0, None,
                          cav)
    assert list(inside.clash) == [False, True]  # past its line A is committed: 8 m at 1 m/s
    slow_turn = ReservationBuilder(one_point(), ReservationConfig(claim="go-now"),
                                   VehicleSpec(), SimpleNamespace(junction_speeds=np.full(3, 5.0)))
    capped = slow_turn.build(movement, dist, standing, 5.0, None, cav)
    assert np.flatnonzero(capped.holder[0] == 0)[-1] == 39  # at most 5 m/s: A leaves later
    with pytest.raises(ValueError, match="HVs"):
        go_now.build(movement, dist, standing, 5.0)
    with pytest.raises(ValueError, match="top speed"):
        ReservationBuilder(one_point(), ReservationConfig(claim="go-now"))
    with pytest.raises(ValueError, match="speed limits"):
        ReservationBuilder(one_point(), ReservationConfig(claim="go-now"), VehicleSpec())


def lanes_net(*lanes: str) -> SimpleNamespace:
    """A stand-in for a net whose movement m starts from lane `lanes[m]`."""
    return SimpleNamespace(movements=[SimpleNamespace(from_lane=la) for la in lanes])


def test_committed_order_puts_first_the_vehicles_that_can_no_longer_stop():
    """Neither vehicle has reached its line, so `entered` keeps the paper's order (B, 9.5 m
    from its last point, before A, 20 m) and A clashes; but A, at 10 m/s 8 m before its line,
    needs 20 m to stop at 2.5 m/s^2, so in the `committed` order A comes first and B, which
    can still stop, clashes."""
    points = ConflictPoints(np.zeros((1, 2)), np.array([[0, 1]]), np.array([CROSSING]),
                            np.array([[12.0], [3.0]]))
    movement, dist, speed = np.array([0, 1]), np.array([8.0, 6.5]), np.array([10.0, 5.0])
    for order in ("last-point", "entered"):
        table = build_table(points, movement, dist, speed, 5.0, ReservationConfig(order=order))
        assert list(table.rank) == [1, 0] and list(table.clash) == [True, False]

    def committed(**kw):
        return ReservationBuilder(points, ReservationConfig(order="committed", **kw), None,
                                  lanes_net("a", "b")).build(movement, dist, speed, 5.0)
    assert list(committed().rank) == [0, 1] and list(committed().clash) == [False, True]
    assert list(committed(commit_decel=8.0).rank) == [1, 0]  # A stops in 6.25 m: not committed
    with pytest.raises(ValueError, match="lanes"):
        ReservationBuilder(points, ReservationConfig(order="committed"))


def test_committed_order_never_puts_a_vehicle_before_the_one_ahead_on_its_lane():
    """A (going straight, its last point 12 m in) stands 2 m before its line and B (turning
    off, its last point 3 m in) 9 m behind it on the same lane, 14 m from its last point against
    A's 14 m + a metre: the paper ranks B first, though B cannot get past A. The committed order
    ranks A first; on different lanes it keeps the paper's order."""
    points = ConflictPoints(np.zeros((1, 2)), np.array([[0, 1]]), np.array([CROSSING]),
                            np.array([[12.0], [3.0]]))
    movement, dist, speed = np.array([0, 1]), np.array([3.0, 11.0]), np.zeros(2)
    paper = build_table(points, movement, dist, speed, 5.0, CFG)
    assert list(paper.rank) == [1, 0]
    for lanes, rank in ((("a", "a"), [0, 1]), (("a", "b"), [1, 0])):
        builder = ReservationBuilder(points, ReservationConfig(order="committed"), None,
                                     lanes_net(*lanes))
        assert list(builder.build(movement, dist, speed, 5.0).rank) == rank


def test_committed_order_lets_an_hv_standing_in_the_junction_wait_for_the_cav_it_yields_to():
    """An HV turning left stands 5 m inside the junction, as SUMO holds it for the oncoming
    CAV standing 3 m past its own line. Past their lines both can no longer stop before them,
    and the paper's key ranks the HV first (1 m from its last point, against the CAV's 5 m):
    the CAV would wait for the HV, which waits for it. An HV standing still is not committed,
    so the CAV goes first; once the HV moves, it is committed again and goes first."""
    points = ConflictPoints(np.zeros((1, 2)), np.array([[0, 1]]), np.array([CROSSING]),
                            np.array([[8.0], [4.0]]))
    movement, dist = np.array([0, 1]), np.array([-3.0, -5.0])
    builder = ReservationBuilder(points, ReservationConfig(order="committed"), None,
                                 lanes_net("a", "b"))
    is_hv = np.array([False, True])
    standing = builder.build(movement, dist, np.zeros(2), 5.0, is_hv=is_hv)
    assert list(standing.rank) == [0, 1] and not standing.clash[0]
    moving = builder.build(movement, dist, np.array([0.0, 2.0]), 5.0, is_hv=is_hv)
    assert list(moving.rank) == [1, 0]
    # a CAV standing there is committed as before
    cavs = builder.build(movement, dist, np.zeros(2), 5.0, is_hv=np.zeros(2, bool))
    assert list(cavs.rank) == [1, 0]


def test_a_standing_hv_keeps_out_of_its_point_every_vehicle_that_can_still_stop():
    """The HV turns left and stands 5 m inside the junction, its body (0 to 5 m) on a point
    4.5 m along its path; its last point is 15 m along. A CAV 1 m before its line at 2 m/s (it
    can still stop) needs the first point 3 m past its line: 4 m from its last point against
    the HV's 10 m, so the order ranks it first and the paper's table lets it go, into the HV.
    With `standing_hvs` it clashes (the HV is clashed) and the order stays. A CAV 2 m past its
    line can no longer stop: it keeps going. Once the HV moves it is committed and first
    anyway, and one standing short of the point (its front 0.1 m before it) bars nothing."""
    points = ConflictPoints(np.zeros((2, 2)), np.array([[0, 1], [1, 2]]),
                            np.array([CROSSING, CROSSING]),
                            np.array([[3.0, np.nan], [4.5, 15.0], [np.nan, 6.0]]))
    movement, is_hv = np.array([0, 1]), np.array([False, True])
    before, hv_on, moving = np.array([1.0, -5.0]), np.array([2.0, 0.0]), np.array([2.0, 1.0])

    def table(standing_hvs: int, dist=before, speed=hv_on):
        cfg = ReservationConfig(order="committed", standing_hvs=standing_hvs)
        builder = ReservationBuilder(points, cfg, None, lanes_net("a", "b", "c"))
        return builder.build(movement, dist, speed, 5.0, is_hv=is_hv)

    assert list(table(0).rank) == [0, 1] and not table(0).clash[0]
    on = table(1)
    assert list(on.rank) == [0, 1] and on.clash[0] and on.clashed[1]
    assert (on.holder[0] >= 0).all()  # the HV's claim covers the whole horizon
    assert not table(1, dist=np.array([-2.0, -5.0])).clash[0]
    assert list(table(1, speed=moving).rank) == [1, 0] and table(1, speed=moving).clash[0]
    assert not table(1, dist=np.array([1.0, -4.4])).clash[0]
    with pytest.raises(ValueError, match="HVs"):
        ReservationBuilder(points, ReservationConfig(standing_hvs=1)).build(movement, before,
                                                                            np.zeros(2), 5.0)


def right_of_way_net(yields: list[list[bool]]) -> SimpleNamespace:
    """A stand-in for a net whose movement i yields to movement j where `yields[i][j]`."""
    return SimpleNamespace(yields=np.array(yields))


def test_a_cav_that_can_still_stop_gives_way_to_an_hv_with_the_right_of_way():
    """A, a CAV 2 m before its line at 3 m/s, holds the point 7 m ahead over slots 23-40 and
    is assigned first. B, an HV whose movement has the right of way over A's, 20 m before its
    line at 10 m/s, asks for slots 25-30: the paper's table has B clash, though B does not read
    it; with `hv_right_of_way` A clashes and holds nothing back, so B is clear. At 6 m/s A
    cannot stop (7.2 m at 2.5 m/s^2; B 10 m out then), so it does not give way; an HV that
    yields to A, and a CAV with the right of way, do not make it either. Further out (41 m,
    slots 46-51) B asks for nothing of A's, but the 1 s gap (10 slots) around its claim does.
    Standing at the front of its lane, B asks A for slots from its earliest arrival on."""
    movement, dist, speed = np.array([0, 1]), np.array([2.0, 20.0]), np.array([3.0, 10.0])
    hv, cavs = np.array([False, True]), np.zeros(2, bool)
    a_yields, b_yields = right_of_way_net([[False, True], [False, False]]), \
        right_of_way_net([[False, False], [True, False]])

    def table(net, dist=dist, speed=speed, is_hv=hv, **kw):
        cfg = ReservationConfig(hv_right_of_way=1, **kw)
        return ReservationBuilder(one_point(2), cfg, None, net).build(
            movement, dist, speed, 5.0, is_hv=is_hv)

    paper = build_table(one_point(2), movement, dist, speed, 5.0, CFG)
    assert list(paper.clash) == [False, True] and list(paper.rank) == [0, 1]
    gives = table(a_yields)
    assert list(gives.clash) == [True, False] and list(gives.clashed) == [False, True]
    assert not (gives.holder == 0).any()  # A's requests hold nothing
    committed = table(a_yields, dist=np.array([2.0, 10.0]), speed=np.array([6.0, 10.0]))
    for other in (committed, table(b_yields), table(a_yields, is_hv=cavs)):
        assert list(other.clash) == [False, True]
    far = np.array([2.0, 41.0])
    assert not table(a_yields, dist=far, hv_gap=0.0).clash.any()
    assert list(table(a_yields, dist=far).clash) == [True, False]
    # B standing 4 m out, at the front of its lane: under window-yielding-hvs the order books
    # it at d/v, past the horizon; but it may start whenever SUMO sees its gap, and A would
    # not be that gap: to A it asks from its earliest arrival (9 m from rest at 2.5 m/s^2:
    # slot 26) on. 10 m out, more than a length, it stands in a queue and does not.
    from harl_aim.scenario.config import VehicleSpec
    for b_out, right_of_way, clash in ((4.0, 0, [False, False]), (4.0, 1, [True, False]),
                                       (10.0, 1, [False, False])):
        cfg = ReservationConfig(arrival="window-yielding-hvs", hv_right_of_way=right_of_way)
        t = ReservationBuilder(one_point(2), cfg, VehicleSpec(), a_yields).build(
            movement, np.array([2.0, b_out]), np.array([3.0, 0.0]), 5.0, is_hv=hv)
        assert list(t.clash) == clash, (b_out, right_of_way)
    with pytest.raises(ValueError, match="right of way"):
        ReservationBuilder(one_point(2), ReservationConfig(hv_right_of_way=1))
    with pytest.raises(ValueError, match="HVs"):
        ReservationBuilder(one_point(2), ReservationConfig(hv_right_of_way=1), None,
                           a_yields).build(movement, dist, speed, 5.0)


def test_turn_speeds_have_a_vehicle_leave_each_point_at_its_turns_speed_limit():
    """At 8 m/s, 2.5 m before its line, a vehicle leaves the point 5 m past it (rear 5 m
    behind) at 12.5 m / 8 m/s (slot 15); on a turn limited to 4 m/s, `turn_speeds` has it
    leave at 12.5 m / 4 m/s (slot 31). Its arrival stays d / v (slot 9), and a turn faster
    than the vehicle changes nothing."""
    def held(limit: float, on: int) -> list[int]:
        builder = ReservationBuilder(one_point(1), ReservationConfig(turn_speeds=on), None,
                                     SimpleNamespace(junction_speeds=np.array([limit])))
        table = builder.build(np.array([0]), np.array([2.5]), np.array([8.0]), 5.0)
        return list(np.flatnonzero(table.holder[0] == 0))

    assert held(4.0, 0) == held(20.0, 1) == list(range(9, 16))
    assert held(4.0, 1) == list(range(9, 32))
    with pytest.raises(ValueError, match="speed limits"):
        ReservationBuilder(one_point(1), ReservationConfig(turn_speeds=1))


def test_queues_have_a_vehicle_reach_a_point_no_earlier_than_the_one_ahead_on_its_movement():
    """One point 5 m past every line. L stands 2 m before its line (the paper's d/v: 70 s,
    beyond the horizon); F drives behind it on the same movement at 10 m/s, C and G on the
    others. Without `queues` F claims slots 14-18, as if it could pass L, and clashes with C;
    with it F reaches the point after L, beyond the horizon, and claims nothing. G, as fast
    and as far but on another movement, still claims its slots and clashes with C."""
    movement = np.array([0, 0, 1, 2])  # L, F, C, G
    dist, speed = np.array([2.0, 9.0, 5.0, 9.0]), np.array([0.0, 10.0, 10.0, 10.0])

    def table(on: int):
        return build_table(one_point(), movement, dist, speed, 5.0,
                           ReservationConfig(queues=on))

    off, on = table(0), table(1)
    # C (assigned before F and G) holds 10-15; F, assigned next, what is left of its 14-18
    assert list(off.holder[0, 10:19]) == [2] * 6 + [1] * 3
    assert list(off.clash) == [False, True, False, True]
    assert list(on.holder[0, 10:19]) == [2] * 6 + [3] * 3  # F asks for nothing: G holds 16-18
    assert list(on.clash) == [False, False, False, True]
    assert list(on.rank) == list(off.rank)


def test_an_order_by_time_puts_a_vehicle_at_speed_before_one_standing_nearer():
    """One point 5 m past every line, window arrivals. S stands 1 m before its line (6 m from
    the point); M drives at 15 m/s, far enough out to get there 0.1 s before S can, and still
    on it when S can arrive. By distance S is first and M clashes; by time M is first and S
    clashes."""
    from harl_aim.scenario.config import VehicleSpec

    vehicles = VehicleSpec()
    s_at = earliest_arrival(np.array([6.0]), np.array([0.0]), vehicles.accel,
                            vehicles.max_speed)[0]
    m_to_point = 15.0 * (s_at - 0.1)
    assert m_to_point > 6.0  # M is the farther
    movement = np.array([0, 1])
    dist, speed = np.array([1.0, m_to_point - 5.0]), np.array([0.0, 15.0])

    def table(order_by: str):
        cfg = ReservationConfig(arrival="window", order_by=order_by)
        return ReservationBuilder(one_point(), cfg, vehicles).build(movement, dist, speed, 5.0)

    by_distance, by_time = table("distance"), table("time")
    assert list(by_distance.rank) == [0, 1] and list(by_distance.clash) == [False, True]
    assert list(by_time.rank) == [1, 0] and list(by_time.clash) == [True, False]
    with pytest.raises(ValueError, match="order by time need the vehicles"):
        ReservationBuilder(one_point(), ReservationConfig(order_by="time"))


def test_waiting_credit_ranks_a_vehicle_that_has_stood_long_enough_before_one_at_speed():
    """As above: by time M (at 15 m/s) gets to the point 0.1 s before S (standing at its
    line) can, so M is first. S has stood 0.2 s: with a credit of 1 s per second waited it is
    first and M clashes; with 0.4 s per second (0.08 s) M stays first. M's own waiting counts
    for nothing, as it has none; the time it takes is the order's alone."""
    from harl_aim.scenario.config import VehicleSpec

    vehicles = VehicleSpec()
    s_at = earliest_arrival(np.array([6.0]), np.array([0.0]), vehicles.accel,
                            vehicles.max_speed)[0]
    movement = np.array([0, 1])
    dist, speed = np.array([1.0, 15.0 * (s_at - 0.1) - 5.0]), np.array([0.0, 15.0])

    stood = np.array([0.2, 0.0])

    def table(credit: float, waited=stood):
        cfg = ReservationConfig(arrival="window", order_by="time", waiting_credit=credit)
        return ReservationBuilder(one_point(), cfg, vehicles).build(
            movement, dist, speed, 5.0, waited=waited)

    assert list(table(1.0).rank) == [0, 1] and list(table(1.0).clash) == [False, True]
    assert list(table(0.4).rank) == [1, 0] and list(table(0.4).clash) == [True, False]
    assert list(table(1.0, np.zeros(2)).rank) == [1, 0]
    with pytest.raises(ValueError, match="how long each vehicle has waited"):
        table(1.0, None)
    with pytest.raises(ValueError, match="needs order_by time"):
        ReservationBuilder(one_point(), ReservationConfig(waiting_credit=1.0), vehicles)


def test_to_next_point_is_the_distance_to_the_first_point_not_yet_reached():
    """Points 5 m and 9 m past the line: 2 m before it the next is 7 m ahead, 6 m past it
    3 m ahead, and past both there is none."""
    points = ConflictPoints(np.zeros((2, 2)), np.array([[0, 1], [0, 1]]),
                            np.array([CROSSING, CROSSING]), np.array([[5.0, 9.0], [5.0, 9.0]]))
    ahead = ReservationBuilder(points, CFG).to_next_point(np.array([0, 0, 1]),
                                                          np.array([2.0, -6.0, -10.0]))
    assert list(ahead) == [7.0, 3.0, np.inf]


def test_an_hv_that_can_still_stop_holds_nothing_against_a_vehicle_it_yields_to():
    """B, an HV 8 m before its line at 2 m/s (it can still stop: 0.8 m at 2.5 m/s^2), asks
    for the point 5 m past its line over slots 65-90. A, a CAV 75 m out at 12 m/s whose
    movement B yields to, asks for slots 66-70; C, a CAV of a movement that yields to B's,
    10 m out at 2 m/s, for slots 75-99. Ordered by distance B is first, and A and C clash
    with it, though SUMO will hold B for A. With `hvs_give_way` A is clear and C still clashes.
    B counts against A again where it can no longer stop (here: at a braking of 0.1 m/s^2),
    where its movement does not yield to A's, and within a length of its line (4 m out: slots
    45-70), where SUMO may give it a gap the table does not see. B itself is still marked
    clashed by A (with C out of the way, 300 m out), so its neighbours see it in Lc."""
    points = ConflictPoints(np.zeros((1, 2)), np.array([[0, 1]]), np.array([CROSSING]),
                            np.full((3, 1), 5.0))
    net = right_of_way_net([[False, False, False], [True, False, False],
                            [False, True, False]])
    movement, is_hv = np.array([0, 1, 2]), np.array([False, True, False])
    dist, speed = np.array([75.0, 8.0, 10.0]), np.array([12.0, 2.0, 2.0])

    def table(give_way: int, net=net, dist=dist, **kw):
        cfg = ReservationConfig(hvs_give_way=give_way, **kw)
        return ReservationBuilder(points, cfg, None, net).build(movement, dist, speed, 5.0,
                                                                is_hv=is_hv)

    assert list(table(0).rank) == [2, 0, 1] and list(table(0).clash) == [True, False, True]
    assert list(table(1).clash) == [False, False, True]
    assert list(table(1, commit_decel=0.1).clash) == [True, False, True]
    no_yield = right_of_way_net([[False, False, False], [False, False, False],
                                 [False, True, False]])
    assert list(table(1, net=no_yield).clash) == [True, False, True]
    assert list(table(1, dist=np.array([75.0, 4.0, 10.0])).clash) == [True, False, False]
    alone = table(1, dist=np.array([75.0, 8.0, 300.0]))
    assert list(alone.clash) == [False, False, False]
    assert list(alone.clashed) == [False, True, False]
    with pytest.raises(ValueError, match="right of way"):
        ReservationBuilder(points, ReservationConfig(hvs_give_way=1))
    for cfg, says in ((ReservationConfig(hvs_give_way=1), "hvs_give_way needs"),
                      (ReservationConfig(hvs_give_way=1, standing_hvs=1),
                       "standing_hvs, hvs_give_way need")):
        with pytest.raises(ValueError, match=f"^{says} to know which vehicles are HVs$"):
            ReservationBuilder(points, cfg, None, net).build(movement, dist, speed, 5.0)


def test_front_hvs_have_a_cav_that_can_still_stop_give_way_to_an_hv_standing_at_its_line():
    """B, an HV standing 1 m before its line, yields to A, a CAV 25 m out at 10 m/s (it can
    still stop: 20 m at 2.5 m/s^2). SUMO holds B until A has passed, and B holds A up nowhere
    under `hv_right_of_way` alone. With `front_hvs` A gives way to B from B's earliest arrival
    on (A clashes and holds nothing, B is clear), so that B gets its gap. B standing 10 m out
    is not at the front of its lane (and asks for nothing here: it yields, so its arrival is
    d/v), and A 15 m out can no longer stop: neither gives way."""
    from harl_aim.scenario.config import VehicleSpec
    movement, is_hv = np.array([0, 1]), np.array([False, True])
    b_yields = right_of_way_net([[False, False], [True, False]])

    def clash(front: int, dist=(25.0, 1.0)) -> list[bool]:
        cfg = ReservationConfig(arrival="window-yielding-hvs", hv_right_of_way=1,
                                front_hvs=front)
        t = ReservationBuilder(one_point(2), cfg, VehicleSpec(), b_yields).build(
            movement, np.array(dist), np.array([10.0, 0.0]), 5.0, is_hv=is_hv)
        return [bool(c) for c in t.clash]

    assert clash(0) == [False, False]
    assert clash(1) == [True, False]
    assert clash(1, dist=(25.0, 10.0)) == [False, False]
    assert clash(1, dist=(15.0, 1.0)) == [False, False]
    with pytest.raises(ValueError, match="front_hvs needs hv_right_of_way"):
        ReservationBuilder(one_point(2), ReservationConfig(front_hvs=1), None, b_yields)


def test_front_hvs_count_only_an_hv_at_the_front_of_its_lane_and_of_another_movement():
    """Under `window` arrivals a standing HV asks for its points from its earliest arrival
    wherever it stands. A, a CAV 8 m out at 1 m/s (it can still stop), ranks before B, an HV
    standing before its line that yields to A (A's point lies 0.5 m past its line, B's 12 m
    past its own), and both ask for the point at once. With `front_hvs` A gives way to B
    standing 1 m out (A clashes, B is clear), not to B 10 m out, where the order decides (B
    clashes). C, a CAV 7 m behind such an HV on the HV's own movement at 4 m/s, ranked before
    it by time, does not give way to it: the order decides there too."""
    from harl_aim.scenario.config import VehicleSpec

    def table(dist, speed, movement, is_hv, points, yields, **kw):
        cfg = ReservationConfig(arrival="window", hv_right_of_way=1, front_hvs=1, **kw)
        return ReservationBuilder(points, cfg, VehicleSpec(), right_of_way_net(yields)).build(
            np.array(movement), np.array(dist), np.array(speed), 5.0, is_hv=np.array(is_hv))

    apart = ConflictPoints(np.zeros((1, 2)), np.array([[0, 1]]), np.array([CROSSING]),
                           np.array([[0.5], [12.0]]))
    crossing = dict(speed=[1.0, 0.0], movement=[0, 1], is_hv=[False, True], points=apart,
                    yields=[[False, False], [True, False]])
    front = table([8.0, 1.0], **crossing)
    assert list(front.rank) == [0, 1] and list(front.clash) == [True, False]
    assert list(table([8.0, 10.0], **crossing).clash) == [False, True]
    behind = table([1.0, 7.0], [0.0, 4.0], [1, 1], [True, False], one_point(2),
                   [[False, False], [True, False]], order_by="time")
    assert list(behind.rank) == [1, 0] and list(behind.clash) == [True, False]


def test_with_follow_own_a_vehicle_does_not_clash_with_the_one_ahead_on_its_movement():
    """A and B, one movement, 5 m and 9 m before the line at 5 m/s, ask for the point 5 m past
    it over 2.0-3.0 s and 2.8-3.8 s; C, of another movement, 12 m out, over 3.4-4.4 s. In the
    paper's table B clashes with A, though it can only follow it, and C with B. With
    `follow_own` A and B do not meet, and C still clashes with B."""
    def table(follow_own: int):
        return ReservationBuilder(one_point(2), ReservationConfig(follow_own=follow_own)).build(
            np.array([0, 0, 1]), np.array([5.0, 9.0, 12.0]), np.full(3, 5.0), 5.0)

    paper, follow = table(0), table(1)
    assert list(paper.rank) == list(follow.rank) == [0, 1, 2]
    assert list(paper.clash) == [False, True, True] and list(paper.clashed) == [True, True, False]
    assert list(follow.clash) == [False, False, True]
    assert list(follow.clashed) == [False, True, False]


def test_follow_own_holds_for_an_hv_that_gives_way_and_not_for_one_standing_on_the_point():
    """One movement: A, a CAV 14 m out at 3 m/s, behind B, an HV 8 m out at 2 m/s that can
    still stop (`hvs_give_way` counts B as it ranks against its own movement, which it does not
    yield to): A clashes with B unless `follow_own`. B standing on the point instead (5 m past
    its line) bars A under `standing_hvs`, `follow_own` or not."""
    net = right_of_way_net([[False]])

    def table(dist, speed, **kw):
        return ReservationBuilder(one_point(1), ReservationConfig(**kw), None, net).build(
            np.array([0, 0]), np.array(dist), np.array(speed), 5.0,
            is_hv=np.array([False, True]))

    for follow_own, clash in ((0, [True, False]), (1, [False, False])):
        giving = table([14.0, 8.0], [3.0, 2.0], hvs_give_way=1, follow_own=follow_own)
        assert list(giving.rank) == [1, 0] and list(giving.clash) == clash
        standing = table([10.0, -5.0], [3.0, 0.0], standing_hvs=1, follow_own=follow_own)
        assert list(standing.clash) == [True, False] and list(standing.clashed) == [False, True]


def waiting_net(yields, lanes: tuple[str, ...], waits: list[float]) -> SimpleNamespace:
    """A stand-in for a net with a right of way (`yields`, (M, M)), the lane each movement
    starts from, where SUMO's drivers of each movement wait inside the junction, and turns
    limited to 10 m/s."""
    return SimpleNamespace(yields=np.array(yields), wait_positions=np.array(waits),
                           movements=[SimpleNamespace(from_lane=la) for la in lanes],
                           junction_speeds=np.full(len(lanes), 10.0))


@pytest.mark.sumo
def test_wait_lines_on_the_default_junction_are_the_left_turns_internal_junctions(
        default_scenario):
    """Only the main road's left turns have an internal junction on the default net (SUMO's
    left-turners wait at the end of its first internal lane, 5.01 m in), and it lies short of
    the stretch of the first point they share with a movement that does not yield to them
    (the oncoming straight, 5.7 m in at a clearance of 2.3 m): they wait there, and every
    other movement at its stop line."""
    from harl_aim.scenario.config import VehicleSpec

    net = default_scenario.net
    builder = ReservationBuilder(default_scenario.conflicts,
                                 ReservationConfig(wait_inside=1, clearance=2.3), VehicleSpec(),
                                 net)
    left = np.array([m.name.endswith("left") and m.from_lane[:3] in ("N2C", "S2C")
                     for m in net.movements])
    assert left.sum() == 2
    np.testing.assert_allclose(builder.wait_line[left], net.wait_positions[left])
    assert np.all(net.wait_positions[left] > 4.5) and not builder.wait_line[~left].any()
    assert not ReservationBuilder(default_scenario.conflicts, ReservationConfig(clearance=2.3),
                                  VehicleSpec(), net).wait_line.any()
    with pytest.raises(ValueError, match="wait_inside needs the net"):
        ReservationBuilder(default_scenario.conflicts, ReservationConfig(wait_inside=1))


def test_wait_inside_a_cav_past_its_line_still_gives_way_and_bars_the_point_it_stands_on():
    """Movement 0 turns left: it crosses movement 1, which yields to it, 3 m past its line
    and movement 2, which it yields to, 8 m past; its drivers wait 5 m in. A, a CAV of 0,
    stands 3 m past its line, its front on the first point. B, an HV of 2, comes at 10 m/s 25
    m out; C, a CAV of 1, at 10 m/s 30 m out. Past its line A can no longer stop before it, so
    in the paper's table it does not give way to B; with `wait_inside` it can still stop
    before its wait line: it gives way, 5 m short of the second point, and so holds nothing;
    C, which asks for the first point, clashes all the same, as A stands on it. Before its line, A, clashed at the previous step, holds the first point to
    the horizon's end, as it may stand on it."""
    from harl_aim.scenario.config import VehicleSpec

    points = ConflictPoints(np.zeros((2, 2)), np.array([[0, 1], [0, 2]]),
                            np.array([CROSSING, CROSSING]),
                            np.array([[3.0, 8.0], [6.0, np.nan], [np.nan, 6.0]]))
    net = waiting_net([[False, False, True], [True, False, False], [False, False, False]],
                      ("a", "b", "c"), [5.0, 0.0, 0.0])
    movement, dist = np.array([0, 2, 1]), np.array([-3.0, 25.0, 30.0])
    speed, is_hv = np.array([0.0, 10.0, 10.0]), np.array([False, True, False])

    def table(wait_inside: int, dist=dist, speed=speed, clashed=np.zeros(3, bool)):
        cfg = ReservationConfig(arrival="window", order="committed", claim="go-now",
                                hv_right_of_way=1, wait_inside=wait_inside)
        builder = ReservationBuilder(points, cfg, VehicleSpec(), net)
        return builder.build(movement, dist, speed, 5.0, is_hv=is_hv, clashed_before=clashed)

    paper, waits = table(0), table(1)
    assert not paper.clash[0] and np.isinf(paper.clash_at).all()
    assert list(waits.clash) == [True, False, True] and waits.clash_at[0] == pytest.approx(5.0)
    # giving way, A holds nothing; C is barred by where A stands, not outranked
    assert not (waits.holder == 0).any() and waits.holder[0, 35] == 2
    coming = (np.array([1.0, 80.0, 30.0]), np.array([2.0, 10.0, 10.0]))
    fresh, held = table(1, *coming), table(1, *coming, clashed=np.array([True, False, False]))
    assert not fresh.clash[0] and not (fresh.holder[0, 60:] == 0).any()
    assert (held.holder[0, 20:] == 0).all()
    with pytest.raises(ValueError, match="clashed at the previous step"):
        ReservationBuilder(points, ReservationConfig(wait_inside=1), None, net).build(
            movement, dist, speed, 5.0, is_hv=is_hv)


def test_wait_inside_an_hv_queued_behind_a_cav_waiting_inside_is_not_at_the_front():
    """Two oncoming left turns wait inside the junction, CAVs A (movement 0, lane a) and B
    (movement 2, lane b), each with an HV going straight standing 1 m before its line behind
    it (C on lane a, movement 1; D on lane b, movement 3). A yields to D's movement, B to C's.
    Within a length of its line an HV counts as at the front of its lane and asks of the CAVs
    from its earliest arrival, as SUMO may let it go at once; were C and D at the front, A
    would wait for D, which waits behind B, which waits for C, which waits behind A. Behind a
    vehicle waiting inside, an HV is not at the front, and neither CAV gives way; with B gone,
    D is, and A gives way to it."""
    from harl_aim.scenario.config import VehicleSpec

    points = ConflictPoints(np.zeros((2, 2)), np.array([[0, 3], [2, 1]]),
                            np.array([CROSSING, CROSSING]),
                            np.array([[8.0, np.nan], [np.nan, 8.0], [np.nan, 8.0],
                                      [8.0, np.nan]]))
    yields = np.zeros((4, 4), bool)
    yields[0, 3] = yields[2, 1] = True
    net = waiting_net(yields, ("a", "a", "b", "b"), [5.0, 0.0, 5.0, 0.0])
    cfg = ReservationConfig(arrival="window-yielding-hvs", order="committed", hv_right_of_way=1,
                            wait_inside=1)
    builder = ReservationBuilder(points, cfg, VehicleSpec(), net)
    movement, dist = np.array([0, 1, 2, 3]), np.array([-3.0, 1.0, -3.0, 1.0])
    is_hv = np.array([False, True, False, True])
    both = builder.build(movement, dist, np.zeros(4), 5.0, is_hv=is_hv,
                         clashed_before=np.zeros(4, bool))
    assert not both.clash.any()
    keep = np.array([0, 1, 3])
    alone = builder.build(movement[keep], dist[keep], np.zeros(3), 5.0, is_hv=is_hv[keep],
                          clashed_before=np.zeros(3, bool))
    assert list(alone.clash) == [True, False, False]


def test_lane_queues_a_vehicle_reaches_its_points_behind_the_ones_ahead_on_its_lane():
    """One lane: A, an HV going straight, stands at its line, yielding (under
    `window-yielding-hvs` it reaches its first point 3.5 m in at d/v, past the horizon); B, a
    CAV turning right from the same lane, stands 7 m behind it, and merges 9 m past the line
    into the exit that C, a CAV of the road with the right of way standing at its line, takes
    20 m past its own. B ranks before C (it can reach its last point sooner) and, by `queues`
    alone, claims the merge from its earliest arrival: C clashes, though B cannot move until A
    goes, which may be never. With `lane_queues` B reaches the merge no earlier than A reaches
    its first point, past the horizon, and C is clear."""
    from harl_aim.scenario.config import VehicleSpec

    points = ConflictPoints(np.zeros((2, 2)), np.array([[0, 2], [1, 2]]),
                            np.array([CROSSING, CROSSING]),
                            np.array([[3.5, np.nan], [np.nan, 9.0], [16.0, 20.0]]))
    net = SimpleNamespace(movements=[SimpleNamespace(from_lane=la) for la in ("a", "a", "b")])
    movement, dist = np.array([0, 1, 2]), np.array([0.1, 7.1, 0.5])
    is_hv = np.array([True, False, False])

    def table(lane_queues: int):
        cfg = ReservationConfig(arrival="window-yielding-hvs", order_by="time", queues=1,
                                lane_queues=lane_queues)
        return ReservationBuilder(points, cfg, VehicleSpec(), net).build(
            movement, dist, np.zeros(3), 5.0, is_hv=is_hv)

    queues, lanes = table(0), table(1)
    assert queues.rank[1] < queues.rank[2] and list(queues.clash) == [False, False, True]
    assert not lanes.clash.any() and not (lanes.holder == 1).any()


def test_hvs_wait_inside_an_hv_rolling_to_its_internal_junction_gives_way_there():
    """B, an HV turning left (movement 0, whose drivers SUMO holds 5 m past the line), rolls
    at 1 m/s 3 m past its line towards the point 8 m in that it shares with A's movement,
    which it yields to; A, a CAV, comes at 10 m/s 20 m out. Past its line B is committed and
    first, and under `hvs_give_way` it counts as it ranks there, so A clashes with it and is
    held for a driver that SUMO will stop in front of it. With `hvs_wait_inside` B can still
    stop where it is held (2 m on; 0.2 m at 2.5 m/s^2) and gives way: A is clear, and B is
    marked clashed. At 4 m/s (3.2 m to stop) B has been let go and counts again; so it does
    with no internal junction on its path; and the setting needs `hvs_give_way`."""
    from harl_aim.scenario.config import VehicleSpec

    points = ConflictPoints(np.zeros((1, 2)), np.array([[0, 1]]), np.array([CROSSING]),
                            np.array([[8.0], [6.0]]))
    yields = np.array([[False, True], [False, False]])
    movement, dist, is_hv = np.array([0, 1]), np.array([-3.0, 20.0]), np.array([True, False])

    def table(wait_inside: int, b_speed: float = 1.0, waits=(5.0, 0.0)):
        cfg = ReservationConfig(arrival="window", order="committed", hvs_give_way=1,
                                hvs_wait_inside=wait_inside)
        builder = ReservationBuilder(points, cfg, VehicleSpec(),
                                     waiting_net(yields, ("a", "b"), list(waits)))
        return builder.build(movement, dist, np.array([b_speed, 10.0]), 5.0, is_hv=is_hv)

    ranked = table(0)
    assert list(ranked.rank) == [0, 1] and list(ranked.clash) == [False, True]
    held = table(1)
    assert list(held.clash) == [False, False] and list(held.clashed) == [True, False]
    assert list(table(1, b_speed=4.0).clash) == [False, True]
    assert list(table(1, waits=(0.0, 0.0)).clash) == [False, True]
    with pytest.raises(ValueError, match="^hvs_wait_inside needs hvs_give_way$"):
        ReservationBuilder(points, ReservationConfig(hvs_wait_inside=1), VehicleSpec(),
                           waiting_net(yields, ("a", "b"), [5.0, 0.0]))
