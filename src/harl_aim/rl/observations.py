"""The observations of HARL's four agents, built for many CAVs at once from one snapshot and
its reservation table (the paper's section "Hierarchical adversarial mechanism").

    s1 = [x, G]       s2 = [x, G, a1]       s3 = [x, R]       s4 = [x, R', a3]

- x  (N_c, 6): the ego's features, in the one-hot row of its connection (zeros elsewhere);
- G  (N_c, 9, 6): per connection, the nine vehicles nearest the junction (ego excluded);
- R, R' (L_r, L_r, 3): ego-centred occupancy grids, channels straight / left-turning / in
  conflict with ego, each cell 0 or the occupant's speed (at least STOPPED_MARK).

Vehicle features, all in [0, 1] or [-1, 1]: x and y relative to the junction centre over
`position_scale` (clipped to [-1, 1]), speed over the vehicles' maximum speed ([0, 1]),
heading in degrees over 360 ([0, 1)), is-left-turn (0/1), in-conflict (0/1). The upper actions
a1, a3 are appended by the decision process (rl/process.py). The choices behind each are in
docs/design.md ("Observations").

`layout="local"` (beyond the paper) makes x and G independent of the junction's layout, so that
one policy can be trained on several nets and run on a net it never saw:
- x  (7,): the ego alone: speed, signed distance to its stop line over `position_scale`, left,
  right, in-conflict, inside the junction, its path's length through the junction over 50 m;
  with `stopping` 1, two more: the distance to where it must be able to stop (its line; past
  it, the next conflict point it has not reached) over `position_scale` (1 where there is
  none), and its speed margin there, the highest speed from which it can still stop before
  that point at the `roll` rule's braking less its speed, over the maximum speed, in [-1, 1]
  (1 where there is none; docs/design.md, "Stopping inputs");
- G  (K, 10): the K = `neighbours` vehicles nearest the ego within `neighbour_range`, nearest
  first, in the ego's frame: present, forward and right offsets over the range, speed,
  relative heading (sin, cos), HV, movements conflict, in conflict with the ego in the table,
  signed distance to their stop line over `position_scale`; zeros where there are fewer.
R and R' are ego-centred already and stay as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.config import FieldError, check_fields, param
from harl_aim.reservation.table import ReservationTable
from harl_aim.scenario.build import Scenario
from harl_aim.sim.snapshot import Snapshot

N_FEATURES = 6
N_NEAREST = 9
LAYOUTS = ("flat", "local")
EGO_CONFLICTS = ("either", "clash")
N_EGO_LOCAL = 7
N_EGO_STOPPING = 2
N_NEIGHBOUR_LOCAL = 10
JUNCTION_PATH_SCALE_M = 50.0
#: Value of a grid cell holding a stopped vehicle: the paper's "speed of the occupant" would be
#: 0, the same as an empty cell, and a vehicle standing in the junction must not be invisible.
STOPPED_MARK = 0.05


@dataclass(frozen=True)
class ObservationConfig:
    grid_size: int = param(15, "side L_r of the occupancy grids R and R'", "cells", ge=1)
    cell: float = param(2.0, "cell side of R (agent 3)", "m", gt=0)
    cell_fine: float = param(1.0, "cell side of R' (agent 4): half the field, twice as fine",
                             "m", gt=0)
    position_scale: float = param(300.0, "x, y are divided by this distance from the centre",
                                  "m", gt=0)
    layout: str = param("flat", "x and G: flat (per connection, the paper's) or local (the ego "
                        "and its nearest vehicles, the same on every junction)",
                        choices=LAYOUTS)
    neighbours: int = param(12, "vehicles in G with layout local", "", ge=1, le=64)
    neighbour_range: float = param(100.0, "radius of G with layout local", "m", gt=0)
    ego_conflict: str = param("either", "the ego's own in-conflict feature: in the set Lc, "
                              "clashing or clashed (either, the paper), or clashing alone, the "
                              "table asking it to give way (clash; docs/design.md, 'Teaching "
                              "the table's rule')", choices=EGO_CONFLICTS)
    stopping: int = param(0, "with layout local, the ego's distance to where it must be able "
                          "to stop and its speed margin there as two more inputs (1; "
                          "docs/design.md, 'Stopping inputs'), or not (0)", "", ge=0, le=1)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.stopping and self.layout != "local":
            raise FieldError("stopping", "needs layout local: the flat view has no place for "
                             "the ego's own inputs")

    @property
    def n_ego(self) -> int:
        """Inputs of the ego's own row x with layout local."""
        return N_EGO_LOCAL + N_EGO_STOPPING * self.stopping


@dataclass(frozen=True)
class Observations:
    """Arrays for the egos given, row e of each is ego e."""

    x: np.ndarray
    """(E, N_c, 6); with layout local (E, 7), (E, 9) with stopping inputs"""
    G: np.ndarray
    """(E, N_c, 9, 6); with layout local (E, K, 10)"""
    R: np.ndarray
    """(E, L_r, L_r, 3)"""
    R_fine: np.ndarray
    """(E, L_r, L_r, 3): the paper's R'."""

    def subset(self, pick: np.ndarray) -> Observations:
        """The observations of the egos selected by `pick` (a mask or indices)."""
        return Observations(self.x[pick], self.G[pick], self.R[pick], self.R_fine[pick])

    def flat(self, agent: int, upper_action: np.ndarray | None = None) -> np.ndarray:
        """State vectors s_1..s_4 (E, dim), flattened and concatenated as in the paper."""
        e = len(self.x)
        parts = {1: (self.x, self.G), 2: (self.x, self.G), 3: (self.x, self.R),
                 4: (self.x, self.R_fine)}[agent]
        out = [p.reshape(e, int(np.prod(p.shape[1:]))) for p in parts]
        if agent in (2, 4):
            if upper_action is None:
                raise ValueError(f"agent {agent} sees the upper agent's action")
            out.append(np.asarray(upper_action, dtype=float).reshape(e, 1))
        return np.concatenate(out, axis=1)

    def flat_single(self, zone: np.ndarray) -> np.ndarray:
        """The single-level agent's state (E, dim): [x, G, R, zone one-hot (area, junction)],
        everything one agent needs to drive a CAV through both zones."""
        e = len(self.x)
        parts = [self.x, self.G, self.R]
        return np.concatenate([p.reshape(e, int(np.prod(p.shape[1:]))) for p in parts]
                              + [np.eye(2)[zone].reshape(e, 2)], axis=1)


class ObservationBuilder:
    def __init__(self, scenario: Scenario, cfg: ObservationConfig | None = None) -> None:
        self.cfg = cfg or ObservationConfig()
        net = scenario.net
        self.n_connections = len(net.movements)
        self.center = net.center
        self.max_speed = scenario.vehicles.max_speed
        self.is_left = np.array([m.is_left for m in net.movements], dtype=float)
        self.path_length = net.path_lengths
        self.conflicting = scenario.conflicts.conflicting_movements()
        self.is_right = np.array([m.direction in ("r", "R") for m in net.movements], dtype=float)

    def empty(self) -> Observations:
        """No egos: the shapes alone (the length of every state vector follows from them)."""
        side, n_c, cfg = self.cfg.grid_size, self.n_connections, self.cfg
        grid = np.zeros((0, side, side, 3))
        if cfg.layout == "local":
            return Observations(np.zeros((0, cfg.n_ego)),
                                np.zeros((0, cfg.neighbours, N_NEIGHBOUR_LOCAL)), grid, grid)
        return Observations(np.zeros((0, n_c, N_FEATURES)),
                            np.zeros((0, n_c, N_NEAREST, N_FEATURES)), grid, grid)

    def features(self, snap: Snapshot, in_conflict: np.ndarray) -> np.ndarray:
        """(N, 6) features of every vehicle of the snapshot."""
        cfg = self.cfg
        rel = np.clip((snap.xy - self.center) / cfg.position_scale, -1.0, 1.0)
        return np.column_stack([
            rel, np.clip(snap.speed / self.max_speed, 0.0, 1.0), (snap.angle % 360.0) / 360.0,
            self.is_left[snap.movement], in_conflict.astype(float)]).astype(np.float32)

    def observe(self, snap: Snapshot, table: ReservationTable, egos: np.ndarray,
                stopping: tuple[np.ndarray, np.ndarray] | None = None) -> Observations:
        """Observations of the vehicles at snapshot rows `egos` (typically every CAV).
        `stopping` (with `ObservationConfig.stopping` only): per ego, the distance to where it
        must be able to stop [m] (inf: nowhere) and the highest speed from which it still can
        [m/s], as the decision process's `roll` rule reckons them."""
        cfg, n_c = self.cfg, self.n_connections
        egos = np.asarray(egos, dtype=np.int64)
        n_e = len(egos)
        lc = table.in_conflict
        # the ego's own flag (column 5 of the features, which only x keeps); its neighbours'
        # flags in G and the grids are computed from lc, "in the set Lc", either way
        flag = table.clash if cfg.ego_conflict == "clash" else lc
        feats = self.features(snap, flag)
        m = snap.movement
        if cfg.layout == "local":
            x, G = self._local(snap, lc, egos, flag)
            if cfg.stopping:
                if stopping is None:
                    raise ValueError("ObservationConfig.stopping needs the egos' stopping "
                                     "points and speeds")
                x = np.column_stack([x, self._stopping(snap.speed[egos], *stopping)])
            R, R_fine = self._grids(snap, feats, egos, lc, (cfg.cell, cfg.cell_fine))
            return Observations(x, G, R, R_fine)

        x = np.zeros((n_e, n_c, N_FEATURES), dtype=np.float32)
        x[np.arange(n_e), m[egos]] = feats[egos]

        # per connection, the ten vehicles nearest the junction (nine plus the ego's place)
        nearest = self._nearest(snap, N_NEAREST + 1)

        # one table of the nine for everybody; an ego among the first ten of its own
        # connection sees that connection's list without itself
        padded = np.vstack([feats, np.zeros((1, N_FEATURES), dtype=np.float32)])
        base = padded[nearest[:, :N_NEAREST]]  # (N_c, 9, 6); index -1 is the zero row
        G = np.broadcast_to(base, (n_e, n_c, N_NEAREST, N_FEATURES)).copy()
        # in conflict with ego: movements cross or merge, and both are in the set Lc
        lc_pad = np.append(lc, False)
        mov_pad = np.append(m, 0)
        G[..., 5] = (self.conflicting[m[egos]][:, :, None]
                     & lc_pad[nearest[:, :N_NEAREST]][None] & lc[egos][:, None, None])
        own = nearest[m[egos]]  # (E, 10)
        is_self = own == egos[:, None]
        hit = np.flatnonzero(is_self.any(axis=1))
        if len(hit):
            fixed = _drop(own[hit], is_self[hit])[:, :N_NEAREST]
            rows_g = padded[fixed]
            rows_g[..., 5] = (self.conflicting[m[egos[hit]][:, None], mov_pad[fixed]]
                              & lc_pad[fixed] & lc[egos[hit]][:, None])
            G[hit, m[egos[hit]]] = rows_g

        R, R_fine = self._grids(snap, feats, egos, lc, (cfg.cell, cfg.cell_fine))
        return Observations(x, G, R, R_fine)

    def _local(self, snap: Snapshot, lc: np.ndarray, egos: np.ndarray,
               flag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x and G of layout local (see the module's docstring); `flag`: every vehicle's own
        in-conflict feature (`ObservationConfig.ego_conflict`)."""
        cfg, m = self.cfg, snap.movement
        me = m[egos]
        d = snap.dist_to_stop[egos]
        x = np.column_stack([
            np.clip(snap.speed[egos] / self.max_speed, 0.0, 1.0),
            np.clip(d / cfg.position_scale, -1.0, 1.0), self.is_left[me], self.is_right[me],
            flag[egos], (d <= 0) & (d > -self.path_length[me]),
            np.clip(self.path_length[me] / JUNCTION_PATH_SCALE_M, 0.0, 1.0)]).astype(np.float32)
        k, n_e = cfg.neighbours, len(egos)
        G = np.zeros((n_e, k, N_NEIGHBOUR_LOCAL), dtype=np.float32)
        if n_e == 0 or len(m) < 2:
            return x, G
        offset = snap.xy[None, :, :] - snap.xy[egos][:, None, :]  # (E, N, 2)
        dist = np.hypot(offset[..., 0], offset[..., 1])
        dist[np.arange(n_e), egos] = np.inf  # not the ego itself
        dist[dist > cfg.neighbour_range] = np.inf
        take = min(k, len(m) - 1)
        near = np.argpartition(dist, take - 1, axis=1)[:, :take]
        near = np.take_along_axis(near, np.argsort(np.take_along_axis(dist, near, axis=1),
                                                   axis=1, kind="stable"), axis=1)
        present = np.isfinite(np.take_along_axis(dist, near, axis=1))
        e_idx = np.repeat(np.arange(n_e), take)
        v_idx = near.ravel()
        heading = np.radians(snap.angle[egos[e_idx]])  # clockwise from north
        dx, dy = offset[e_idx, v_idx, 0], offset[e_idx, v_idx, 1]
        forward = dx * np.sin(heading) + dy * np.cos(heading)
        right = dx * np.cos(heading) - dy * np.sin(heading)
        relative = np.radians(snap.angle[v_idx] - snap.angle[egos[e_idx]])
        conflicting = self.conflicting[m[egos[e_idx]], m[v_idx]]
        rows = np.column_stack([
            np.ones(len(v_idx)), np.clip(forward / cfg.neighbour_range, -1.0, 1.0),
            np.clip(right / cfg.neighbour_range, -1.0, 1.0),
            np.clip(snap.speed[v_idx] / self.max_speed, 0.0, 1.0), np.sin(relative),
            np.cos(relative), snap.is_hv[v_idx], conflicting,
            conflicting & lc[v_idx] & lc[egos[e_idx]],
            np.clip(snap.dist_to_stop[v_idx] / cfg.position_scale, -1.0, 1.0)])
        rows[~present.ravel()] = 0.0
        G[:, :take] = rows.reshape(n_e, take, N_NEIGHBOUR_LOCAL)
        return x, G

    def _stopping(self, speed: np.ndarray, stop_at: np.ndarray,
                  stop_speed: np.ndarray) -> np.ndarray:
        """(E, 2) the stopping inputs of x (the module's docstring)."""
        none = ~np.isfinite(stop_at)
        return np.column_stack([
            np.where(none, 1.0, np.clip(stop_at / self.cfg.position_scale, 0.0, 1.0)),
            np.where(none, 1.0, np.clip((stop_speed - speed) / self.max_speed, -1.0, 1.0)),
        ]).astype(np.float32)

    def _nearest(self, snap: Snapshot, count: int) -> np.ndarray:
        """(N_c, count) snapshot rows of the vehicles nearest the junction per connection, -1
        where there are fewer: not yet out of the junction, smallest distance to the stop line
        first."""
        m = snap.movement
        rows = np.flatnonzero(snap.dist_to_stop > -self.path_length[m])
        rows = rows[np.lexsort((snap.dist_to_stop[rows], m[rows]))]
        nearest = np.full((self.n_connections, count), -1, dtype=np.int64)
        conn = m[rows]
        place = np.arange(len(rows)) - np.searchsorted(conn, conn, side="left")
        keep = place < count
        nearest[conn[keep], place[keep]] = rows[keep]
        return nearest

    def state_dim(self, n_points: int, horizon: int) -> int:
        """Length of `state`'s vector for a junction of `n_points` conflict points."""
        return self.n_connections * N_NEAREST * N_FEATURES + n_points * horizon

    def state(self, snap: Snapshot, table: ReservationTable) -> np.ndarray:
        """The global state, no ego's view: per connection the nine vehicles nearest the
        junction (the features of G, in-conflict meaning "in the set Lc"), then the expected
        reservation table M (conflict point x future slot, 1 where some vehicle expects to
        be), flattened, float32 in [-1, 1]."""
        feats = self.features(snap, table.in_conflict)
        padded = np.vstack([feats, np.zeros((1, N_FEATURES), dtype=np.float32)])
        vehicles = padded[self._nearest(snap, N_NEAREST)]
        return np.concatenate([vehicles.ravel(), table.occupied.ravel().astype(np.float32)])

    def _grids(self, snap: Snapshot, feats: np.ndarray, egos: np.ndarray, lc: np.ndarray,
               cells: tuple[float, ...]) -> list[np.ndarray]:
        """Ego-centred grids, one per cell size: forward is up; every other vehicle's front
        marks its cell. The pairs of vehicles near each other are found once for all."""
        side = self.cfg.grid_size
        n_e, n = len(egos), len(snap.index)
        grids = [np.zeros((n_e, side, side, 3), dtype=np.float32) for _ in cells]
        if n_e == 0 or n < 2:
            return grids
        # pairs close enough to fall in the largest grid whatever the ego's heading: the
        # vehicles within reach in x (a window of the vehicles sorted by x), then in y
        reach = side / 2 * max(cells) * np.sqrt(2.0)
        by_x = np.argsort(snap.xy[:, 0], kind="stable")
        xs = snap.xy[by_x, 0]
        lo = np.searchsorted(xs, snap.xy[egos, 0] - reach, side="left")
        hi = np.searchsorted(xs, snap.xy[egos, 0] + reach, side="right")
        counts = hi - lo
        e_idx = np.repeat(np.arange(n_e), counts)
        v_idx = by_x[np.repeat(lo, counts) + np.arange(counts.sum())
                     - np.repeat(np.cumsum(counts) - counts, counts)]
        dx = snap.xy[v_idx, 0] - snap.xy[egos[e_idx], 0]
        dy = snap.xy[v_idx, 1] - snap.xy[egos[e_idx], 1]
        keep = (np.abs(dy) < reach) & (v_idx != egos[e_idx])
        e_idx, v_idx, dx, dy = e_idx[keep], v_idx[keep], dx[keep], dy[keep]
        heading = np.radians(snap.angle[egos[e_idx]])  # clockwise from north
        sin, cos = np.sin(heading), np.cos(heading)
        forward, right = dx * sin + dy * cos, dx * cos - dy * sin  # in ego coordinates
        speed = np.maximum(feats[v_idx, 2], STOPPED_MARK)
        # write slowest first, so a cell shared by two vehicles keeps the larger speed
        order = np.argsort(speed, kind="stable")
        e_idx, v_idx, speed = e_idx[order], v_idx[order], speed[order]
        forward, right = forward[order], right[order]
        channel = (self.is_left[snap.movement[v_idx]] > 0).astype(np.int64)
        conflict = (self.conflicting[snap.movement[egos[e_idx]], snap.movement[v_idx]]
                    & lc[v_idx] & lc[egos[e_idx]])
        for grid, cell in zip(grids, cells):
            row = np.floor(side / 2 - forward / cell).astype(np.int64)
            col = np.floor(side / 2 + right / cell).astype(np.int64)
            inside = (row >= 0) & (row < side) & (col >= 0) & (col < side)
            grid[e_idx[inside], row[inside], col[inside], channel[inside]] = speed[inside]
            both = inside & conflict
            grid[e_idx[both], row[both], col[both], 2] = speed[both]
        return grids


def _drop(rows: np.ndarray, drop: np.ndarray) -> np.ndarray:
    """Each row of `rows` without the marked entries, shifted left and padded with -1."""
    keep = ~drop
    order = np.argsort(~keep, axis=1, kind="stable")
    out = np.take_along_axis(rows, order, axis=1)
    out[np.take_along_axis(~keep, order, axis=1)] = -1
    return out
