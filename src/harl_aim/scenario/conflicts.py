"""Conflict points of a junction, computed from the internal lanes' shapes of its net.

Two movements conflict where their paths cross, or where they merge onto the same exit lane
(the merge point is the exit of the junction). Movements leaving the same entrance lane only
diverge and follow each other there, so they have no conflict point; `shared_stretches` says
how far into the junction one of them still follows the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.scenario.netfile import NetFile

CROSSING, MERGE = 0, 1


@dataclass(frozen=True)
class ConflictPoints:
    """All conflict points of one junction, as arrays over points P and movements M."""

    xy: np.ndarray
    """(P, 2) position of each point [m]."""
    movements: np.ndarray
    """(P, 2) the two movements that meet at each point."""
    kind: np.ndarray
    """(P,) CROSSING or MERGE."""
    distance: np.ndarray
    """(M, P) distance of each point from each movement's stop line along its path [m];
    NaN where the movement does not pass the point."""

    @property
    def count(self) -> int:
        return len(self.xy)

    def conflicting_movements(self) -> np.ndarray:
        """(M, M) True where two movements share at least one conflict point."""
        return _pair_matrix(self.movements, self.distance.shape[0])

    def of_movement(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Indices of movement m's conflict points in path order, and their distances [m]."""
        row = self.distance[m]
        idx = np.flatnonzero(~np.isnan(row))
        order = np.argsort(row[idx], kind="stable")
        return idx[order], row[idx[order]]


def _pair_matrix(pairs: np.ndarray, n_movements: int) -> np.ndarray:
    """(M, M) True for every pair of movements listed in `pairs` (K, 2), both ways."""
    out = np.zeros((n_movements, n_movements), dtype=bool)
    out[pairs[:, 0], pairs[:, 1]] = True
    return out | out.T


def _segment_intersections(a: np.ndarray, b: np.ndarray) -> list[tuple[int, float, int, float]]:
    """(segment of a, fraction along it, segment of b, fraction) for each proper crossing."""
    p, r = a[:-1], np.diff(a, axis=0)  # (Na, 2)
    q, s = b[:-1], np.diff(b, axis=0)  # (Nb, 2)
    rxs = r[:, None, 0] * s[None, :, 1] - r[:, None, 1] * s[None, :, 0]
    qp = q[None, :, :] - p[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[None, :, 1] - qp[..., 1] * s[None, :, 0]) / rxs
        u = (qp[..., 0] * r[:, None, 1] - qp[..., 1] * r[:, None, 0]) / rxs
    # half-open on the segments' ends so a crossing on a shared vertex is found once
    hit = (np.abs(rxs) > 1e-12) & (t >= 0) & (t < 1) & (u >= 0) & (u < 1)
    return [(int(i), float(t[i, j]), int(j), float(u[i, j])) for i, j in zip(*np.nonzero(hit))]


def compute_conflict_points(net: NetFile) -> ConflictPoints:
    paths = [net.movement_path(m) for m in net.movements]
    xy, pairs, kinds, dists = [], [], [], []
    ms = net.movements
    for i in range(len(ms)):
        for j in range(i + 1, len(ms)):
            if ms[i].from_lane == ms[j].from_lane:
                continue
            (pa, da), (pb, db) = paths[i], paths[j]
            if ms[i].to_lane == ms[j].to_lane:
                xy.append((pa[-1] + pb[-1]) / 2)
                pairs.append((i, j))
                kinds.append(MERGE)
                dists.append((da[-1], db[-1]))
                continue
            for si, t, sj, u in _segment_intersections(pa, pb):
                xy.append(pa[si] + t * (pa[si + 1] - pa[si]))
                pairs.append((i, j))
                kinds.append(CROSSING)
                dists.append((da[si] + t * (da[si + 1] - da[si]),
                              db[sj] + u * (db[sj + 1] - db[sj])))
    n_points = len(xy)
    distance = np.full((len(ms), n_points), np.nan)
    for k, ((i, j), (di, dj)) in enumerate(zip(pairs, dists)):
        distance[i, k], distance[j, k] = di, dj
    return ConflictPoints(np.array(xy, dtype=float).reshape(-1, 2),
                          np.array(pairs, dtype=int).reshape(-1, 2), np.array(kinds, dtype=int),
                          distance)


ZONE_SAMPLE_M = 0.25
"""Spacing [m] at which paths are sampled to find where two vehicles' bodies could touch."""


@dataclass(frozen=True)
class ConflictZones:
    """Where two movements' vehicles could touch: the stretches of both paths along which the
    centre lines come closer than a clearance (a vehicle's width plus a lateral gap). A
    crossing at a shallow angle and a merge give long zones, a right-angled crossing a short
    one, and paths that pass each other close without crossing (opposite left turns) get a
    zone too. Reservation-based control books these zones; HARL's table (`ConflictPoints`)
    keeps the paper's points."""

    movements: np.ndarray
    """(Z, 2) the two movements of each zone."""
    kind: np.ndarray
    """(Z,) CROSSING or MERGE (both movements end on the same lane)."""
    xy: np.ndarray
    """(Z, 2) the middle of the closest approach of the two paths [m]."""
    enter: np.ndarray
    """(M, Z) distance from each movement's stop line at which its path enters the zone [m];
    NaN where the movement is not one of the zone's two."""
    leave: np.ndarray
    """(M, Z) distance at which its path leaves the zone [m]."""

    @property
    def count(self) -> int:
        return len(self.kind)

    def of_movement(self, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Movement m's zones in the order it enters them, with their enter and leave
        distances [m]."""
        idx = np.flatnonzero(~np.isnan(self.enter[m]))
        idx = idx[np.argsort(self.enter[m, idx], kind="stable")]
        return idx, self.enter[m, idx], self.leave[m, idx]

    def conflicting_movements(self) -> np.ndarray:
        """(M, M) True where two movements share at least one zone."""
        return _pair_matrix(self.movements, self.enter.shape[0])


def _resample(points: np.ndarray, dists: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A polyline sampled every ZONE_SAMPLE_M or closer, with the path distance of each sample."""
    n = max(int(np.ceil((dists[-1] - dists[0]) / ZONE_SAMPLE_M)), 1)
    s = np.linspace(dists[0], dists[-1], n + 1)
    return np.column_stack([np.interp(s, dists, points[:, 0]),
                            np.interp(s, dists, points[:, 1])]), s


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[first, last] index of each run of True in a 1-D mask."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    first, last = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return list(zip(first.tolist(), last.tolist()))


def compute_conflict_zones(net: NetFile, clearance: float) -> ConflictZones:
    """Every zone of every pair of movements from different entrance lanes, where their paths
    come closer than `clearance` [m]."""
    paths = [_resample(*net.movement_path(m)) for m in net.movements]
    ms = net.movements
    pairs, kinds, xys, spans = [], [], [], []
    for i in range(len(ms)):
        for j in range(i + 1, len(ms)):
            if ms[i].from_lane == ms[j].from_lane:
                continue
            (pa, sa), (pb, sb) = paths[i], paths[j]
            d = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)
            close = d < clearance
            if not close.any():
                continue
            # a zone is a run of close samples along path i with the run of path j they touch
            for a0, a1 in _runs(close.any(axis=1)):
                touched = close[a0:a1 + 1].any(axis=0)
                b0, b1 = int(np.argmax(touched)), len(touched) - 1 - int(np.argmax(touched[::-1]))
                sub = d[a0:a1 + 1, b0:b1 + 1]
                ia, ib = np.unravel_index(np.argmin(sub), sub.shape)
                pairs.append((i, j))
                kinds.append(MERGE if ms[i].to_lane == ms[j].to_lane and a1 == len(sa) - 1
                             and b1 == len(sb) - 1 else CROSSING)
                xys.append((pa[a0 + ia] + pb[b0 + ib]) / 2)
                spans.append((sa[a0], sa[a1], sb[b0], sb[b1]))
    enter = np.full((len(ms), len(pairs)), np.nan)
    leave = np.full_like(enter, np.nan)
    for z, ((i, j), (ea, la, eb, lb)) in enumerate(zip(pairs, spans)):
        enter[i, z], leave[i, z], enter[j, z], leave[j, z] = ea, la, eb, lb
    return ConflictZones(np.array(pairs, dtype=int).reshape(-1, 2), np.array(kinds, dtype=int),
                         np.array(xys, dtype=float).reshape(-1, 2), enter, leave)


def shared_stretches(net: NetFile, clearance: float) -> np.ndarray:
    """(M, M) for two movements from the same entrance lane: how far past the stop line [m] the
    first one's path stays closer than `clearance` to the second's, so that a vehicle of the
    second still follows a vehicle of the first there (SUMO's car following does not see a
    leader on another internal lane once right of way is ignored in the junction); NaN for
    every other pair."""
    ms = net.movements
    paths = [_resample(*net.movement_path(m)) for m in ms]
    out = np.full((len(ms), len(ms)), np.nan)
    for i in range(len(ms)):
        for j in range(len(ms)):
            if i == j or ms[i].from_lane != ms[j].from_lane:
                continue
            (pa, sa), (pb, _) = paths[i], paths[j]
            close = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2).min(axis=1) \
                < clearance
            # the paths start together at the line: the first run of close samples is theirs
            out[i, j] = sa[_runs(close)[0][1]] if close[0] else 0.0
    return out


def point_extents(net: NetFile, points: ConflictPoints,
                  clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """(M, P) each conflict point widened along each of its two paths to the conflict zone
    (`compute_conflict_zones` at `clearance`) that holds it: the distances from the stop line
    at which the movement's path enters and leaves the stretch where its vehicles could touch
    the other movement's. NaN where the movement does not pass the point; a point no zone holds
    (a clearance finer than the zones' sampling) keeps its own distance at both ends."""
    enter, leave = points.distance.copy(), points.distance.copy()
    if clearance <= 0 or points.count == 0:
        return enter, leave
    zones = compute_conflict_zones(net, clearance)
    for k, (i, j) in enumerate(points.movements):
        di, dj = points.distance[i, k], points.distance[j, k]
        of_pair = np.flatnonzero((zones.movements[:, 0] == i) & (zones.movements[:, 1] == j))
        # the zone around the point on both paths, to the sampling's resolution
        z = next((z for z in of_pair
                  if zones.enter[i, z] - ZONE_SAMPLE_M <= di <= zones.leave[i, z] + ZONE_SAMPLE_M
                  and zones.enter[j, z] - ZONE_SAMPLE_M <= dj <= zones.leave[j, z] + ZONE_SAMPLE_M),
                 None)
        if z is not None:
            enter[i, k], leave[i, k] = min(zones.enter[i, z], di), max(zones.leave[i, z], di)
            enter[j, k], leave[j, k] = min(zones.enter[j, z], dj), max(zones.leave[j, z], dj)
    return enter, leave
