"""Where a vehicle is, from the one number read from SUMO each step: its distance to the stop
line along its movement's path. Lane, position and heading all follow from the net's shapes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.scenario.netfile import NetFile


@dataclass(frozen=True)
class LaneTable:
    ids: tuple[str, ...]
    """SUMO lane id of each lane code."""
    code: dict[str, int]
    incoming_length: np.ndarray
    """(M,) length of each movement's entrance lane [m]."""
    path_length: np.ndarray
    """(M,) distance from the stop line to the junction exit along each movement's path [m]."""
    _lane_key: np.ndarray
    _lane_code: np.ndarray
    _stride: float
    paths: _PathPolylines

    @classmethod
    def from_net(cls, net: NetFile) -> LaneTable:
        ids = tuple(net.lanes)
        code = {lane: i for i, lane in enumerate(ids)}
        stride = 2 * max(la.length for la in net.lanes.values()) + 2 * max(net.path_lengths) + 10
        keys, codes = [], []
        for m in net.movements:
            # each lane of the path, with the distance to the stop line where it begins
            starts = [(m.from_lane, np.inf)]
            offset = 0.0
            for lane in m.internal_lanes:
                starts.append((lane, -offset))
                offset += net.lanes[lane].length
            starts.append((m.to_lane, -offset))
            for lane, start in starts:
                # a lane holds lane positions (0, length]: dist in [start - length, start)
                keys.append(m.index * stride - min(start, stride / 2))
                codes.append(code[lane])
        order = np.argsort(keys, kind="stable")
        incoming = np.array([net.lanes[m.from_lane].length for m in net.movements])
        return cls(ids, code, incoming, net.path_lengths, np.array(keys)[order],
                   np.array(codes)[order], stride, _PathPolylines.from_net(net))

    def lane_at(self, movement: np.ndarray, dist: np.ndarray) -> np.ndarray:
        """Lane code of vehicles `dist` metres before the stop line on their movement's path."""
        j = np.searchsorted(self._lane_key, movement * self._stride - dist, side="left") - 1
        return self._lane_code[j]

    def position(self, movement: np.ndarray, dist: np.ndarray,
                 length: float) -> tuple[np.ndarray, np.ndarray]:
        """Front position (N, 2) [m] and heading (N,) [deg clockwise from north, the direction
        from the back to the front, as SUMO's angle] of vehicles `dist` metres before the stop
        line on their movement's path, from the lanes' shapes."""
        n = len(dist)
        x, y = self.paths.locate(np.concatenate([movement, movement]),
                                 np.concatenate([dist, dist + length]))
        heading = np.degrees(np.arctan2(x[:n] - x[n:], y[:n] - y[n:])) % 360.0
        return np.stack([x[:n], y[:n]], axis=1), heading


@dataclass(frozen=True)
class _PathPolylines:
    """Each movement's whole path (incoming lane, junction, outgoing lane) as one polyline in
    flat arrays, its vertices keyed by distance to the stop line, so that many vehicles are
    located in one vectorized pass."""

    x: np.ndarray
    y: np.ndarray
    dx: np.ndarray
    """x of the next vertex minus x of this one (0 after a path's last vertex) [m]."""
    dy: np.ndarray
    dist: np.ndarray
    """Distance to the stop line of each vertex, decreasing along each path [m]."""
    first: np.ndarray
    """Movement m's vertices are points[first[m]:first[m + 1]]."""
    key: np.ndarray
    """movement * stride - dist: increasing over the whole flat array."""
    stride: float
    inv_span: np.ndarray
    """1 / (dist drop) of the segment starting at each vertex; 0 for empty ones."""

    @classmethod
    def from_net(cls, net: NetFile) -> _PathPolylines:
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
        span = np.append(dist[:-1] - dist[1:], 0.0)
        inv_span = np.divide(1.0, span, out=np.zeros_like(span), where=span > 0)
        pts = np.concatenate(points)
        step = np.vstack([np.diff(pts, axis=0), [0.0, 0.0]])
        return cls(pts[:, 0].copy(), pts[:, 1].copy(), step[:, 0].copy(), step[:, 1].copy(),
                   dist, first_arr, owner * stride - dist, stride, inv_span)

    def locate(self, movement: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x and y [m] of points `dist` metres before the stop line on the movements' paths,
        clamped to the paths' ends."""
        j = np.searchsorted(self.key, movement * self.stride - dist, side="right") - 1
        j = np.minimum(np.maximum(j, self.first[movement]), self.first[movement + 1] - 2)
        t = np.minimum(np.maximum((self.dist[j] - dist) * self.inv_span[j], 0.0), 1.0)
        return self.x[j] + t * self.dx[j], self.y[j] + t * self.dy[j]


def _along(lane, to_dist) -> tuple[np.ndarray, np.ndarray]:
    """A lane's vertices and their distances to the stop line (lane positions scaled to the
    drawn shape, as SUMO places a vehicle on it)."""
    seg = np.linalg.norm(np.diff(lane.shape, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    scale = lane.length / arc[-1] if arc[-1] > 0 else 1.0
    return lane.shape, to_dist(arc * scale)
