"""Conflict points: count, symmetry, and agreement with a brute-force computation."""

import itertools

import numpy as np
import pytest

from conftest import OWN_NETS, own_net
from harl_aim.scenario.conflicts import CROSSING, MERGE, compute_conflict_points
from harl_aim.scenario.netfile import read_net

pytestmark = pytest.mark.sumo  # every test reads the netconvert-built default junction


def test_count_by_kind(default_scenario):
    cp = default_scenario.conflicts
    # Crossings, per approach pair (R right, S0/S1 straight on lanes 0/1, L left):
    #   straights of perpendicular approaches: 2 x 2 per pair, 4 pairs          = 16
    #   a left turn vs the 2 opposing straights, 4 lefts                         =  8
    #   a left turn vs the 2 straights coming from its left-hand side, 4 lefts   =  8
    #   left vs left of perpendicular approaches, 4 pairs (opposite lefts pass)  =  4
    # Merges: each of the 8 exit lanes receives exactly two movements           =  8
    assert int(np.sum(cp.kind == CROSSING)) == 36
    assert int(np.sum(cp.kind == MERGE)) == 8
    assert cp.count == 44


def test_four_fold_rotational_symmetry(default_scenario):
    cp = default_scenario.conflicts
    center = default_scenario.net.center
    rel = cp.xy - center
    rotated = rel @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # 90 degrees counter-clockwise
    gaps = np.linalg.norm(rotated[:, None, :] - rel[None, :, :], axis=2).min(axis=1)
    assert gaps.max() < 0.05
    # and every movement sees the same conflicts as its rotated counterpart
    counts = [len(cp.of_movement(m.index)[0]) for m in default_scenario.net.movements]
    assert counts[0:4] == counts[4:8] == counts[8:12] == counts[12:16]


def test_distances_ordered_and_inside_the_junction(default_scenario):
    cp = default_scenario.conflicts
    for m in default_scenario.net.movements:
        _, dist = cp.of_movement(m.index)
        assert np.all(np.diff(dist) >= 0)
        assert np.all((dist > 0) & (dist <= m.path_length + 1e-9))


def _dense(points: np.ndarray, step: float = 0.02) -> np.ndarray:
    out = [points[:1]]
    for a, b in itertools.pairwise(points):
        n = max(int(np.linalg.norm(b - a) / step), 1)
        out.append(a + (b - a) * np.linspace(0, 1, n + 1)[1:, None])
    return np.concatenate(out)


@pytest.mark.parametrize("net_name", ["default", *OWN_NETS])
def test_matches_brute_force_from_sumolib_shapes(default_scenario, tmp_path, net_name):
    """Resample every movement's internal-lane shapes (read with sumolib) every 2 cm and find
    the places where two paths come within 5 cm: these must be exactly our conflict points.
    On the default net and on nets built with netconvert's defaults (turnarounds, 3 lanes,
    5 angled arms, a traffic light)."""
    import sumolib  # here, not at the top: the module is collected without SUMO too

    ours = default_scenario.net if net_name == "default" else \
        read_net(own_net(net_name, tmp_path))
    net = sumolib.net.readNet(str(ours.path), withInternal=True)
    movements = ours.movements
    paths = [_dense(np.concatenate([np.array(net.getLane(lane).getShape())
                                    for lane in m.internal_lanes])) for m in movements]
    cp = compute_conflict_points(ours)
    found = []
    for i in range(len(movements)):
        for j in range(i + 1, len(movements)):
            if movements[i].from_lane == movements[j].from_lane:
                continue  # diverging paths share their start on purpose
            d = np.linalg.norm(paths[i][:, None, :] - paths[j][None, :, :], axis=2)
            close = np.argwhere(d < 0.05)
            if len(close) == 0:
                continue
            # one conflict per run of close samples along path i, at its closest pair
            close = close[np.argsort(close[:, 0])]
            for run in np.split(close, np.flatnonzero(np.diff(close[:, 0]) > 10) + 1):
                a, b = run[np.argmin(d[run[:, 0], run[:, 1]])]
                found.append((i, j, (paths[i][a] + paths[j][b]) / 2))
    assert len(found) == cp.count
    for i, j, xy in found:
        ours = cp.xy[(cp.movements[:, 0] == i) & (cp.movements[:, 1] == j)]
        assert np.linalg.norm(ours - xy, axis=1).min() == pytest.approx(0, abs=0.1)


CLEARANCE_M = 2.3  # the reservation methods' default: width 1.8 m plus a lateral gap of 0.5 m


def test_zones_cover_every_conflict_point_and_end_merges_at_the_exit(default_scenario):
    from harl_aim.scenario.conflicts import compute_conflict_zones

    net, cp = default_scenario.net, default_scenario.conflicts
    zones = compute_conflict_zones(net, CLEARANCE_M)
    assert np.all(zones.leave[~np.isnan(zones.enter)] > zones.enter[~np.isnan(zones.enter)])
    for p in range(cp.count):
        i, j = cp.movements[p]
        mine = np.flatnonzero((zones.movements[:, 0] == i) & (zones.movements[:, 1] == j))
        assert len(mine) > 0, f"point {p} has no zone"
        # the point lies inside one zone of the pair, on both paths
        inside = [(zones.enter[i, z] <= cp.distance[i, p] <= zones.leave[i, z])
                  and (zones.enter[j, z] <= cp.distance[j, p] <= zones.leave[j, z]) for z in mine]
        assert any(inside), f"point {p} lies in none of its pair's zones"
    for z in np.flatnonzero(zones.kind == MERGE):
        for m in zones.movements[z]:
            assert zones.leave[m, z] == pytest.approx(net.movements[m].path_length, abs=0.3)


def test_zones_are_exactly_where_paths_come_closer_than_the_clearance(default_scenario):
    """Brute force on paths resampled every 2 cm: two movements from different lanes share a
    zone exactly when their paths come closer than the clearance somewhere, passing paths that
    never cross included."""
    from harl_aim.scenario.conflicts import compute_conflict_zones

    net = default_scenario.net
    zones = compute_conflict_zones(net, CLEARANCE_M)
    shares = zones.conflicting_movements()
    ms = net.movements
    paths = [_dense(net.movement_path(m)[0]) for m in ms]
    for i, j in itertools.combinations(range(len(ms)), 2):
        if ms[i].from_lane == ms[j].from_lane:
            assert not shares[i, j]
            continue
        gap = np.linalg.norm(paths[i][:, None, :] - paths[j][None, :, :], axis=2).min()
        # away from the clearance, where 25 cm sampling and 2 cm sampling could disagree
        if abs(gap - CLEARANCE_M) > 0.05:
            assert shares[i, j] == (gap < CLEARANCE_M), (i, j, gap)


def test_point_extents_widen_each_point_to_its_zone(default_scenario):
    """The table's widened points: the paper's points at clearance 0; at a clearance, each
    point's stretch holds the point, and where two straight paths cross at a right angle the
    other path is nearer than the clearance exactly within the clearance of the point."""
    from harl_aim.scenario.conflicts import point_extents

    net, cp = default_scenario.net, default_scenario.conflicts
    enter, leave = point_extents(net, cp, 0.0)
    np.testing.assert_array_equal(enter, cp.distance)
    np.testing.assert_array_equal(leave, cp.distance)
    enter, leave = point_extents(net, cp, CLEARANCE_M)
    passes = ~np.isnan(cp.distance)
    np.testing.assert_array_equal(~np.isnan(enter), passes)
    assert np.all(enter[passes] <= cp.distance[passes])
    assert np.all(leave[passes] >= cp.distance[passes])
    assert np.all(leave[passes] - enter[passes] > CLEARANCE_M)
    ms = net.movements
    square = 0
    for p, (i, j) in enumerate(cp.movements):
        axes = {ms[i].from_edge[0] in "NS", ms[j].from_edge[0] in "NS"}
        if ms[i].direction == ms[j].direction == "s" and axes == {True, False}:
            square += 1
            for m in (i, j):
                assert enter[m, p] == pytest.approx(cp.distance[m, p] - CLEARANCE_M, abs=0.3)
                assert leave[m, p] == pytest.approx(cp.distance[m, p] + CLEARANCE_M, abs=0.3)
    assert square == 16  # 4 north-south straight lanes x 4 east-west ones
    wider, _ = point_extents(net, cp, 2 * CLEARANCE_M)
    assert np.all(wider[passes] <= enter[passes])


def test_shared_stretches_end_where_paths_from_one_lane_part(default_scenario):
    """Two movements from the same entrance lane share their path's start: the stretch ends
    exactly where the first's path gets `clearance` away from the second's (brute force at
    2 cm), inside the junction; every pair from different lanes has none."""
    from harl_aim.scenario.conflicts import shared_stretches

    net = default_scenario.net
    stretch = shared_stretches(net, CLEARANCE_M)
    ms = net.movements
    for i, j in itertools.permutations(range(len(ms)), 2):
        if ms[i].from_lane != ms[j].from_lane:
            assert np.isnan(stretch[i, j])
            continue
        points, dists = net.movement_path(ms[i])
        assert 0 < stretch[i, j] < dists[-1]
        other = _dense(net.movement_path(ms[j])[0])
        for d, near in ((stretch[i, j] - 0.3, True), (stretch[i, j] + 0.3, False)):
            at = np.array([np.interp(d, dists, points[:, 0]), np.interp(d, dists, points[:, 1])])
            assert (np.linalg.norm(other - at, axis=1).min() < CLEARANCE_M) == near, (i, j, d)
