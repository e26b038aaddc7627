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
their driver model, not the controller, decides how fast they go; with `hv_request_distance`
(`reservation`'s default) the front HV of a lane also asks as it approaches, with bounds on any
driving from its state on, and in every pair with an HV the second to pass a shared zone enters
the junction only once the first has left it: SUMO's driver yields inside the junction to a foe
that entered first, and would otherwise brake in a zone the other is about to cross.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from harl_aim.config import check_fields, param
from harl_aim.control.base import Command, Controller
from harl_aim.scenario.build import Scenario
from harl_aim.scenario.conflicts import ConflictZones, compute_conflict_zones
from harl_aim.scenario.files import CAV_TAU_S
from harl_aim.sim.following import LaneFollowing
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

LINE_EPS_M = 1e-3
"""A front within this distance past the stop line [m] is still on its approach lane: a driver
stopping at a red light may stand with its front exactly on the line, where the light still
applies to it."""

TIME_EPS_S = 1e-9
"""Tolerance [s] of the retry-time check: a retry due now, whose time rounds a hair above the
simulation clock, is not put off by a step."""


@dataclass(frozen=True)
class AIMConfig:
    zone: float = param(1.0, "stretch of path added before and after every conflict zone",
                        "m", ge=0)
    lateral_gap: float = param(0.5, "two paths closer than a vehicle's width plus this form a "
                               "conflict zone", "m", ge=0)
    margin: float = param(0.1, "time margin before and after every occupancy interval", "s",
                          ge=0)
    request_distance: float = param(120.0, "CAVs ask for a reservation from this distance to "
                                    "the stop line", "m", gt=0)
    request_period: float = param(0.1, "a refused vehicle asks again after this time (0.1: at "
                                  "every SUMO step of the default 0.1 s)", "s", gt=0)
    accel: float = param(2.5, "acceleration of a granted CAV's trajectory", "m/s^2", gt=0)
    decel: float = param(3.0, "deceleration of a granted CAV's trajectory to a slower turn "
                         "speed", "m/s^2", gt=0)
    stop_decel: float = param(2.5, "deceleration with which a waiting CAV stops before the line",
                              "m/s^2", gt=0)
    hold_distance: float = param(1.0, "a waiting CAV stops this far before the stop line", "m",
                                 ge=0)
    hv_slow_accel: float = param(1.0, "slowest acceleration assumed of a granted HV", "m/s^2",
                                 gt=0)
    hv_wait_distance: float = param(5.0, "an HV asks once its front is this close to the line "
                                    "and it is nearly stopped", "m", gt=0)
    hv_request_distance: float = param(0.0, "an HV at the front of its lane also asks while "
                                       "it approaches, once this close to the line (0: only "
                                       "once it waits there)", "m", ge=0)
    zone_speed_floor: float = param(0.1, "speeds below this count as this when the time to "
                                    "leave or reach a zone is estimated", "m/s", gt=0)
    max_wait: float = param(0.0, "a request refused for this long holds back every later "
                            "request that conflicts with it until it is granted (0: never)", "s",
                            ge=0)
    follower_headway: float = param(1.5, "a vehicle granted behind another of its group reaches "
                                    "each place at least this much later", "s", ge=0)

    def __post_init__(self) -> None:
        check_fields(self)


# The motion a trajectory is made of, per element in plain Python: a path has a handful of
# zones, too few for numpy's cost per call to pay (about 4x faster for six zones here). Each
# element goes through the very operations numpy did on it before (squares of Python floats
# stay `** 2`), so every booking is the same to the bit.

def speed_after(s: np.ndarray, v0: float, v_cruise: float, accel: float,
                decel: float) -> np.ndarray:
    """Speed [m/s] after distances `s` [m] of the same motion as `travel_time`."""
    square = v0 ** 2
    if v_cruise >= v0:
        rise = 2 * accel
        return _each(s, lambda x: min(math.sqrt(square + rise * x), v_cruise))
    fall = 2 * decel
    return _each(s, lambda x: max(math.sqrt(max(square - fall * x, 0.0)), v_cruise))


def travel_time(s: np.ndarray, v0: float, v_cruise: float, accel: float,
                decel: float) -> np.ndarray:
    """Time [s] to travel distances `s` [m] starting at v0, changing speed at `accel` (or
    `decel` when slowing) to `v_cruise`, then keeping it."""
    if abs(v_cruise - v0) < SPEED_EPS_M_S:
        speed = max(v0, SPEED_EPS_M_S)
        return _each(s, lambda x: x / speed)
    rate = accel if v_cruise > v0 else -decel
    t1 = (v_cruise - v0) / rate
    s1 = (v_cruise ** 2 - v0 ** 2) / (2 * rate)
    square, twice, cruise = v0 ** 2, 2 * rate, max(v_cruise, SPEED_EPS_M_S)

    def one(x: float) -> float:
        if x <= s1:
            return (-v0 + math.sqrt(max(square + twice * x, 0.0))) / rate
        return t1 + (x - s1) / cruise
    return _each(s, one)


def _each(s: np.ndarray | float, f: Callable[[float], float]) -> np.ndarray:
    """`f` of every distance in `s`, each taken as 0 where negative; an array of the same
    shape (0-d for a number)."""
    if isinstance(s, float):
        return np.array(f(s if s > 0.0 else 0.0))
    s = np.asarray(s, dtype=float)
    return np.array([f(x if x > 0.0 else 0.0) for x in s.ravel().tolist()]).reshape(s.shape)


def motion_after(t: np.ndarray, v0: float, v_cruise: float, accel: float,
                 decel: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance [m] and speed [m/s] after times `t` [s] of the same motion as `travel_time`."""
    t = np.maximum(np.asarray(t, dtype=float), 0.0)
    rate = accel if v_cruise >= v0 else -decel
    t1 = (v_cruise - v0) / rate
    changing = t < t1
    speed = np.where(changing, v0 + rate * t, v_cruise)
    dist = np.where(changing, v0 * t + 0.5 * rate * t * t,
                    v0 * t1 + 0.5 * rate * t1 * t1 + v_cruise * (t - t1))
    return dist, speed


class ConflictSchedule:
    """Occupancy intervals [start, end) per slot, with the vehicle holding each (plain lists: a
    slot holds a handful of intervals, too few for arrays to pay). A conflict zone has one slot
    per movement: vehicles of the same movement follow each other through it and may overlap
    there, so a booking is checked against the other movement's slot and goes into its own."""

    def __init__(self, n_slots: int, drivers: np.ndarray | None = None) -> None:
        self.intervals: list[list[tuple[float, float, int]]] = [[] for _ in range(n_slots)]
        self.drivers = drivers
        """True by vehicle for the human drivers, or None: the entry rule (`is_free`) is off."""
        self.entries: dict[int, float] = {}
        """Per vehicle with intervals: its earliest entry into the junction, less the margin [s]
        (-inf once inside)."""

    def is_free(self, slots: np.ndarray, start: np.ndarray, end: np.ndarray,
                ignore: frozenset[int] = frozenset(), vehicle: int = -1,
                entry: float = np.inf) -> bool:
        """No interval in `slots`, of a vehicle not in `ignore`, overlaps the one given (of
        `vehicle`, which enters the junction at `entry` at the earliest). With `drivers`, a pair
        in which either vehicle is a human driver is checked from each one's entry on: the
        second to pass a zone they share enters the junction only once the first has left it.
        SUMO's driver yields inside the junction to a foe that entered first, so it would
        otherwise brake in a zone that the other is about to cross."""
        human = self.drivers is not None and vehicle >= 0 and bool(self.drivers[vehicle])
        for z, a, b in zip(slots.tolist(), start.tolist(), end.tolist()):
            for s, e, owner in self.intervals[z]:
                if owner in ignore:
                    continue
                if self.drivers is not None and (human or self.drivers[owner]):
                    s, a = min(s, self.entries[owner]), min(a, entry)
                if s < b and a < e:
                    return False
        return True

    def reserve(self, vehicle: int, slots: np.ndarray, start: np.ndarray,
                end: np.ndarray, entry: float = np.inf) -> None:
        self.entries[vehicle] = entry
        for z, a, b in zip(slots.tolist(), start.tolist(), end.tolist()):
            if b > -np.inf:  # (-inf: nothing booked there)
                self.intervals[z].append((a, b, vehicle))


@dataclass(frozen=True)
class Request:
    """One vehicle's ask: the zones on its path and the interval it would occupy in each."""

    vehicle: int
    own: np.ndarray
    """The slots it books (`AIMController.own`)."""
    foe: np.ndarray
    """The slots its intervals must not overlap (`AIMController.foe`)."""
    start: np.ndarray
    end: np.ndarray
    line_fast: float
    """Earliest time its front reaches the stop line [s]."""
    line_slow: float
    """Latest time its front reaches the stop line [s]."""
    exact: bool
    """One trajectory (a CAV leading its group) rather than bounds (an HV, a follower)."""


@dataclass
class Booking:
    """A granted reservation, checked against what the vehicle really does at every step."""

    order: int
    """Grant order: a booking granted earlier keeps its zones against a later one."""
    exact: bool
    start: np.ndarray
    """(zones of its movement,) start of the interval in each zone [s]."""
    end: np.ndarray
    granted_at: float
    group: int
    after: int = -1
    """The vehicle it was granted behind in its group (its bounds follow that one's), or -1."""


class _FlatZones:
    """Every movement's zones in one flat array, for vectorized checks over all vehicles."""

    def __init__(self, paths: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                 zones: ConflictZones, zone: float) -> None:
        self.count = np.array([len(z) for z, _, _ in paths])
        self.first = np.concatenate([[0], np.cumsum(self.count)])[:-1]
        self.zone = np.concatenate([z for z, _, _ in paths]).astype(np.int64)
        self.enter = np.concatenate([near for _, near, _ in paths]) + zone
        """Front's distance past the line at which its body enters the zone [m]."""
        self.far = np.concatenate([far for _, _, far in paths])
        """... at which its body has left it, `zone` included [m]."""
        movement = np.repeat(np.arange(len(paths)), self.count)
        real = self.zone < zones.count
        self.side = np.zeros(len(self.zone), dtype=np.int64)
        self.side[real] = zones.movements[self.zone[real], 1] == movement[real]
        """0 or 1: which of the zone's two movements this entry is."""
        self.far_max = np.array([far.max() if len(far) else -np.inf for _, _, far in paths])


KEEP_TOLERANCE_S = 0.1
"""A granted CAV whose interval in every zone still lies within its booked interval widened by
this much [s] keeps its booking as granted: one step of control lag, not a change of plan."""

SHIELD_GAP_M = 0.5
"""A CAV braking for a vehicle that stands in a zone ahead stops this far before the zone [m]."""

FOLLOW_HORIZON_S = 20.0
"""How far ahead [s] a CAV's trajectory is checked against another movement's granted CAV
ahead of it in their shared stretch (`_trails_clear`)."""

FOLLOW_SLACK_M = 1.0
"""Room [m] kept beyond `_follow`'s own gap in that check: the trajectories are sampled at
steps, and commands act a step late."""

HV_REACTION_S = 1.0
"""Reaction time [s] allowed a human driver asked whether it can still stop before the line."""

STOP_REACTION_S = 0.1
"""Reaction time [s] added to a CAV's stopping distance when it is asked whether it can still
stop: one control step, since the command acts only at the next one."""


class AIMController(Controller):
    """Reservation over conflict zones; subclasses choose the order and the grouping.

    After every step the manager checks each booking against the vehicle's real state: a
    vehicle that can no longer stop keeps its zones for as long as it really needs them (an HV
    that stops inside the junction keeps them until it has cleared), and a later booking that
    now overlaps one of them is cancelled while its CAV can still stop before the line; the
    CAV stops and asks again. A vehicle that entered without a grant is booked as it goes.
    Granted CAVs also brake for any vehicle that stands in a zone ahead of them."""

    signalized = True  # the signal is the HVs' virtual traffic light
    hv_light = True
    """True: HVs wait at the line for a grant behind a virtual traffic light. False (on the
    net without a signal): HVs drive by SUMO's right of way and are booked as they come, their
    path occupied from their earliest arrival on for as long as they are before the line."""
    settings_key, settings_class = "aim", AIMConfig
    strict_fcfs = False
    """True: a request waits while an earlier, conflicting request waits."""
    group = "single"
    """'single', 'hv-followers' (HVs behind the granted vehicle, up to the next CAV) or
    'platoon' (followers of either kind whose line times are close)."""
    max_group = 1

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        super().reset(scenario, signal_links)
        # the net the vehicles drive on: its internal lanes' shapes and lengths are the zones'
        cfg = self.config
        net = scenario.net_signalized if self.signalized else scenario.net
        zones = compute_conflict_zones(net, scenario.vehicles.width + cfg.lateral_gap)
        self.zones = zones
        length = scenario.vehicles.length
        lanes_out = sorted({m.to_lane for m in net.movements})
        self.n_zones = zones.count + len(lanes_out)
        """Conflict zones, then one headway point per exit lane, where the junction ends."""
        self.n_slots = 2 * zones.count + len(lanes_out)
        self.paths = []
        """Per movement: its zones, then its exit lane's headway point, and the front's
        distances past the line at which the vehicle's body begins and ends to occupy each,
        `zone` included (the headway point: the path's length, twice) [m]."""
        self.headway_point = []
        """Per movement: True for the entry of its path that is its headway point."""
        self.own, self.foe = [], []
        """Per movement: for each entry of its path, the schedule slot its bookings go into
        and the slot they are checked against: a zone's slot of this movement and of the
        other one; a headway point's one slot, both."""
        for m in net.movements:
            idx, enter, leave = zones.of_movement(m.index)
            side = (zones.movements[idx, 1] == m.index).astype(np.int64)
            point = 2 * zones.count + lanes_out.index(m.to_lane)
            self.own.append(np.concatenate([2 * idx + side, [point]]).astype(np.int64))
            self.foe.append(np.concatenate([2 * idx + 1 - side, [point]]).astype(np.int64))
            points = [zones.count + lanes_out.index(m.to_lane)]
            at = [float(net.path_lengths[m.index])]
            self.paths.append((np.concatenate([idx, points]).astype(np.int64),
                               np.concatenate([enter - cfg.zone, at]),
                               np.concatenate([leave + cfg.zone + length, at])))
            self.headway_point.append(np.arange(len(idx) + 1) >= len(idx))
        self._flat = _FlatZones(self.paths, zones, cfg.zone)
        self.following = LaneFollowing(net, scenario.vehicles.width + cfg.lateral_gap,
                                       scenario.vehicles.length, scenario.vehicles.decel)
        """Who follows a vehicle of another movement from its entrance lane (`_follow`)."""
        self.path_length = net.path_lengths
        # the slowest speed limit on the way through: the trajectory's cruising speed
        self.v_cruise = np.array([min([scenario.vehicles.max_speed, net.lanes[m.from_lane].speed,
                                       *(net.lanes[la].speed for la in m.internal_lanes)])
                                  for m in net.movements])
        lanes = sorted({m.from_lane for m in net.movements})
        self.lane_of_movement = np.array([lanes.index(m.from_lane) for m in net.movements])
        self.conflicting = zones.conflicting_movements()
        n = len(scenario.demand)
        self.bookings: dict[int, Booking] = {}
        self.granted_at = np.full(n, np.nan)
        """When each vehicle's reservation was (last) granted [s] (NaN: never)."""
        self.group_size = np.zeros(n, dtype=np.int64)
        """Size of the group each vehicle was (last) granted with."""
        self.cancelled = np.zeros(n, dtype=np.int64)
        """How often each vehicle's booking was cancelled because it could not keep it."""
        self.unbooked_entries = np.zeros(n, dtype=bool)
        """Vehicles found past the line without a booking."""
        self.overlaps = 0
        """Steps x pairs of bookings that overlapped while neither could give way."""
        self.first_asked = np.full(n, np.nan)
        self._yielding: dict[int, int] = {}
        """Without lights: HVs before the line that can still stop there comfortably, by
        movement; each yields to the CAVs whose movements have right of way over its own."""
        self._order = 0
        self._next_ask = np.zeros(n)
        self._done = np.zeros(n, dtype=bool)
        self._sent: str | None = None
        self._moving_hvs = self.hv_light and cfg.hv_request_distance > 0
        """HVs may be granted while they approach: the schedule then keeps the entry rule
        (`ConflictSchedule.is_free`)."""
        self.schedule = self._new_schedule()

    def describe(self, vehicle: int, time: float) -> str:
        booking = self.bookings.get(vehicle)
        cancelled = f"; cancelled {self.cancelled[vehicle]}x" if self.cancelled[vehicle] else ""
        if booking is None:
            if self.unbooked_entries[vehicle]:
                return "entered without a grant" + cancelled
            asked = self.first_asked[vehicle]
            state = "not asked yet" if np.isnan(asked) else f"waiting since {asked:.1f} s"
            return state + cancelled
        state = f"granted at {booking.granted_at:.1f} s in a group of {booking.group}"
        live = booking.end > -np.inf
        if not live.any() or booking.end[live].max() < time:
            return state + "; every slot over by then" + cancelled
        return state + f"; slots {booking.start[live].min():.1f}-{booking.end[live].max():.1f}" \
            f" s" + cancelled

    # -- trajectories -------------------------------------------------------------------------
    def _exact(self, movement: int, dist: float, speed: float, now: float
               ) -> tuple[np.ndarray, np.ndarray]:
        """Intervals of the trajectory a granted CAV is driven along, from its state now."""
        cfg = self.config
        _, near, far = self.paths[movement]
        v_cruise = float(self.v_cruise[movement])
        t_in = travel_time(dist + near, speed, v_cruise, cfg.accel, cfg.decel)
        t_out = travel_time(dist + far, speed, v_cruise, cfg.accel, cfg.decel)
        point = self.headway_point[movement]
        t_out[point] += self._headway(speed_after(dist + near[point], speed, v_cruise, cfg.accel,
                                                  cfg.decel))
        return now + t_in - cfg.margin, now + t_out + cfg.margin

    def _headway(self, v: np.ndarray) -> np.ndarray:
        """Time [s] a CAV passing a headway point at speed `v` keeps it from the next CAV: the
        Krauss follower's headway at top speed, plus the lead such a follower gains while this
        one accelerates from `v` to top speed at the vehicles' acceleration."""
        vehicles = self.scenario.vehicles
        top = vehicles.max_speed
        v = np.minimum(v, top)
        return CAV_TAU_S + (vehicles.length + vehicles.min_gap) / top \
            + (top - v) ** 2 / (2 * vehicles.accel * top)

    def _bounds(self, movement: int, dist: float, speed: float, now: float
                ) -> tuple[np.ndarray, np.ndarray]:
        """Intervals that cover any driving from its state now between the vehicles' top
        acceleration (no driver model exceeds it) and the slow one, never faster than the
        cruising speed once over the line."""
        cfg = self.config
        _, near, far = self.paths[movement]
        v_cruise = float(self.v_cruise[movement])
        top = max(v_cruise, speed)
        t_in = travel_time(dist + near, speed, top, self.scenario.vehicles.accel, cfg.decel)
        t_out = travel_time(dist + far, speed, v_cruise, cfg.hv_slow_accel, cfg.decel)
        return self._no_headway(movement, now + t_in - cfg.margin, now + t_out + cfg.margin)

    def _no_headway(self, movement: int, start: np.ndarray, end: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Bounds book no headway point: drivers keep their own headways."""
        point = self.headway_point[movement]
        return np.where(point, -np.inf, start), np.where(point, -np.inf, end)

    def request(self, k: int, movement: int, dist: float, speed: float, now: float,
                after: Request | None) -> Request:
        """The occupancy a vehicle asks for. A CAV leading its group gets one exact interval
        per zone (the controller drives that trajectory). An HV, or any follower in a group,
        gets bounds: it starts no earlier than at the top acceleration (or just after its
        predecessor at its fastest) and crosses the line at cruising speed; it ends no later
        than at its slowest, having crossed the line from standstill."""
        cfg, vehicles = self.config, self.scenario.vehicles
        _, near, far = self.paths[movement]
        v_cruise = float(self.v_cruise[movement])
        if after is None and not self.scenario.demand.is_hv[k]:
            start, end = self._exact(movement, dist, speed, now)
            line = now + float(travel_time(dist, speed, v_cruise, cfg.accel, cfg.decel))
            return Request(k, self.own[movement], self.foe[movement], start, end, line, line,
                           True)
        line_fast = now + float(travel_time(dist, speed, max(v_cruise, speed), vehicles.accel,
                                            cfg.decel))
        line_slow = now + float(travel_time(dist, speed, v_cruise, cfg.hv_slow_accel, cfg.decel))
        if after is None and not self._hv_waits(dist, speed):
            # an HV asking on its approach: any driving from its state on, as the per-step check
            # keeps it (`_bounds`)
            start, end = self._bounds(movement, dist, speed, now)
            return Request(k, self.own[movement], self.foe[movement], start, end, line_fast,
                           line_slow, False)
        if after is not None:
            line_fast = max(line_fast, after.line_fast + cfg.follower_headway)
            line_slow = max(line_slow, after.line_slow
                            + FOLLOWER_SLOW_HEADWAY_FACTOR * cfg.follower_headway)
        start = line_fast + np.maximum(near, 0.0) / v_cruise - cfg.margin
        end = line_slow + travel_time(far, 0.0, v_cruise, cfg.hv_slow_accel, cfg.decel) \
            + cfg.margin
        start, end = self._no_headway(movement, start, end)
        return Request(k, self.own[movement], self.foe[movement], start, end, line_fast,
                       line_slow, False)

    def _hv_waits(self, dist: float, speed: float) -> bool:
        """Whether an HV waits at the line: its front close to it, nearly stopped."""
        return dist <= self.config.hv_wait_distance and speed < HV_WAITING_SPEED_M_S

    def _can_stop(self, dist: float, speed: float) -> bool:
        """Whether a CAV can still stop before the line at its top braking."""
        room = dist - speed * STOP_REACTION_S
        return room >= speed ** 2 / (2 * self.scenario.vehicles.decel)

    # -- keeping bookings to what vehicles really do ------------------------------------------
    def _revalidate(self, snap: Snapshot) -> None:
        """Rebuild the schedule from every booking's interval as of now; cancel the bookings
        that no longer fit while their CAV can still stop; book vehicles that entered without
        a grant."""
        now, demand = snap.time, self.scenario.demand
        rows = {int(k): r for r, k in enumerate(snap.index.tolist())}
        for vid in [v for v in self.bookings if v not in rows]:
            del self.bookings[vid]  # left the network
        if not self.hv_light:
            self._book_hvs(snap)
        firm: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        soft: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        d_all = snap.dist_to_stop
        inside = (d_all <= 0) & (d_all + self._flat.far_max[snap.movement] > 0)
        candidates = set(self.bookings) | set(snap.index[inside].tolist())
        for vid in sorted(candidates):
            row = rows[vid]
            m, d, v = int(snap.movement[row]), float(snap.dist_to_stop[row]), \
                float(snap.speed[row])
            _, _, far = self.paths[m]
            live = d + far > 0  # zones its body has not yet left
            booking = self.bookings.get(vid)
            # a headway point behind the front keeps the end it was booked with until then
            frozen = self.headway_point[m] & ~live & (booking.end > now) if booking is not None \
                else np.zeros(len(far), dtype=bool)
            if not (live | frozen).any():
                if d <= -LINE_EPS_M:  # past the line and out of every zone: done
                    self.bookings.pop(vid, None)
                continue  # (a movement with no zone keeps its grant up to the line)
            if booking is None:
                if d > -LINE_EPS_M:
                    continue  # not granted and before the line: nothing to book
                # entered without a grant: book whatever it may still need
                self.unbooked_entries[vid] = True
                start, end = self._bounds(m, d, v, now)
                booking = self.bookings[vid] = Booking(self._order, False, start, end, now, 1)
                self._order += 1
            if booking.exact:
                start, end = self._exact(m, d, v, now)
                kept = np.all((start >= booking.start - KEEP_TOLERANCE_S)[live]) and \
                    np.all((end <= booking.end + KEEP_TOLERANCE_S)[live])
                if not kept:
                    booking.start = np.where(frozen, booking.start, start)
                    booking.end = np.where(frozen, booking.end, end)
            else:
                start, end = self._bounds(m, d, v, now)
                booking.start = np.maximum(booking.start, start)
                booking.end = np.maximum(booking.end, end)
            booking.start = np.where(live | frozen, booking.start, -np.inf)
            booking.end = np.where(live | frozen, booking.end, -np.inf)
            if demand.is_hv[vid]:
                # a granted driver keeps its green: its light goes back to red only when it is
                # stuck behind a predecessor that lost its booking (see below)
                cancellable = d > -LINE_EPS_M and v < HV_WAITING_SPEED_M_S \
                    and booking.after >= 0
            else:
                cancellable = d > -LINE_EPS_M and self._can_stop(d, v)
            (soft if cancellable else firm).append((booking.order, vid, booking.start,
                                                    booking.end))
        schedule = self._new_schedule()
        for group, check in ((firm, False), (soft, True)):
            for _, vid, start, end in sorted(group):
                m = int(snap.movement[rows[vid]])
                own, foe = self.own[m], self.foe[m]
                live = end > -np.inf
                after = self.bookings[vid].after
                # a follower's bounds hold only behind its predecessor's booking
                lost = after >= 0 and after not in self.bookings and after in rows \
                    and snap.dist_to_stop[rows[after]] > -LINE_EPS_M
                entry = self._entry(rows[vid], snap, self.bookings[vid].exact)
                if lost or not schedule.is_free(foe[live], start[live], end[live],
                                                self._yielding_to(m), vid, entry):
                    if check:
                        del self.bookings[vid]
                        self.granted_at[vid] = np.nan
                        self.cancelled[vid] += 1
                        continue
                    self.overlaps += 1
                schedule.reserve(vid, own[live], start[live], end[live], entry)
        self.schedule = schedule

    def _new_schedule(self) -> ConflictSchedule:
        """An empty schedule, with the entry rule where HVs may be granted on their approach."""
        return ConflictSchedule(self.n_slots,
                                self.scenario.demand.is_hv if self._moving_hvs else None)

    def _entry(self, row: int, snap: Snapshot, exact: bool) -> float:
        """The earliest time a booked vehicle enters the junction, less the margin [s]: on its
        trajectory (`exact`) or at the top acceleration; -inf once its front is past the line."""
        cfg, m = self.config, int(snap.movement[row])
        d, v = float(snap.dist_to_stop[row]), float(snap.speed[row])
        if d <= -LINE_EPS_M:
            return -np.inf
        v_cruise = float(self.v_cruise[m])
        if exact:
            t = travel_time(d, v, v_cruise, cfg.accel, cfg.decel)
        else:
            t = travel_time(d, v, max(v_cruise, v), self.scenario.vehicles.accel, cfg.decel)
        return snap.time - cfg.margin + float(t)

    def _book_hvs(self, snap: Snapshot) -> None:
        """Without lights: book every HV within the request distance afresh from its state, on
        its bounds; an HV whose movement yields to another one from its earliest arrival on
        with no end in each zone it has not yet left (it may wait for as long as SUMO's right of
        way has it wait, at the line or, turning left, inside the junction). An HV behind a
        vehicle of its lane that holds no booking is not booked: it cannot reach the line
        first."""
        cfg, now = self.config, snap.time
        d_all = snap.dist_to_stop
        hv = snap.is_hv & (d_all <= cfg.request_distance) \
            & (d_all + self._flat.far_max[snap.movement] > 0)
        lane = self.lane_of_movement[snap.movement]
        before = d_all > -LINE_EPS_M
        self._yielding = {}
        for row in np.flatnonzero(hv & before).tolist():
            ahead = before & (lane == lane[row]) & (d_all < d_all[row])
            if any(int(k) not in self.bookings for k in snap.index[ahead].tolist()):
                self.bookings.pop(int(snap.index[row]), None)
                hv[row] = False
        for row in np.flatnonzero(hv).tolist():
            m, d, v = int(snap.movement[row]), float(snap.dist_to_stop[row]), \
                float(snap.speed[row])
            start, end = self._bounds(m, d, v, now)
            if self.scenario.net.yields[m].any():  # it may wait, at the line or inside
                end = np.where(end > -np.inf, np.inf, end)
            vid = int(snap.index[row])
            if d > -LINE_EPS_M and self._hv_can_yield(d, v) \
                    and not self._let_go(row, snap, hv):
                self._yielding[vid] = m
            old = self.bookings.get(vid)
            self.bookings[vid] = Booking(old.order if old else self._order, False, start, end,
                                         old.granted_at if old else now, 1)
            if old is None:
                self._order += 1
                self.granted_at[vid] = now

    def _let_go(self, row: int, snap: Snapshot, booked_hvs: np.ndarray) -> bool:
        """An HV waiting at the line that no booked HV with right of way over it holds back:
        CAVs then give way to it, so that it finds the gap SUMO's right of way waits for."""
        cfg, m = self.config, snap.movement
        if snap.dist_to_stop[row] > cfg.hv_wait_distance or \
                snap.speed[row] >= HV_WAITING_SPEED_M_S:
            return False
        return not (booked_hvs & self.scenario.net.yields[m[row], m]).any()

    def _hv_can_yield(self, dist: float, speed: float) -> bool:
        """Whether an HV can still stop before the line at its comfortable deceleration, one
        second of reaction included (SUMO's right of way then has it wait for a CAV that has
        priority)."""
        room = dist - speed * HV_REACTION_S
        return room >= speed ** 2 / (2 * self.scenario.vehicles.hv_comfort_decel)

    def _yielding_to(self, movement: int) -> frozenset[int]:
        """The booked HVs that will wait for a CAV of `movement` (none with lights)."""
        yields = self.scenario.net.yields
        return frozenset(v for v, m in self._yielding.items() if yields[m, movement])

    # -- one step -----------------------------------------------------------------------------
    def act(self, snap: Snapshot) -> Command:
        cfg, now = self.config, snap.time
        self._revalidate(snap)
        demand = self.scenario.demand
        k, m, d, v = snap.index, snap.movement, snap.dist_to_stop, snap.speed
        granted = np.array([int(x) in self.bookings for x in k.tolist()], dtype=bool)
        before_line = d > -LINE_EPS_M
        lane = self.lane_of_movement[m]

        # lane fronts: the first vehicle of each lane before the line that is not granted,
        # eligible when nothing granted is still ahead of it on its lane
        order = np.lexsort((d, lane))
        # behind a vehicle of another movement from its lane, in their shared stretch: a CAV's
        # exact trajectory takes no leader into account, and the one ahead may slow or stop
        # there (an HV yielding inside the junction, a CAV braked by the shield), so a CAV asks
        # only once that one has gone its own way, or behind granted CAVs whose trajectories
        # its own stays clear of (`_trails_clear`); `_follow` keeps it behind meanwhile
        others = self._other_movement_ahead(snap)
        behind_other = np.zeros(len(snap), dtype=bool)
        behind_other[others[0][others[2] > 0]] = True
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
            if is_hv and not self.hv_light:
                continue  # booked as it comes (`_book_hvs`), never asks
            if not is_hv and behind_other[row] and not self._trails_clear(row, snap, others):
                continue  # its trajectory could run into that vehicle: it waits behind it
            ready = (d[row] <= cfg.hv_request_distance or self._hv_waits(d[row], v[row])) \
                if is_hv else d[row] <= cfg.request_distance
            if ready:
                asking.append(row)
                if np.isnan(self.first_asked[k[row]]):
                    self.first_asked[k[row]] = now

        asking.sort(key=lambda r: self.first_asked[k[r]])
        waiting_movements: list[int] = []
        starving: list[int] = []
        """Movements of the requests refused for `max_wait` or longer: no later request that
        conflicts with one of them is granted before it."""
        for row in asking:
            vid, mv = int(k[row]), int(m[row])
            starved = cfg.max_wait > 0 and now - self.first_asked[vid] >= cfg.max_wait
            if self._grant(row, snap, lane, order, granted, waiting_movements, starving):
                continue
            waiting_movements.append(mv)
            if starved:
                starving.append(mv)
        return self._commands(snap, granted, others)

    def _grant(self, row: int, snap: Snapshot, lane: np.ndarray, order: np.ndarray,
               granted: np.ndarray, waiting_movements: list[int], starving: list[int]) -> bool:
        """Ask for the lane front in `row` (and its group); True if granted."""
        cfg, now, demand = self.config, snap.time, self.scenario.demand
        k, m, d, v = snap.index, snap.movement, snap.dist_to_stop, snap.speed
        vid, mv = int(k[row]), int(m[row])
        if any(self.conflicting[mv, w] for w in starving):
            return False  # it would pass a request that has waited too long
        if self._next_ask[vid] > now + TIME_EPS_S:
            return False
        if self.strict_fcfs and any(self.conflicting[mv, w] or mv == w
                                    for w in waiting_movements):
            return False
        group = self._group(row, snap, lane, order, granted)
        requests: list[Request] = []
        for j, r in enumerate(group):
            if not demand.is_hv[k[r]] and not self._can_stop(float(d[r]), float(v[r])):
                break  # a CAV that could not stop if its booking were cancelled
            req = self.request(int(k[r]), int(m[r]), float(d[r]), float(v[r]), now,
                               requests[-1] if j else None)
            if not self.schedule.is_free(req.foe, req.start, req.end,
                                         self._yielding_to(int(m[r])), req.vehicle,
                                         req.line_fast - cfg.margin):
                break
            requests.append(req)
        if not requests:
            self._next_ask[vid] = now + cfg.request_period
            return False
        after = -1
        for req in requests:
            self.schedule.reserve(req.vehicle, req.own, req.start, req.end,
                                  req.line_fast - cfg.margin)
            self.bookings[req.vehicle] = Booking(self._order, req.exact, req.start, req.end,
                                                 now, len(requests), after)
            after = req.vehicle
            self._order += 1
            self.granted_at[req.vehicle] = now
            self.group_size[req.vehicle] = len(requests)
        granted[group[:len(requests)]] = True
        return True

    def _group(self, row: int, snap: Snapshot, lane: np.ndarray, order: np.ndarray,
               granted: np.ndarray) -> list[int]:
        if self.group == "single":
            return [row]
        demand = self.scenario.demand
        same = [r for r in order.tolist() if lane[r] == lane[row]
                and snap.dist_to_stop[r] > -LINE_EPS_M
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

    def _cav_speeds(self, snap: Snapshot, rows: np.ndarray, granted: np.ndarray, go: np.ndarray,
                    hold: np.ndarray) -> np.ndarray:
        """Speeds [m/s] of the driven CAVs (snapshot `rows`) before the shield's braking: a
        granted one drives its trajectory (`go`), any other one keeps able to stop before the
        line (`hold`)."""
        return np.where(granted, go, hold)

    def _shield(self, snap: Snapshot, rows: np.ndarray) -> np.ndarray:
        """For the CAVs in `rows`: how far ahead [m] the first zone is that another movement's
        vehicle is in now and, at the speeds both have now, will not have left when the CAV
        arrives (inf where there is none)."""
        cfg, flat = self.config, self._flat
        past = -snap.dist_to_stop  # front's distance past the line
        ahead = np.full(len(rows), np.inf)
        inner = np.flatnonzero(past > 0)
        if len(inner) == 0 or len(rows) == 0:
            return ahead
        row, j = self._expand(snap.movement[inner])
        row = inner[row]
        hit = (past[row] > flat.enter[j]) & (past[row] < flat.far[j])
        row, j = row[hit], j[hit]
        if len(row) == 0:
            return ahead
        # until the occupant's body has left [s]: its booked end there, which every step keeps
        # to its real state; at its speed now where it holds no booking
        speed = np.maximum(snap.speed[row], cfg.zone_speed_floor)
        clear = (flat.far[j] - past[row]) / speed
        booked_end = np.full(len(row), np.nan)
        for e, (r, jj) in enumerate(zip(row.tolist(), j.tolist())):
            booking = self.bookings.get(int(snap.index[r]))
            if booking is not None:
                booked_end[e] = booking.end[jj - flat.first[snap.movement[r]]] - snap.time
        clear = np.where(np.isnan(booked_end), clear + cfg.margin, booked_end)
        n = self.n_zones
        clear_at = np.full((n, 2), -np.inf)  # per zone and side (which of its two movements)
        np.maximum.at(clear_at, (flat.zone[j], flat.side[j]), clear)
        mine, i = self._expand(snap.movement[rows])
        gap = flat.enter[i] - past[rows[mine]]
        arrive = gap / np.maximum(snap.speed[rows[mine]], cfg.zone_speed_floor)
        other = clear_at[flat.zone[i], 1 - flat.side[i]]
        blocked = (gap > 0) & (other > arrive)
        np.minimum.at(ahead, mine[blocked], gap[blocked])
        return ahead

    def _other_movement_ahead(self, snap: Snapshot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`LaneFollowing.ahead` within SHIELD_GAP_M, once per step: both the asking (`act`)
        and `_follow` use it."""
        return self.following.ahead(snap, SHIELD_GAP_M)

    def _trails_clear(self, row: int, snap: Snapshot,
                      ahead: tuple[np.ndarray, np.ndarray, np.ndarray]) -> bool:
        """Whether the CAV in `row` may ask while vehicles of other movements from its lane are
        ahead of it in their shared stretches (`ahead`, as `_other_movement_ahead`): each is a
        CAV driven along a granted trajectory, and this one's own trajectory, from its state
        now, stays far enough behind it that `_follow` would never brake it, for as long as
        the other's rear is in the stretch (within FOLLOW_HORIZON_S)."""
        r, q, gap = ahead
        leads = q[(r == row) & (gap > 0)].tolist()
        bookings = [self.bookings.get(int(snap.index[lead])) for lead in leads]
        if any(snap.is_hv[lead] or b is None or not b.exact for lead, b in zip(leads, bookings)):
            return False  # an HV, or a CAV not driven along a trajectory: no promise
        cfg, vehicles, dt = self.config, self.scenario.vehicles, self.scenario.step_length
        t = np.arange(0.0, FOLLOW_HORIZON_S, dt)
        m = int(snap.movement[row])
        s_self, v_self = motion_after(t, float(snap.speed[row]), float(self.v_cruise[m]),
                                      cfg.accel, cfg.decel)
        front = s_self - float(snap.dist_to_stop[row])
        for lead in leads:
            ml = int(snap.movement[lead])
            s_lead, v_lead = motion_after(t, float(snap.speed[lead]), float(self.v_cruise[ml]),
                                          cfg.accel, cfg.decel)
            rear = s_lead - float(snap.dist_to_stop[lead]) - vehicles.length
            free = np.maximum(0.0, rear - front - SHIELD_GAP_M - FOLLOW_SLACK_M - v_self * dt)
            unbraked = v_self <= np.sqrt(v_lead ** 2 + 2 * vehicles.decel * free)
            within = rear < self.following.shared[ml, m]
            if within[-1] or not unbraked[within].all():
                return False  # it would be braked, or they are not known to part in time
        return True

    def _follow(self, snap: Snapshot, rows: np.ndarray,
                ahead: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """For the CAVs in `rows`: the fastest speed [m/s] at which each can still stop behind a
        vehicle of another movement from its entrance lane that is ahead of it in the junction
        while their paths have not parted (`ahead`, as `_other_movement_ahead`; inf where there
        is none); the command acts a step late."""
        return self.following.allowed(snap, rows, ahead, SHIELD_GAP_M, self.scenario.step_length)

    def _expand(self, movements: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position in `movements`, index into the flat zone arrays) for every zone on each
        movement's path."""
        flat = self._flat
        counts = flat.count[movements]
        pos = np.repeat(np.arange(len(movements)), counts)
        within = np.arange(len(pos)) - np.repeat(np.cumsum(counts) - counts, counts)
        return pos, flat.first[movements[pos]] + within

    def _commands(self, snap: Snapshot, granted: np.ndarray,
                  others: tuple[np.ndarray, np.ndarray, np.ndarray]) -> Command:
        cfg, dt = self.config, self.scenario.step_length
        demand, vehicles = self.scenario.demand, self.scenario.vehicles
        k, m, d, v = snap.index, snap.movement, snap.dist_to_stop, snap.speed
        cav = ~demand.is_hv[k]
        exited = d <= -self.path_length[m]
        v_cruise = self.v_cruise[m]
        go = np.where(v < v_cruise, np.minimum(v + cfg.accel * dt, v_cruise),
                      np.maximum(v - cfg.decel * dt, v_cruise))
        hold = np.minimum(np.minimum(v + cfg.accel * dt, vehicles.max_speed),
                          np.sqrt(np.maximum(0.0, 2 * cfg.stop_decel * (d - cfg.hold_distance))))
        drive = cav & ~exited & ~self._done[k]
        speeds = self._cav_speeds(snap, np.flatnonzero(drive), granted[drive], go[drive],
                                  hold[drive])
        ahead = self._shield(snap, np.flatnonzero(drive))
        brake = np.sqrt(np.maximum(0.0, 2 * vehicles.decel * (ahead - SHIELD_GAP_M)))
        follow = self._follow(snap, np.flatnonzero(drive), others)
        speeds = np.minimum(np.minimum(speeds, brake), follow)
        release = k[cav & exited & ~self._done[k]]
        self._done[release] = True
        if not self.hv_light:
            return Command(vehicles=k[drive], speeds=speeds, release=release)
        # virtual traffic lights: green for a link while the first HV before its line is granted
        waiting = np.flatnonzero(demand.is_hv[k] & (d > -LINE_EPS_M))
        first = waiting[np.lexsort((d[waiting], m[waiting]))]
        first = first[np.concatenate([[True], np.diff(m[first]) != 0])] if len(first) else first
        green = np.zeros(len(self.path_length), dtype=bool)
        green[m[first]] = granted[first]
        state = "".join("G" if mv >= 0 and green[mv] else "r" for mv in self.signal_links)
        signal = None if state == self._sent else state
        self._sent = state
        return Command(vehicles=k[drive], speeds=speeds, release=release, signal=signal)
