"""Maps SUMO lane ids to codes and a vehicle's lane position to its distance to the stop line."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.scenario.netfile import NetFile

INCOMING, INTERNAL, OUTGOING, OTHER = 0, 1, 2, 3


@dataclass(frozen=True)
class LaneTable:
    """Per lane code: kind, and the terms of dist = base - pos - exit_factor * path_length."""

    ids: tuple[str, ...]
    code: dict[str, int]
    kind: np.ndarray
    base: np.ndarray
    exit_factor: np.ndarray
    path_length: np.ndarray
    """(M,) path length of each movement [m]."""
    paths: _Paths

    @classmethod
    def from_net(cls, net: NetFile) -> LaneTable:
        ids = tuple(net.lanes)
        code = {lane: i for i, lane in enumerate(ids)}
        kind = np.full(len(ids), OTHER)
        base = np.zeros(len(ids))
        exit_factor = np.zeros(len(ids))
        for m in net.movements:
            i = code[m.from_lane]
            kind[i], base[i] = INCOMING, net.lanes[m.from_lane].length
            offset = 0.0
            for lane in m.internal_lanes:
                i = code[lane]
                if kind[i] == INTERNAL and base[i] != -offset:
                    raise ValueError(f"internal lane {lane} lies on two movements' paths")
                kind[i], base[i] = INTERNAL, -offset
                offset += net.lanes[lane].length
            i = code[m.to_lane]
            kind[i], exit_factor[i] = OUTGOING, 1.0
        return cls(ids, code, kind, base, exit_factor, net.path_lengths, _Paths.from_net(net))

    def position(self, movement: np.ndarray, dist: np.ndarray,
                 length: float) -> tuple[np.ndarray, np.ndarray]:
        """Front position (N, 2) [m] and heading (N,) [deg clockwise from north, the direction
        from the back to the front, as SUMO's angle] of vehicles `dist` metres before the stop
        line on their movement's path, from the lanes' shapes."""
        front = self.paths.locate(movement, dist)
        d = front - self.paths.locate(movement, dist + length)
        return front, (90.0 - np.degrees(np.arctan2(d[:, 1], d[:, 0]))) % 360.0

    def dist_to_stop(self, lane: np.ndarray, pos: np.ndarray, movement: np.ndarray) -> np.ndarray:
        return self.base[lane] - pos - self.exit_factor[lane] * self.path_length[movement]



@dataclass(frozen=True)
class _Paths:
    """Each movement's whole path (incoming lane, junction, outgoing lane) as one polyline in
    flat arrays, its vertices keyed by distance to the stop line, so that many vehicles are
    located in one vectorized pass."""

    points: np.ndarray
    dist: np.ndarray
    """Distance to the stop line of each vertex, decreasing along each path [m]."""
    first: np.ndarray
    """Movement m's vertices are points[first[m]:first[m + 1]]."""
    key: np.ndarray
    """movement * stride - dist: increasing over the whole flat array."""
    stride: float

    @classmethod
    def from_net(cls, net: NetFile) -> _Paths:
        points, dists, first = [], [], [0]
        for m in net.movements:
            lane_in, lane_out = net.lanes[m.from_lane], net.lanes[m.to_lane]
            inner, inner_d = net.movement_path(m)
            pieces = [(lane_in, lambda arc, n=lane_in.length: n - arc),
                      (lane_out, lambda arc, p=m.path_length: -(p + arc))]
            (pi, di), (po, do) = (_along(lane, f) for lane, f in pieces)
            pts = np.concatenate([pi, inner[1:], po[1:]])
            d = np.concatenate([di, -inner_d[1:], do[1:]])
            points.append(pts)
            dists.append(d)
            first.append(first[-1] + len(d))
        dist = np.concatenate(dists)
        first_arr = np.array(first)
        owner = np.repeat(np.arange(len(net.movements)), np.diff(first_arr))
        stride = float(np.abs(dist).max()) * 2 + 10.0
        return cls(np.concatenate(points), dist, first_arr, owner * stride - dist, stride)

    def locate(self, movement: np.ndarray, dist: np.ndarray) -> np.ndarray:
        key = movement * self.stride - dist
        j = np.searchsorted(self.key, key, side="right") - 1
        j = np.clip(j, self.first[movement], self.first[movement + 1] - 2)
        a, b = self.points[j], self.points[j + 1]
        span = self.dist[j] - self.dist[j + 1]
        t = np.clip((self.dist[j] - dist) / np.where(span > 0, span, 1.0), 0.0, 1.0)
        return a + t[:, None] * (b - a)


def _along(lane, to_dist) -> tuple[np.ndarray, np.ndarray]:
    """A lane's vertices and their distances to the stop line (lane positions scaled to the
    drawn shape, as SUMO places a vehicle on it)."""
    seg = np.linalg.norm(np.diff(lane.shape, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    scale = lane.length / arc[-1] if arc[-1] > 0 else 1.0
    return lane.shape, to_dist(arc * scale)
