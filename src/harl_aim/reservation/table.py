"""HARL's expected reservation table M over (conflict point, future time slot), for every
vehicle on the network, CAVs and HVs alike (Algorithm 1 of the paper), in array operations.

Each vehicle expects to occupy each conflict point ahead of it from d/v to (d + l)/v, with d the
distance of its front to the point, v its speed and l its length, in slots of `slot_length`
over a horizon of `horizon` slots. Vehicles are assigned closest-first by their distance to the
last conflict point of their path; a vehicle *clashes* when a slot it asks for is already held
by a vehicle assigned before it, and that vehicle *is clashed*. Both join the set Lc.

Where the paper is vague (docs/design.md, "Reservation table"):
- an interval is kept when it overlaps the horizon at all (the paper's test, start or end
  inside the horizon, would drop a stopped vehicle standing on a point, which holds it for the
  whole horizon);
- speeds below `stopped_speed` count as `stopped_speed`, so d/v never divides by zero and a
  stopped vehicle's intervals start far in the future unless it stands on the point;
- slots are [floor(start / slot), floor(end / slot)], both ends included.

`clearance` (beyond the paper; docs/design.md, "Conflict points with a width") widens each
point along each of its two paths to the stretch where the two vehicles' bodies could touch,
so a vehicle holds it from when its front enters that stretch until its rear leaves it; 0 is
the paper's point, which two vehicles can pass a slot apart while their bodies meet.

`arrival` (beyond the paper; docs/design.md, "Arrival windows") picks how a vehicle's interval
starts: `speed` is the paper's d/v; `window` starts it at the earliest time the vehicle can
reach the point (accelerating from its speed at the vehicles' acceleration up to their maximum
speed) and still ends it at (d + l)/v, so the interval covers every time the vehicle may be on
the point. Under `speed` a vehicle that stops before the junction leaves the table, clashing
with nobody; under `window` it keeps its claim on the points ahead of it.
`window-yielding-hvs` (docs/design.md, "Standing HVs yield") is `window` but for the HVs that
stand still, which get the paper's d/v: under SUMO's right of way an HV that stands is yielding
to a vehicle with the right of way, and a claim from now on would have that vehicle wait for it.

`order` (beyond the paper; docs/design.md, "Who is assigned first") picks the assignment order:
`last-point` is the paper's, closest to the last conflict point first; `entered` puts every
vehicle already past its stop line before every vehicle not yet there, so one that has
committed to the junction never waits on a claim of one that can still stop; `committed` puts
first every vehicle that can no longer stop before its line, and never a vehicle before the
one ahead of it on its lane (which it cannot pass).

`order_by` (beyond the paper; docs/design.md, "Who is first by time") picks what the order
ranks by: `distance` is the paper's distance to the last conflict point of the path; `time` is
the earliest time the vehicle can get there (accelerating at the vehicles' acceleration up to
their top speed), so that a vehicle driving at speed goes before one standing nearer, which
loses less by waiting. `entered` and `committed` keep their groups and lanes under either.
`waiting_credit` (beyond the paper; docs/design.md, "Waiting earns its turn"), with `order_by`
time: every second a vehicle has stood before its line moves it this many seconds up the
order, so that one standing at a minor road's line ranks, in the end, before the vehicles
coming at speed on the road with the right of way, which would otherwise always go first.

`claim` (beyond the paper; docs/design.md, "Claims for going now") picks how a CAV's interval
ends: `speed` is the paper's (d + l)/v, which grows without bound as the CAV slows, so a CAV
that brakes for a clash holds its points to the horizon's end; under `go-now` a CAV that can
still stop holds each point from the earliest time it can get there until it would have left
it going now, and so claims only what it will use if it is let go; one that can no longer stop
keeps the paper's end.

`standing_hvs` (beyond the paper; docs/design.md, "A standing HV is in the way"): an HV that
stands still is not committed (above), so the order may put a CAV before it; with 1, a vehicle
that can still stop before its line clashes with an HV standing with its body on a point's
stretch (a left-turner waiting inside the junction) wherever it asks for that point, whatever
the order, and does not go in while the HV stands there. One already committed keeps going.

`hv_right_of_way` (beyond the paper; docs/design.md, "HVs keep their right of way"): HVs do not
read the table, so the order cannot make one wait. With 1, a CAV that can still stop before its
line clashes with every HV whose movement has the right of way over its own by the net's
`<request>` rules and that asks for one of its slots, whatever their order, and that HV is
clashed; 0 is the paper's table, where only the order decides.

`hvs_give_way` (beyond the paper; docs/design.md, "HVs give way, and get their turn"): SUMO
slows an HV for a vehicle whose movement has the right of way over its own. With 1, an HV more
than a length before its line holds nothing, on a point it can still stop before (at
`commit_decel`), against such a vehicle, whatever the order: that vehicle does not clash with
it. The HV itself is still marked clashed there (it holds a slot the other asks for), so its
neighbours see it in Lc. Within a length of its line SUMO may give it a gap the table does not
see, and it counts as it ranks.

`front_hvs` (beyond the paper; same entry), with `hv_right_of_way`: a CAV that can still stop
also gives way to an HV standing at the front of a lane of another movement (within a length of
its line, or past it), whichever movement has the right of way, so that a yielding HV gets its
gap. It gives way at once, with no patience, and so can starve the road with the right of way;
it needs a window arrival to act on HVs that stand short of the point (under `speed` their
d/v lies past the horizon).

`follow_own` (beyond the paper; docs/design.md, "A queue follows its leader"): in the paper's
table two vehicles of one movement clash wherever their intervals on a point overlap, so a
CAV behind another clashes whenever its window reaches back into its leader's, and is held,
though it can only follow it. With 1, a vehicle's requests meet those of the other
movements' vehicles alone, in the clashes both ways (the order is unchanged, and a standing HV
still bars it, `standing_hvs`).

`wait_inside` (beyond the paper; docs/design.md, "Waiting inside the junction"): in the paper
a CAV that gives way waits at its line, from where its turn takes longest to clear the foe it
waits for. With 1, a CAV's line is moved, for every rule of "can still stop" (go-now claims,
giving way to HVs, being barred by a standing vehicle), to its movement's wait line: where
SUMO's drivers of its movement wait inside the junction (a left turn's internal junction), no
further than where its path first nears a movement that does not yield to it, if it yields to
some (else its stop line). The order still ranks by the stop line. The points before the wait
line are of movements that yield to it; a CAV that clashed at the previous decision holds them
to the horizon's end, as it may stand on them, and a standing CAV, like a standing HV, bars for
the whole horizon every point its body stands on. An HV behind a vehicle that has not yet
passed its wait line is not at the front of its lane. `clash_at` says where a vehicle's first
clash lies ahead, so that it can roll no further.

`lane_queues` (beyond the paper; docs/design.md, "A lane's queue"): `queues` has a vehicle
reach each point no earlier than the one ahead of it on its movement; with 1, it also reaches
its points no earlier than every vehicle ahead of it on its entrance lane, of any movement,
reaches its first.

`hvs_wait_inside` (beyond the paper; docs/design.md, "HVs wait inside the junction too"): with
`hvs_give_way`, an HV within a length of its line or past it counts as it ranks, as SUMO may
have given it a gap; but SUMO lets a left-turner from the road with the right of way roll past
its line to its internal junction whatever the oncoming traffic, and holds it there. With 1,
an HV of a movement with such a wait position that can still stop at it gives way as one
before its line does, so that a vehicle coming on the oncoming road is not held for one
creeping to where it will wait.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.config import check_fields, param
from harl_aim.scenario.config import VehicleSpec
from harl_aim.scenario.conflicts import ConflictPoints, point_extents
from harl_aim.scenario.netfile import NetFile

#: Status of a vehicle after the table is built from a snapshot.
ASSIGNED, HOLD, UNASSIGNED = 0, 1, 2
"""ASSIGNED: no clash. HOLD: clashes but was assigned at the previous step, so it keeps that
assignment (its RL action is not applied; it holds its speed). UNASSIGNED: clashes and was not
assigned before ("conflicted and unassigned" until the next step)."""
ARRIVALS = ("speed", "window", "window-yielding-hvs")
ORDERS = ("last-point", "entered", "committed")
ORDER_BY = ("distance", "time")
CLAIMS = ("speed", "go-now")


@dataclass(frozen=True)
class ReservationConfig:
    slot_length: float = param(0.1, "length of one time slot of the table", "s", gt=0)
    horizon: int = param(100, "number of future slots T_r", "slots", ge=1)
    stopped_speed: float = param(0.1, "speeds below this count as this (no division by 0)",
                                 "m/s", gt=0)
    arrival: str = param("speed", "when a vehicle's interval on a point starts: speed (d/v, "
                         "the paper), window (the earliest time it can get there), or "
                         "window-yielding-hvs (window, but d/v for an HV standing still)",
                         choices=ARRIVALS)
    clearance: float = param(0.0, "each conflict point widened along both paths to where "
                             "their centre lines are closer than this (a vehicle's width plus "
                             "a gap); 0: the paper's points", "m", ge=0, le=10)
    order: str = param("last-point", "the assignment order: closest to the last conflict "
                       "point first (last-point, the paper), or the vehicles inside the "
                       "junction before those not yet in it, each group in the paper's order "
                       "(entered)", choices=ORDERS)
    order_by: str = param("distance", "what the order ranks by: the distance to the last "
                          "conflict point of the path (distance, the paper) or the earliest "
                          "time the vehicle can get there (time)", choices=ORDER_BY)
    claim: str = param("speed", "how a CAV's interval on a point ends: at (d + l)/v at its "
                       "speed (speed, the paper), or, while it can still stop before its "
                       "stop line at commit_decel, when going now at go_accel would have "
                       "left the point (go-now)", choices=CLAIMS)
    commit_decel: float = param(2.5, "the braking under which a vehicle counts as able to "
                                "stop before its stop line (go-now claims, committed order)",
                                "m/s^2", gt=0)
    go_accel: float = param(1.875, "the acceleration at which a go-now claim leaves its "
                            "points (up to its turn's speed limit)", "m/s^2", gt=0)
    hv_right_of_way: int = param(0, "a CAV that can still stop clashes with every HV whose "
                                 "movement has the right of way over its own and asks for one "
                                 "of its slots, whatever the order (1), or only with vehicles "
                                 "assigned before it (0, the paper)", "", ge=0, le=1)
    hv_gap: float = param(1.0, "with hv_right_of_way: the CAV leaves an HV it gives way to "
                          "this much time before the HV's earliest arrival and after its exit "
                          "(SUMO's drivers accept gaps of about 1 s: jmTimegapMinor)", "s",
                          ge=0, le=10)
    turn_speeds: int = param(0, "a vehicle faster than its turn's speed limit is taken to "
                             "leave each point at that limit, as SUMO's drivers slow to it "
                             "(1), or at its speed (0, the paper)", "", ge=0, le=1)
    queues: int = param(0, "a vehicle is taken to reach each conflict point no earlier than "
                        "the vehicle ahead of it on its movement, which it cannot pass (1), or "
                        "as early as its own speed allows (0, the paper)", "", ge=0, le=1)
    standing_hvs: int = param(0, "a vehicle that can still stop before its line clashes with "
                              "an HV standing with its body on a conflict point's stretch "
                              "wherever it asks for that point, whatever the order (1), or by "
                              "their places in the order alone (0, the paper)", "", ge=0, le=1)
    hvs_give_way: int = param(0, "an HV more than a length before its line holds none of its "
                              "slots on a point it can still stop before (at commit_decel) "
                              "against a vehicle whose movement has the right of way over its "
                              "own, whatever the order, as SUMO slows it for that vehicle (1), "
                              "or by its place in the order (0, the paper)", "", ge=0, le=1)
    front_hvs: int = param(0, "with hv_right_of_way: a CAV that can still stop also gives way "
                           "to an HV of another movement standing at the front of its lane, "
                           "whichever movement has the right of way (1), or only to the HVs "
                           "with it (0)", "", ge=0, le=1)
    follow_own: int = param(0, "a vehicle does not clash with an earlier-assigned vehicle of its "
                            "own movement, nor is clashed by a later one: SUMO's car following "
                            "keeps it behind the one ahead (1; an HV standing on a point still "
                            "bars it under standing_hvs), or it does, as with any other (0, the "
                            "paper)", "", ge=0, le=1)
    waiting_credit: float = param(0.0, "with order_by time: each second a vehicle has stood "
                                  "before its line (slower than stopped_speed) ranks it as if "
                                  "it could get to its last conflict point this many seconds "
                                  "sooner (0: by that time alone)", "", ge=0, le=10)
    hvs_wait_inside: int = param(0, "with hvs_give_way: an HV of a movement SUMO holds inside "
                                 "the junction (a left turn's internal junction) that can "
                                 "still stop there (at commit_decel) holds nothing on the "
                                 "points it can still stop before against a vehicle it yields "
                                 "to, as SUMO holds it there for that vehicle, also within a "
                                 "length of its line and past it (1), or as it ranks there (0)",
                                 "", ge=0, le=1)
    lane_queues: int = param(0, "a vehicle is taken to reach its conflict points no earlier "
                             "than every vehicle ahead of it on its entrance lane reaches its "
                             "first, whatever their movements (1), or by `queues` alone (0)",
                             "", ge=0, le=1)
    wait_inside: int = param(0, "a CAV that can still stop before its movement's wait line "
                             "(where SUMO's drivers wait inside the junction, short of the "
                             "movements that do not yield to it) gives way and claims as one "
                             "before its stop line, and may wait there (1), or its stop line "
                             "is where it waits (0, the paper)", "", ge=0, le=1)
    # A field added here keeps as its default the behaviour from before it: a run's record or
    # a policy file from before the field means the default (evaluate.reusable).

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class ReservationTable:
    """The table built from one snapshot; row i of every per-vehicle array is vehicle i."""

    occupied: np.ndarray
    """(N_q, T_r) the paper's M: 1 where some vehicle expects to be."""
    holder: np.ndarray
    """(N_q, T_r) vehicle row of the first-assigned vehicle in each slot, -1 if free."""
    rank: np.ndarray
    """(N,) assignment order: 0 is assigned first (closest to its last conflict point)."""
    clash: np.ndarray
    """(N,) asks for a slot already held by an earlier-assigned vehicle."""
    clashed: np.ndarray
    """(N,) holds a slot that a later-assigned vehicle asks for."""
    status: np.ndarray
    """(N,) ASSIGNED, HOLD or UNASSIGNED."""
    clash_at: np.ndarray
    """(N,) [m] from the front to where the stretch of the first point ahead that it clashes
    at begins; inf where it clashes at none ahead (with `wait_inside` only; else all inf)."""

    @property
    def in_conflict(self) -> np.ndarray:
        """(N,) membership of the set Lc."""
        return self.clash | self.clashed


class _PathConflictPoints:
    """Flat arrays of every movement's conflict points in path order (built once per net),
    with the stretch of the path each point holds (`enter` to `leave`, both `at` for the
    paper's points)."""

    def __init__(self, conflicts: ConflictPoints,
                 extents: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        per = [conflicts.of_movement(m) for m in range(conflicts.distance.shape[0])]
        self.count = np.array([len(p) for p, _ in per])
        self.first = np.concatenate([[0], np.cumsum(self.count)])
        self.point = np.concatenate([p for p, _ in per]).astype(np.int64)
        self.at = np.concatenate([d for _, d in per])
        self.enter, self.leave = (np.concatenate([e[m, p] for m, (p, _) in enumerate(per)])
                                  for e in extents or (conflicts.distance,) * 2)
        self.last = np.array([d[-1] if len(d) else 0.0 for _, d in per])
        self.n_points = conflicts.count
        pairs = conflicts.movements[self.point]
        mover = np.repeat(np.arange(len(per)), self.count)
        self.foe = np.where(pairs[:, 0] == mover, pairs[:, 1], pairs[:, 0])
        """The other movement at each entry's point."""

    def wait_lines(self, yields: np.ndarray, waits: np.ndarray) -> np.ndarray:
        """(M,) [m] past its stop line, where each movement's vehicles can wait inside the
        junction: where SUMO's drivers wait (`waits`, the net's `wait_positions`; SUMO's own
        drivers take a vehicle standing anywhere else inside as one they must let through
        first), and no further than where its path first nears (the stretch of a point
        begins) a movement that does not yield to it, `yields` the net's (M, M); 0 for a
        movement that yields to none, which has nothing to wait for."""
        out = np.zeros(len(self.count))
        for m in range(len(self.count)):
            entries = slice(self.first[m], self.first[m + 1])
            foe = self.foe[entries]
            if waits[m] > 0 and yields[m, foe].any():
                out[m] = max(min(float(self.enter[entries][~yields[foe, m]].min()), waits[m]),
                             0.0)
        return out

    def of_vehicles(self, movement: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One entry per (vehicle, conflict point on its path), in path order: the vehicle's
        row, and the point's index into these flat arrays."""
        counts = self.count[movement]
        vehicle = np.repeat(np.arange(len(movement)), counts)
        within = np.arange(len(vehicle)) - np.repeat(np.cumsum(counts) - counts, counts)
        return vehicle, self.first[movement[vehicle]] + within


class ReservationBuilder:
    """Builds the table of one junction from snapshots; the path arrays are made once."""

    def __init__(self, conflicts: ConflictPoints, cfg: ReservationConfig | None = None,
                 vehicles: VehicleSpec | None = None, net: NetFile | None = None) -> None:
        """`vehicles`: their acceleration and top speed give the `window` arrivals; `net`:
        its paths give a `clearance` its stretches."""
        self.cfg = cfg or ReservationConfig()
        if (self.cfg.arrival != "speed" or self.cfg.claim == "go-now"
                or self.cfg.order_by == "time") and vehicles is None:
            raise ValueError("window arrivals, go-now claims and an order by time need the "
                             "vehicles' acceleration and top speed")
        if self.cfg.waiting_credit and self.cfg.order_by != "time":
            raise ValueError("waiting_credit needs order_by time: the credit is in seconds")
        if self.cfg.clearance > 0 and net is None:
            raise ValueError("a clearance needs the net whose paths it widens the points along")
        self.paths = _PathConflictPoints(conflicts, None if self.cfg.clearance == 0 else
                                         point_extents(net, conflicts, self.cfg.clearance))
        self._reach = None if vehicles is None else (vehicles.accel, vehicles.max_speed)
        if (self.cfg.claim == "go-now" or self.cfg.order == "committed") and net is None:
            raise ValueError("go-now claims and the committed order need the net: its turns' "
                             "speed limits and lanes")
        if self.cfg.turn_speeds and net is None:
            raise ValueError("turn_speeds needs the net: its turns' speed limits")
        self._turn_top = net.junction_speeds if self.cfg.turn_speeds else None
        self._go = None if self.cfg.claim != "go-now" else _GoNow(
            vehicles.accel, vehicles.max_speed, self.cfg.go_accel,
            np.minimum(vehicles.max_speed, net.junction_speeds))
        if (self.cfg.hv_right_of_way or self.cfg.hvs_give_way) and net is None:
            raise ValueError("hv_right_of_way and hvs_give_way need the net: its right of way")
        if self.cfg.front_hvs and not self.cfg.hv_right_of_way:
            raise ValueError("front_hvs needs hv_right_of_way")
        if self.cfg.wait_inside and net is None:
            raise ValueError("wait_inside needs the net: its right of way")
        if self.cfg.hvs_wait_inside and not self.cfg.hvs_give_way:
            raise ValueError("hvs_wait_inside needs hvs_give_way")
        self._hv_wait = net.wait_positions if self.cfg.hvs_wait_inside else None
        """(M,) [m] past each movement's stop line, where SUMO holds its drivers for their
        foes (`hvs_wait_inside`)."""
        self._yields = net.yields if self.cfg.hv_right_of_way or self.cfg.hvs_give_way \
            else None
        self.wait_line = self.paths.wait_lines(net.yields, net.wait_positions) \
            if self.cfg.wait_inside else np.zeros(len(self.paths.count))
        """(M,) [m] past each movement's stop line, where its CAVs wait (`wait_inside`; else
        0: at the stop line)."""
        self._lane = None  # per movement: an index of the lane it starts from
        if self.cfg.order == "committed" or self.cfg.wait_inside or self.cfg.lane_queues:
            self._lane = np.unique([m.from_lane for m in net.movements], return_inverse=True)[1]

    def to_next_point(self, movement: np.ndarray, dist_to_stop: np.ndarray) -> np.ndarray:
        """[m] From each vehicle's front to where the next conflict point on its path that it
        has not reached yet begins (its stretch, with a clearance); inf past its last."""
        movement = np.asarray(movement)
        vehicle, flat = self.paths.of_vehicles(movement)
        d_in = np.asarray(dist_to_stop)[vehicle] + self.paths.enter[flat]
        out = np.full(len(movement), np.inf)
        ahead = d_in > 0
        np.minimum.at(out, vehicle[ahead], d_in[ahead])
        return out

    def build(self, movement: np.ndarray, dist_to_stop: np.ndarray, speed: np.ndarray,
              length: float | np.ndarray, assigned_before: np.ndarray | None = None,
              is_hv: np.ndarray | None = None,
              waited: np.ndarray | None = None,
              clashed_before: np.ndarray | None = None) -> ReservationTable:
        """M, Lc and the statuses for the vehicles of one snapshot; `assigned_before` (N,)
        says which vehicles were assigned at the previous step, `is_hv` (N,) which are HVs
        (needed by every setting that treats HVs apart: `window-yielding-hvs` arrivals,
        `go-now` claims, `hv_right_of_way`, `standing_hvs`, `hvs_give_way`, `wait_inside`),
        `waited` (N,) how long each has stood before its line so far [s] (needed by
        `waiting_credit`), `clashed_before` (N,) which clashed at the previous step (needed
        by `wait_inside`)."""
        cfg, speed = self.cfg, np.asarray(speed, dtype=float)
        if cfg.waiting_credit and waited is None:
            raise ValueError("waiting_credit needs how long each vehicle has waited")
        if cfg.wait_inside and clashed_before is None:
            raise ValueError("wait_inside needs which vehicles clashed at the previous step")
        needs = {f"{cfg.arrival} arrivals": cfg.arrival == "window-yielding-hvs",
                 "go-now claims": cfg.claim == "go-now", "hv_right_of_way": cfg.hv_right_of_way,
                 "standing_hvs": cfg.standing_hvs, "hvs_give_way": cfg.hvs_give_way,
                 "wait_inside": cfg.wait_inside}
        if is_hv is None and any(needs.values()):
            named = [k for k, on in needs.items() if on]
            raise ValueError(f"{', '.join(named)} need{'s' if len(named) == 1 else ''} to know "
                             "which vehicles are HVs")
        yielding = go_now = None
        standing_hv = np.zeros(len(speed), bool) if is_hv is None else \
            np.asarray(is_hv, bool) & (speed < cfg.stopped_speed)
        if cfg.arrival == "window-yielding-hvs":
            yielding = standing_hv
        # past its line a vehicle can no longer stop before it, except an HV standing there:
        # SUMO holds it for its foes (a left-turner waiting inside the junction), so it does
        # not go first, or it and the CAV it waits for would wait for each other
        committed = (dist_to_stop <= speed ** 2 / (2 * cfg.commit_decel)) & ~standing_hv
        at_front = dist_to_stop <= length  # at the front of its lane: within a length, or past
        # can still stop where it waits: its stop line, or with wait_inside a CAV's wait line
        # (the order still puts first every vehicle that cannot stop before its stop line)
        stoppable, waits = ~committed, None
        if cfg.wait_inside:
            # nor is one at the front of its lane while the one ahead of it waits inside
            at_front &= ~_behind_waiting(self._lane[movement], dist_to_stop,
                                         -(self.wait_line[movement] + length))
            cav = ~np.asarray(is_hv, bool)
            to_wait = dist_to_stop + np.where(cav, self.wait_line[movement], 0.0)
            stoppable = (to_wait > speed ** 2 / (2 * cfg.commit_decel)) | standing_hv
            waits = (cav & stoppable & np.asarray(clashed_before, bool),
                     self.wait_line)
        if cfg.claim == "go-now":
            go_now = ~np.asarray(is_hv, bool) & stoppable
        give_way = None
        if cfg.hv_right_of_way:
            front = standing_hv & at_front if cfg.front_hvs else None
            give_way = _GiveWay(self._yields, np.asarray(is_hv, bool),
                                ~np.asarray(is_hv, bool) & stoppable,
                                round(cfg.hv_gap / cfg.slot_length), cfg.horizon, front)
        key = dist_to_stop + self.paths.last[movement]  # the paper's: to the last point
        if cfg.order_by == "time":
            key = earliest_arrival(key, speed, *self._reach)
            if cfg.waiting_credit:
                key = key - cfg.waiting_credit * np.asarray(waited, dtype=float)
        if cfg.order == "committed":
            key = _committed_key(key, committed, self._lane[movement], dist_to_stop)
        return _build(self.paths, cfg, movement, dist_to_stop, speed, length,
                      assigned_before, key, at_front,
                      None if cfg.arrival == "speed" else self._reach,
                      yielding, go_now, self._go, give_way, self._turn_top,
                      (standing_hv | (speed < cfg.stopped_speed) if cfg.wait_inside
                       else standing_hv, stoppable) if cfg.standing_hvs or cfg.wait_inside
                      else None,
                      (self._coming_hvs(movement, dist_to_stop, speed, is_hv, at_front),
                       self._yields) if cfg.hvs_give_way else None, waits,
                      self._lane[movement] if cfg.lane_queues else None)

    def _coming_hvs(self, movement: np.ndarray, dist_to_stop: np.ndarray, speed: np.ndarray,
                    is_hv: np.ndarray, at_front: np.ndarray) -> np.ndarray:
        """(N,) The HVs SUMO slows for the vehicles they yield to (`hvs_give_way`): those more
        than a length before their line, and with `hvs_wait_inside` those of a movement held
        inside the junction that can still stop where they are held."""
        if self._hv_wait is None:
            return np.asarray(is_hv, bool) & ~at_front
        wait = self._hv_wait[movement]
        held_inside = (wait > 0) & (dist_to_stop + wait > speed ** 2 /
                                    (2 * self.cfg.commit_decel))
        return np.asarray(is_hv, bool) & (~at_front | held_inside)


@dataclass(frozen=True)
class _GiveWay:
    """Who gives way to whom whatever the order: the CAVs that can still stop (`cavs`, per
    vehicle) to the HVs (`hvs`) whose movements they yield to (`yields`, the net's (M, M)),
    and to the HVs of `front` of every other movement."""

    yields: np.ndarray
    hvs: np.ndarray
    cavs: np.ndarray
    gap: int
    """[slots] an HV's requests are widened by this many slots on each side"""
    horizon: int
    front: np.ndarray | None = None
    """(N,) HVs that every CAV of another movement that can still stop gives way to, whatever
    the right of way"""

    def clashes(self, cell: np.ndarray, vehicle: np.ndarray, movement: np.ndarray,
                n_cells: int, hv_intervals: list[_Intervals]) -> tuple[np.ndarray, np.ndarray]:
        """Per (cell, vehicle) request: the CAV's that an HV it gives way to also asks for,
        and the HV's that such a CAV asks for. `hv_intervals`: the HVs' requests as intervals
        (their own, and any they make of the CAVs only), widened here by the gap."""
        m = movement[vehicle]
        hv, cav = self.hvs[vehicle], self.cavs[vehicle]
        n_movements = self.yields.shape[0]
        # column n_movements + k stands for the HVs of `front` on movement k, to which every
        # other movement yields (one behind it on its own movement waits for it anyway)
        yields = np.column_stack([self.yields, ~np.eye(n_movements, dtype=bool)])
        column = movement if self.front is None else \
            np.where(self.front, n_movements + movement, movement)
        asked = np.zeros((n_cells, 2 * n_movements), dtype=bool)  # (cell, column)
        for point, start, end, who in hv_intervals:
            # a slot is asked for when one within `gap` slots of it is: each interval, as it
            # lies within the horizon, widened by the gap on both sides
            wide_cell, wide_who = _expand(point, np.maximum(start - self.gap, 0),
                                          np.minimum(end + self.gap, self.horizon - 1), who,
                                          self.horizon)
            asked[wide_cell, column[wide_who]] = True
        cav_gives = np.zeros(len(cell), dtype=bool)
        cav_gives[cav] = (asked[cell[cav]] & yields[m[cav]]).any(axis=1)
        giving = np.zeros((n_cells, n_movements), dtype=bool)
        giving[cell[cav_gives], m[cav_gives]] = True
        hv_given = np.zeros(len(cell), dtype=bool)
        hv_given[hv] = (giving[cell[hv]] & yields[:, column[vehicle[hv]]].T).any(axis=1)
        return cav_gives, hv_given


@dataclass(frozen=True)
class _GoNow:
    """The profile of a go-now claim: from the earliest arrival (`accel` up to `top`) to the
    exit going at `go_accel` up to the turn's speed limit (`turn_top`, per movement)."""

    accel: float
    top: float
    go_accel: float
    turn_top: np.ndarray


def _committed_key(key: np.ndarray, committed: np.ndarray, lane: np.ndarray,
                   dist_to_stop: np.ndarray) -> np.ndarray:
    """The committed order's sort key: `key` (`order_by`'s), less `_ENTERED_FIRST` for the
    vehicles that can no longer stop, and then, lane by lane before the line, never less than
    the key of a vehicle ahead."""
    key = np.where(committed, key - _ENTERED_FIRST, key)
    before = np.flatnonzero(dist_to_stop > 0)
    if len(before):
        queue = before[np.lexsort((dist_to_stop[before], lane[before]))]  # lane, then front
        offset = lane[queue] * (4 * _ENTERED_FIRST)  # keys lie within +-2 _ENTERED_FIRST
        key[queue] = np.maximum.accumulate(key[queue] + offset) - offset
    return key


def _lane_floor(arrive: np.ndarray, vehicle: np.ndarray, lane: np.ndarray,
                dist_to_stop: np.ndarray) -> np.ndarray:
    """[s] Per vehicle, the latest of the arrivals at their first conflict point of the
    vehicles ahead of it on its entrance lane (`lane`, per vehicle) that have not reached
    theirs (-inf where none): it cannot reach its own points before they have gone.
    `arrive`: per (vehicle, point) entry of `vehicle`, the arrivals."""
    n = len(lane)
    first = np.full(n, np.inf)
    np.minimum.at(first, vehicle, arrive)
    first = np.where(np.isfinite(first) & (first > 0), first, -np.inf)  # none, or reached
    order = np.lexsort((dist_to_stop, lane))  # lane by lane, the front first
    a, la = first[order], lane[order]
    out = np.full(n, -np.inf)
    if n > 1:
        # the running maximum within each lane's run, of the vehicles ahead only
        run = np.cumsum(np.r_[True, la[1:] != la[:-1]]) - 1
        top = float(np.max(np.abs(a[np.isfinite(a)]), initial=0.0)) + 1.0
        lifted = np.where(np.isfinite(a), a, -top) + run * (4 * top)
        ahead = np.r_[-np.inf, np.maximum.accumulate(lifted)[:-1]] - run * (4 * top)
        same = np.r_[False, la[1:] == la[:-1]]
        out[order] = np.where(same & (ahead > -top), ahead, -np.inf)
    return out


def _behind_waiting(lane: np.ndarray, dist_to_stop: np.ndarray,
                    waiting_until: np.ndarray) -> np.ndarray:
    """Per vehicle, whether the next vehicle ahead of it from its entrance lane (`lane`) has
    not yet passed `waiting_until` (its distance to the stop line while its rear is still
    short of where it may wait)."""
    order = np.lexsort((dist_to_stop, lane))  # lane by lane, the front first
    out = np.zeros(len(lane), dtype=bool)
    same = lane[order][1:] == lane[order][:-1]
    out[order[1:]] = same & (dist_to_stop[order][:-1] > waiting_until[order][:-1])
    return out


_Intervals = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Requests as (point, first slot, last slot, vehicle), the slots within the horizon."""


def _intervals(arrive: np.ndarray, leave: np.ndarray, d_out: np.ndarray, point: np.ndarray,
               vehicle: np.ndarray, cfg: ReservationConfig) -> _Intervals:
    """The parts within the horizon of the intervals from `arrive` to `leave` [s] on `point`,
    each with its `vehicle`, in slots."""
    horizon = cfg.horizon
    start = np.floor(arrive / cfg.slot_length)
    end = np.floor(leave / cfg.slot_length)
    keep = (d_out > 0) & (end >= 0) & (start <= horizon - 1)
    return (point[keep], np.clip(start[keep], 0, horizon - 1).astype(np.int64),
            np.clip(end[keep], 0, horizon - 1).astype(np.int64), vehicle[keep])


def _expand(point: np.ndarray, start: np.ndarray, end: np.ndarray, vehicle: np.ndarray,
            horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """The (point, slot) cells (point * horizon + slot) of intervals, each with its vehicle."""
    cells = end - start + 1
    interval = np.repeat(np.arange(len(start)), cells)
    slot = start[interval] + np.arange(cells.sum()) - np.repeat(np.cumsum(cells) - cells, cells)
    return point[interval] * horizon + slot, vehicle[interval]


def _behind_leaders(arrive: np.ndarray, vehicle: np.ndarray, flat: np.ndarray,
                    dist_to_stop: np.ndarray) -> np.ndarray:
    """`arrive` (one per (vehicle, point on its path) entry) raised to the arrival of every
    vehicle ahead on the same movement at the same point: a queue reaches a point in its order."""
    if len(arrive) == 0:
        return arrive
    # the entries point by point (`flat` names a movement's point), front of the queue first
    order = np.lexsort((dist_to_stop[vehicle], flat))
    a = arrive[order]
    top = float(np.max(np.abs(a))) + 1.0  # arrivals are finite: speeds count as >= stopped_speed
    # a running maximum within each point's run of entries: each run lifted above the last
    run = np.cumsum(np.r_[True, flat[order][1:] != flat[order][:-1]]) - 1
    lifted = a + run * (2 * top)
    out = np.empty_like(arrive)
    out[order] = np.maximum.accumulate(lifted) - run * (2 * top)
    return out


def _first_of(cell: np.ndarray, vehicle: np.ndarray, rank: np.ndarray,
              movement: np.ndarray, n_cells: int, n: int, counted: np.ndarray,
              gives: np.ndarray, counts: np.ndarray, giver_counts: np.ndarray) -> np.ndarray:
    """Per (cell, vehicle) request, the first rank among the `counted` requests on its cell
    that count against it: of a movement that `counts[asker's movement]` holds, or for the
    requests of `gives`, `giver_counts[asker's movement]` (both (M, M), asker by holder)."""
    n_movements = counts.shape[0]
    mine = movement[vehicle]
    out = np.full(len(cell), n, dtype=np.int64)
    for which, by in ((counted & ~gives, counts), (counted & gives, giver_counts)):
        if not which.any():
            continue
        if by.all():  # every movement counts: one first rank per cell
            first = np.full(n_cells, n, dtype=np.int64)
            np.minimum.at(first, cell[which], rank[which])
            out = np.minimum(out, first[cell])
            continue
        first = np.full((n_cells, n_movements), n, dtype=np.int64)  # per (cell, holder's)
        np.minimum.at(first, (cell[which], mine[which]), rank[which])
        out = np.minimum(out, np.where(by[mine], first[cell], n).min(axis=1))
    return out


def _last_of(cell: np.ndarray, vehicle: np.ndarray, rank: np.ndarray, movement: np.ndarray,
             n_cells: int, counted: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per (cell, vehicle) request, the last rank among the `counted` requests on its cell of
    a movement whose requests it counts against (`counts`, (M, M), asker by holder: a request
    of movement b is asked against one of a where counts[b, a])."""
    mine = movement[vehicle]
    last = np.full((n_cells, counts.shape[0]), -1, dtype=np.int64)
    np.maximum.at(last, (cell[counted], mine[counted]), rank[counted])
    return np.where(counts.T[mine], last[cell], -1).max(axis=1)


def earliest_arrival(d: np.ndarray, v: np.ndarray, accel: float,
                     max_speed: float | np.ndarray) -> np.ndarray:
    """[s] The earliest time a vehicle at speed `v` can cover `d` metres, accelerating at
    `accel` up to `max_speed` (0 where d <= 0)."""
    d, v = np.maximum(d, 0.0), np.minimum(v, max_speed)
    t_top = (max_speed - v) / accel
    d_top = v * t_top + accel * t_top ** 2 / 2
    rising = (np.sqrt(v ** 2 + 2 * accel * d) - v) / accel
    return np.where(d <= d_top, rising, t_top + (d - d_top) / max_speed)


_ENTERED_FIRST = 1e6
"""Taken off the order key of a vehicle inside the junction: more metres than any path is long,
and more seconds than any arrival takes (`order_by` time)."""


def _build(paths: _PathConflictPoints, cfg: ReservationConfig, movement: np.ndarray,
           dist_to_stop: np.ndarray, speed: np.ndarray, length: float | np.ndarray,
           assigned_before: np.ndarray | None, key: np.ndarray, at_front: np.ndarray,
           reach: tuple[float, float] | None = None,
           yielding: np.ndarray | None = None, go_now: np.ndarray | None = None,
           go: _GoNow | None = None, give_way: _GiveWay | None = None,
           turn_top: np.ndarray | None = None,
           standing: tuple[np.ndarray, np.ndarray] | None = None,
           gives_way: tuple[np.ndarray, np.ndarray] | None = None,
           waits: tuple[np.ndarray, np.ndarray] | None = None,
           lane: np.ndarray | None = None) -> ReservationTable:
    """`key` (N,): the sort key of the assignment order (`order_by`'s, and the committed
    order's groups and lanes); `at_front` (N,): the vehicles within a length of their line or
    past it; `yielding` (N,): vehicles booked at the paper's d/v whatever
    `reach` says; `go_now` (N,): vehicles booked by `go`'s profile; `give_way`: the CAVs that
    clash with the HVs they give way to whatever the order (`hv_right_of_way`, `front_hvs`);
    `turn_top` (M,):
    the turns' speed limits, which the paper's exits then use in place of a higher speed;
    `standing`: (N,) the vehicles that hold the points their bodies stand on, and (N,) those
    that still clash with them there whatever the order (the ones that can still stop);
    `gives_way`: (N,) the HVs more than a length before their line, whose requests at the
    points they can still stop before (at `commit_decel`) hold nothing against a vehicle whose
    movement they yield to, and the net's (M, M) right of way (`hvs_give_way`); `waits`: (N,)
    the CAVs that hold the points before their movement's wait line, (M,) [m] past the stop
    line, to the horizon's end (`wait_inside`), and with it `clash_at` is computed; `lane`:
    (N,) each vehicle's entrance lane, whose vehicles it reaches its points behind
    (`lane_queues`)."""
    n, horizon = len(movement), cfg.horizon
    length = np.broadcast_to(np.asarray(length, dtype=float), (n,))
    rank = np.empty(n, dtype=np.int64)
    if cfg.order == "entered":  # inside the junction first: past the line, dist_to_stop <= 0
        key = np.where(dist_to_stop <= 0, key - _ENTERED_FIRST, key)
    rank[np.argsort(key, kind="stable")] = np.arange(n)

    # one interval per (vehicle, conflict point on its path)
    vehicle, flat = paths.of_vehicles(movement)
    point = paths.point[flat]
    # front to where the point's stretch begins, and to where the rear leaves it [m]
    d_in = dist_to_stop[vehicle] + paths.enter[flat]
    d_out = dist_to_stop[vehicle] + paths.leave[flat] + length[vehicle]
    v = np.maximum(speed[vehicle], cfg.stopped_speed)
    arrive = d_in / v if reach is None else earliest_arrival(d_in, speed[vehicle], *reach)
    if yielding is not None:
        arrive = np.where(yielding[vehicle], d_in / v, arrive)
    leave = d_out / (v if turn_top is None else np.minimum(v, turn_top[movement[vehicle]]))
    if go_now is not None:
        going, v_now = go_now[vehicle], speed[vehicle]
        arrive = np.where(going, earliest_arrival(d_in, v_now, go.accel, go.top), arrive)
        leave = np.where(going, earliest_arrival(d_out, v_now, go.go_accel,
                                                 go.turn_top[movement[vehicle]]), leave)
    if waits is not None:  # it may stand on them while it waits
        waiting, wait_line = waits
        leave = np.where(waiting[vehicle] & (paths.enter[flat] < wait_line[movement[vehicle]]),
                         horizon * cfg.slot_length, leave)
    if cfg.queues:
        arrive = _behind_leaders(arrive, vehicle, flat, dist_to_stop)
    if lane is not None:
        arrive = np.maximum(arrive, _lane_floor(arrive, vehicle, lane, dist_to_stop)[vehicle])
    if cfg.queues or lane is not None:
        leave = np.maximum(leave, arrive)
    requests = _intervals(arrive, leave, d_out, point, vehicle, cfg)
    cell, cell_vehicle = _expand(*requests, horizon)
    n_cells = paths.n_points * horizon

    def per_cell(values: np.ndarray) -> np.ndarray:
        """A per-entry (vehicle, point) array as one value per (cell, vehicle) request."""
        return _expand(*requests[:3], _intervals(arrive, leave, d_out, point, values, cfg)[3],
                       horizon)[1]

    cell_rank = rank[cell_vehicle]
    barred = None
    if standing is not None:
        stands, may_stop = standing
        # its body on the point's stretch now: front past where it begins, rear not past its
        # end; it bars the point for the whole horizon, whatever its own claim says (a CAV's
        # claim for going now ends early)
        on = stands[vehicle] & (d_in <= 0) & (d_out > 0)
        occupant = np.full(paths.n_points, -1, dtype=np.int64)
        occupant[point[on]] = vehicle[on]
        at_point = occupant[cell // horizon]
        barred = (at_point >= 0) & (at_point != cell_vehicle) & may_stop[cell_vehicle]
    cav_gives = hv_given = counts_in = None
    if give_way is not None:
        # an HV standing at the front of its lane (within a length of its line, or past it)
        # may start whenever SUMO sees its gap, and does not wait for a CAV it has the right
        # of way over: to those CAVs it asks from its earliest arrival
        by_hv = give_way.hvs[requests[3]]
        hv_requests = [tuple(x[by_hv] for x in requests)]
        if yielding is not None and reach is not None:
            late = (yielding & at_front)[vehicle]
            hv_requests.append(_intervals(earliest_arrival(d_in[late], speed[vehicle[late]],
                                                           *reach),
                                          leave[late], d_out[late], point[late], vehicle[late],
                                          cfg))
        # a CAV that gives way to an HV waits for it: its requests hold nobody back
        cav_gives, hv_given = give_way.clashes(cell, cell_vehicle, movement, n_cells,
                                               hv_requests)
        giving = np.bincount(cell_vehicle, weights=cav_gives, minlength=n) > 0
        counts_in = ~giving[cell_vehicle]
    first = np.full(n_cells, n, dtype=np.int64)
    last = np.full(n_cells, -1, dtype=np.int64)
    held = slice(None) if counts_in is None else counts_in
    np.minimum.at(first, cell[held], cell_rank[held])
    np.maximum.at(last, cell[held], cell_rank[held])
    # clash: someone assigned earlier holds one of my cells; clashed: someone assigned later
    # asks for one of them (Algorithm 1 writes every request into M, clashing or not)
    before_me, after_me = first[cell], last[cell]
    if gives_way is not None or cfg.follow_own:
        counted = np.zeros(len(cell), dtype=bool)
        counted[held] = True
        n_movements = paths.count.shape[0]
        gives = np.zeros(len(cell), dtype=bool)
        # which movements' requests count against each asker's, per (asker, holder) movement
        counts_against = np.ones((n_movements, n_movements), dtype=bool)
        if cfg.follow_own:
            counts_against &= ~np.eye(n_movements, dtype=bool)
            after_me = _last_of(cell, cell_vehicle, cell_rank, movement, n_cells, counted,
                                counts_against)
        giver_counts = counts_against
        if gives_way is not None:
            # SUMO slows such an HV for its foe as it comes: one still more than a length
            # before its line, short of a point it can still stop before, waits there. At the
            # front of its lane it may take a gap SUMO sees and the table does not: it counts
            # as it ranks
            coming, yields = gives_way
            can_stop = coming[vehicle] & (d_in > speed[vehicle] ** 2 / (2 * cfg.commit_decel))
            gives = per_cell(can_stop)
            giver_counts = counts_against & ~yields.T  # (asker, giver): not where it yields
        before_me = _first_of(cell, cell_vehicle, cell_rank, movement, n_cells, n, counted,
                              gives, counts_against, giver_counts)
    ahead, behind = before_me < cell_rank, after_me > cell_rank
    if give_way is not None:  # one that gives way holds nothing, so none is clashed by it
        ahead, behind = ahead | cav_gives, (behind & counts_in) | hv_given
    if barred is not None:  # kept out by a standing vehicle, which they then clash
        stood_on = np.zeros(paths.n_points, dtype=bool)
        stood_on[cell[barred] // horizon] = True
        ahead = ahead | barred
        behind = behind | (stood_on[cell // horizon] & (at_point == cell_vehicle))
    clash = np.bincount(cell_vehicle, weights=ahead, minlength=n) > 0
    clashed = np.bincount(cell_vehicle, weights=behind, minlength=n) > 0
    clash_at = np.full(n, np.inf)
    if waits is not None:
        to_point = per_cell(d_in)
        at = ahead & (to_point > 0)
        np.minimum.at(clash_at, cell_vehicle[at], to_point[at])

    by_rank = np.empty(n + 1, dtype=np.int64)
    by_rank[rank] = np.arange(n)
    by_rank[n] = -1
    holder = by_rank[first].reshape(paths.n_points, horizon)
    before = np.zeros(n, dtype=bool) if assigned_before is None else assigned_before
    status = np.where(~clash, ASSIGNED, np.where(before, HOLD, UNASSIGNED))
    return ReservationTable(holder >= 0, holder, rank, clash, clashed, status, clash_at)
