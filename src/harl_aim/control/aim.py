"""Reservation-based intersection management over the junction's conflict points: the core
shared by `fcfs-vtl`, `fcfs-vtl-platoon` and `reservation`.

A vehicle asks for its way through the junction as a trajectory: from its current state it
changes speed at a known rate to a cruising speed and keeps it (for a CAV, exactly what the
controller then commands). The manager turns the trajectory into an occupancy interval at each
conflict point on the path, widened by a zone around the point and a time margin, and grants
the request only when no interval overlaps one already granted. Refused CAVs slow down to stop
before the stop line and ask again; granted CAVs follow their trajectory with the junction's
right-of-way checks off. Human drivers get a virtual traffic light: the signal of their link
turns green only for a granted HV and back to red as soon as its front has crossed the line.
HVs ask from standstill at the line, with an interval from a fast to a slow acceleration, since
their driver model, not the controller, decides how fast they go.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.config import check_fields, param
from harl_aim.control.base import Command, Controller
from harl_aim.scenario.build import Scenario
from harl_aim.sim.snapshot import Snapshot

MAX_PLATOON = 8
"""Most vehicles granted together on one request [vehicles]: the paper's platoon size, also the
cap on the HVs that follow a granted vehicle in `fcfs-vtl`."""

HV_WAITING_SPEED_M_S = 0.5
"""An HV near the line below this speed [m/s] is waiting there and may ask (docs/design.md):
"nearly stopped", not 0, because an IDM driver closes in on a red light ever more slowly and
would take long to reach exactly 0."""

PLATOON_SPEED_FLOOR_M_S = 1.0
"""Speed [m/s] below which a follower's time headway is taken at this speed when it is checked
for a platoon: a stopped queue would otherwise get no headway term at all, only the slack."""

PLATOON_GAP_SLACK_M = 12.0
"""Front-to-front gap [m] a follower may have beyond its time headway and still join a
platoon (docs/design.md, "1.5 s at their speed plus 12 m"): more than a standing queue's
spacing (5 m vehicle + 2 m gap), so a queue waiting at the line leaves as one platoon even
where its gaps have opened a little."""

FOLLOWER_SLOW_HEADWAY_FACTOR = 2
"""A follower's latest line time trails its predecessor's by this many `follower_headway`s
(docs/design.md, "plus 3 s"): in the latest case a follower moves off from standstill only
once its predecessor has pulled away, so its lag exceeds one headway; two is the margin kept."""

SPEED_EPS_M_S = 1e-9
"""Speeds [m/s] closer than this are equal, and speeds are floored at it before dividing: a
guard against rounding and division by zero, far below any speed SUMO resolves."""

TIME_EPS_S = 1e-9
"""Tolerance [s] of the retry-time check: a retry due now, whose time rounds a hair above the
simulation clock, is not put off by a step."""


@dataclass(frozen=True)
class AIMConfig:
    zone: float = param(2.5, "half-length of the stretch of path around a conflict point "
                        "that a vehicle occupies while crossing it", "m", ge=0)
    margin: float = param(0.5, "time margin before and after every occupancy interval", "s",
                          ge=0)
    request_distance: float = param(120.0, "CAVs ask for a reservation from this distance to "
                                    "the stop line", "m", gt=0)
    request_period: float = param(0.5, "a refused vehicle asks again after this time", "s", gt=0)
    accel: float = param(2.5, "acceleration of a granted CAV's trajectory", "m/s^2", gt=0)
    decel: float = param(3.0, "deceleration of a granted CAV's trajectory to a slower turn "
                         "speed", "m/s^2", gt=0)
    stop_decel: float = param(2.5, "deceleration with which a waiting CAV stops before the line",
                              "m/s^2", gt=0)
    hold_distance: float = param(1.0, "a waiting CAV stops this far before the stop line", "m",
                                 ge=0)
    hv_fast_accel: float = param(2.5, "quickest acceleration assumed of a granted HV", "m/s^2",
                                 gt=0)
    hv_slow_accel: float = param(1.0, "slowest acceleration assumed of a granted HV", "m/s^2",
                                 gt=0)
    hv_wait_distance: float = param(5.0, "an HV asks once its front is this close to the line "
                                    "and it is nearly stopped", "m", gt=0)
    follower_headway: float = param(1.5, "a vehicle granted behind another of its group reaches "
                                    "each place at least this much later", "s", ge=0)

    def __post_init__(self) -> None:
        check_fields(self)


def travel_time(s: np.ndarray, v0: float, v_cruise: float, accel: float,
                decel: float) -> np.ndarray:
    """Time [s] to travel distances `s` [m] starting at v0, changing speed at `accel` (or
    `decel` when slowing) to `v_cruise`, then keeping it."""
    s = np.maximum(np.asarray(s, dtype=float), 0.0)
    if abs(v_cruise - v0) < SPEED_EPS_M_S:
        return s / max(v0, SPEED_EPS_M_S)
    rate = accel if v_cruise > v0 else -decel
    t1 = (v_cruise - v0) / rate
    s1 = (v_cruise ** 2 - v0 ** 2) / (2 * rate)
    t_during = (-v0 + np.sqrt(np.maximum(v0 ** 2 + 2 * rate * s, 0.0))) / rate
    return np.where(s <= s1, t_during, t1 + (s - s1) / max(v_cruise, SPEED_EPS_M_S))


class ConflictSchedule:
    """Granted occupancy intervals [start, end) per conflict point."""

    def __init__(self, n_points: int) -> None:
        self.start = [np.zeros(0) for _ in range(n_points)]
        self.end = [np.zeros(0) for _ in range(n_points)]
        self.owner = [np.zeros(0, dtype=np.int64) for _ in range(n_points)]

    def is_free(self, points: np.ndarray, start: np.ndarray, end: np.ndarray) -> bool:
        for p, a, b in zip(points.tolist(), start.tolist(), end.tolist()):
            if np.any((self.start[p] < b) & (a < self.end[p])):
                return False
        return True

    def reserve(self, vehicle: int, points: np.ndarray, start: np.ndarray,
                end: np.ndarray) -> None:
        for p, a, b in zip(points.tolist(), start.tolist(), end.tolist()):
            self.start[p] = np.append(self.start[p], a)
            self.end[p] = np.append(self.end[p], b)
            self.owner[p] = np.append(self.owner[p], vehicle)

    def prune(self, now: float) -> None:
        """Forget intervals that ended before `now`."""
        for p in range(len(self.start)):
            keep = self.end[p] >= now
            if not keep.all():
                self.start[p], self.end[p] = self.start[p][keep], self.end[p][keep]
                self.owner[p] = self.owner[p][keep]


@dataclass(frozen=True)
class Request:
    """One vehicle's ask: its conflict points and the interval it would occupy at each."""

    vehicle: int
    points: np.ndarray
    start: np.ndarray
    end: np.ndarray
    line_fast: float
    """Earliest time its front reaches the stop line [s]."""
    line_slow: float
    """Latest time its front reaches the stop line [s]."""


class AIMController(Controller):
    """Reservation over conflict points; subclasses choose the order and the grouping."""

    signalized = True  # the signal is the HVs' virtual traffic light
    settings_key, settings_class = "aim", AIMConfig
    strict_fcfs = False
    """True: a request waits while an earlier, conflicting request waits."""
    group = "single"
    """'single', 'hv-followers' (HVs behind the granted vehicle, up to the next CAV) or
    'platoon' (followers of either kind whose line times are close)."""
    max_group = 1

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        super().reset(scenario, signal_links)
        net, cp = scenario.net_signalized, scenario.conflicts
        self.schedule = ConflictSchedule(cp.count)
        self.paths = [cp.of_movement(m.index) for m in net.movements]
        self.path_length = net.path_lengths
        # the slowest speed limit on the way through: the trajectory's cruising speed
        self.v_cruise = np.array([min([scenario.vehicles.max_speed, net.lanes[m.from_lane].speed,
                                       *(net.lanes[la].speed for la in m.internal_lanes)])
                                  for m in net.movements])
        lanes = sorted({m.from_lane for m in net.movements})
        self.lane_of_movement = np.array([lanes.index(m.from_lane) for m in net.movements])
        self.conflicting = cp.conflicting_movements()
        n = len(scenario.demand)
        self.granted_at = np.full(n, np.nan)
        """When each vehicle's reservation was granted [s] (NaN: never)."""
        self.group_size = np.zeros(n, dtype=np.int64)
        """Size of the group each vehicle was granted with."""
        self.first_asked = np.full(n, np.nan)
        self._next_ask = np.zeros(n)
        self._done = np.zeros(n, dtype=bool)
        self._sent: str | None = None

    def describe(self, vehicle: int, time: float) -> str:
        if np.isnan(self.granted_at[vehicle]):
            asked = self.first_asked[vehicle]
            return "not asked yet" if np.isnan(asked) else f"waiting since {asked:.1f} s"
        ends = [float(e[o == vehicle].max()) for e, o in zip(self.schedule.end,
                                                             self.schedule.owner)
                if (o == vehicle).any()]
        state = f"granted at {self.granted_at[vehicle]:.1f} s in a group of " \
            f"{self.group_size[vehicle]}"
        if not ends or max(ends) < time:
            return state + "; every slot over by then"
        starts = [float(s[o == vehicle].min()) for s, o in zip(self.schedule.start,
                                                               self.schedule.owner)
                  if (o == vehicle).any()]
        return state + f"; slots {min(starts):.1f}-{max(ends):.1f} s"

    # -- trajectories -------------------------------------------------------------------------
    def request(self, k: int, movement: int, dist: float, speed: float, now: float,
                after: Request | None) -> Request:
        """The occupancy a vehicle asks for. A CAV leading its group gets one exact interval
        per point (the controller drives that trajectory). An HV, or any follower in a group,
        gets bounds: it starts no earlier than at its fastest (or just after its predecessor
        at its fastest) and crosses the line at cruising speed; it ends no later than at its
        slowest, having crossed the line from standstill."""
        cfg, length = self.config, self.scenario.vehicles.length
        points, at = self.paths[movement]
        v_cruise = float(self.v_cruise[movement])
        near, far = at - cfg.zone, at + cfg.zone + length
        if after is None and not self.scenario.demand.is_hv[k]:
            t_in = travel_time(dist + near, speed, v_cruise, cfg.accel, cfg.decel)
            t_out = travel_time(dist + far, speed, v_cruise, cfg.accel, cfg.decel)
            line = now + float(travel_time(dist, speed, v_cruise, cfg.accel, cfg.decel))
            return Request(k, points, now + t_in - cfg.margin, now + t_out + cfg.margin,
                           line, line)
        fast = cfg.hv_fast_accel if self.scenario.demand.is_hv[k] else cfg.accel
        line_fast = now + float(travel_time(dist, speed, v_cruise, fast, cfg.decel))
        line_slow = now + float(travel_time(dist, speed, v_cruise, cfg.hv_slow_accel, cfg.decel))
        if after is not None:
            line_fast = max(line_fast, after.line_fast + cfg.follower_headway)
            line_slow = max(line_slow, after.line_slow
                            + FOLLOWER_SLOW_HEADWAY_FACTOR * cfg.follower_headway)
        start = line_fast + np.maximum(near, 0.0) / v_cruise - cfg.margin
        end = line_slow + travel_time(far, 0.0, v_cruise, cfg.hv_slow_accel, cfg.decel) \
            + cfg.margin
        return Request(k, points, start, end, line_fast, line_slow)

    # -- one step -----------------------------------------------------------------------------
    def act(self, snap: Snapshot) -> Command:
        cfg, now = self.config, snap.time
        self.schedule.prune(now)
        demand = self.scenario.demand
        k, m, d, v = snap.index, snap.movement, snap.dist_to_stop, snap.speed
        granted = ~np.isnan(self.granted_at[k])
        before_line = d > 0
        lane = self.lane_of_movement[m]

        # lane fronts: the first vehicle of each lane before the line that is not granted,
        # eligible when nothing granted is still ahead of it on its lane
        order = np.lexsort((d, lane))
        asking: list[int] = []  # rows of the snapshot
        last_lane, blocked = -1, False
        for row in order.tolist():
            if not before_line[row]:
                continue
            if lane[row] != last_lane:
                last_lane, blocked = lane[row], False
            if blocked:
                continue
            if granted[row]:
                blocked = True  # a granted vehicle still before the line: wait behind it
                continue
            blocked = True
            is_hv = demand.is_hv[k[row]]
            ready = (d[row] <= cfg.hv_wait_distance and v[row] < HV_WAITING_SPEED_M_S) if is_hv \
                else d[row] <= cfg.request_distance
            if ready:
                asking.append(row)
                if np.isnan(self.first_asked[k[row]]):
                    self.first_asked[k[row]] = now

        asking.sort(key=lambda r: self.first_asked[k[r]])
        waiting_movements: list[int] = []
        for row in asking:
            vid = int(k[row])
            if self._next_ask[vid] > now + TIME_EPS_S:
                waiting_movements.append(int(m[row]))
                continue
            if self.strict_fcfs and any(self.conflicting[m[row], w] or m[row] == w
                                        for w in waiting_movements):
                waiting_movements.append(int(m[row]))
                continue
            group = self._group(row, snap, lane, order, granted)
            requests: list[Request] = []
            for j, r in enumerate(group):
                req = self.request(int(k[r]), int(m[r]), float(d[r]), float(v[r]), now,
                                   requests[-1] if j else None)
                if not self.schedule.is_free(req.points, req.start, req.end):
                    break
                requests.append(req)
            if requests:
                for req in requests:
                    self.schedule.reserve(req.vehicle, req.points, req.start, req.end)
                    self.granted_at[req.vehicle] = now
                    self.group_size[req.vehicle] = len(requests)
                granted = ~np.isnan(self.granted_at[k])
            else:
                self._next_ask[vid] = now + cfg.request_period
                waiting_movements.append(int(m[row]))
        return self._commands(snap, granted)

    def _group(self, row: int, snap: Snapshot, lane: np.ndarray, order: np.ndarray,
               granted: np.ndarray) -> list[int]:
        if self.group == "single":
            return [row]
        demand = self.scenario.demand
        same = [r for r in order.tolist() if lane[r] == lane[row] and snap.dist_to_stop[r] > 0
                and not granted[r] and snap.dist_to_stop[r] >= snap.dist_to_stop[row]]
        group = [row]
        for r in same[1:]:
            if len(group) >= self.max_group:
                break
            if self.group == "hv-followers" and not demand.is_hv[snap.index[r]]:
                break
            gap = snap.dist_to_stop[r] - snap.dist_to_stop[group[-1]]
            headway = self.config.follower_headway * max(snap.speed[r],
                                                         PLATOON_SPEED_FLOOR_M_S)
            if gap > headway + PLATOON_GAP_SLACK_M:
                break
            group.append(r)
        return group

    def _commands(self, snap: Snapshot, granted: np.ndarray) -> Command:
        cfg, dt = self.config, self.scenario.step_length
        demand = self.scenario.demand
        k, m, d, v = snap.index, snap.movement, snap.dist_to_stop, snap.speed
        cav = ~demand.is_hv[k]
        exited = d <= -self.path_length[m]
        v_cruise = self.v_cruise[m]
        go = np.where(v < v_cruise, np.minimum(v + cfg.accel * dt, v_cruise),
                      np.maximum(v - cfg.decel * dt, v_cruise))
        hold = np.minimum(np.minimum(v + cfg.accel * dt, self.scenario.vehicles.max_speed),
                          np.sqrt(np.maximum(0.0, 2 * cfg.stop_decel * (d - cfg.hold_distance))))
        drive = cav & ~exited & ~self._done[k]
        speeds = np.where(granted, go, hold)[drive]
        release = k[cav & exited & ~self._done[k]]
        self._done[release] = True
        # virtual traffic lights: green for a link while a granted HV on it is before the line
        hv_go = demand.is_hv[k] & granted & (d > 0)
        green = np.zeros(len(self.path_length), dtype=bool)
        green[m[hv_go]] = True
        state = "".join("G" if green[mv] else "r" for mv in self.signal_links)
        signal = None if state == self._sent else state
        self._sent = state
        return Command(vehicles=k[drive], speeds=speeds, release=release, signal=signal)
