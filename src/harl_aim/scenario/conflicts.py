"""Conflict points of a junction, computed from the internal lanes' shapes of its net.

Two movements conflict where their paths cross, or where they merge onto the same exit lane
(the merge point is the exit of the junction). Movements leaving the same entrance lane only
diverge and follow each other there, so they have no conflict point.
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
        out = np.zeros((self.distance.shape[0],) * 2, dtype=bool)
        out[self.movements[:, 0], self.movements[:, 1]] = True
        return out | out.T

    def of_movement(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Indices of movement m's conflict points in path order, and their distances [m]."""
        row = self.distance[m]
        idx = np.flatnonzero(~np.isnan(row))
        order = np.argsort(row[idx], kind="stable")
        return idx[order], row[idx[order]]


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
