"""The reservation core against random request streams, without SUMO's driver models: CAVs
arrive on random movements at random speeds, follow their leaders, and some of them brake hard
on the approach for no reason the manager knows (a pedestrian, a pothole). A small kinematic
world moves them by the controller's commands. At every step no two bookings of different
movements in the manager's schedule overlap in a zone, nor any two at an exit lane's headway
point; over the whole run no two vehicles' bodies are in one zone at once and every CAV stays
inside the intervals it held when it crossed the line: a CAV whose slot became unreachable gave
it up and stopped instead of entering on it."""

from __future__ import annotations

import dataclasses
from itertools import pairwise

import numpy as np
import pytest

from harl_aim.control import make_controller
from harl_aim.control.aim import KEEP_TOLERANCE_S
from harl_aim.scenario.demand import Demand
from harl_aim.sim.snapshot import Snapshot

pytestmark = pytest.mark.sumo  # the default junction is built with netconvert

DT = 0.1
SPAWN_M = 110.0
"""Vehicles appear this far before their stop line [m]."""
MIN_GAP_M = 2.0
ROUNDING_S = 0.11
"""Allowance for the step-wise world against the manager's continuous trajectories [s]."""


class World:
    """CAVs on the default junction's paths: position = front's distance past the stop line."""

    def __init__(self, scenario, rng: np.random.Generator, n: int, horizon: float) -> None:
        net = scenario.net
        self.rng, self.n = rng, n
        self.movement = rng.integers(0, len(net.movements), n)
        self.depart = np.sort(rng.uniform(0.0, horizon, n))
        self.speed0 = rng.uniform(5.0, scenario.vehicles.max_speed, n)
        self.lane = np.array([m.from_lane for m in net.movements])[self.movement]
        self.length, self.vehicles = scenario.vehicles.length, scenario.vehicles
        self.path_length = net.path_lengths
        self.pos = np.full(n, np.nan)
        self.speed = np.zeros(n)
        self.brake_until = np.full(n, -np.inf)
        self.spawned = np.zeros(n, dtype=bool)

    def alive(self) -> np.ndarray:
        return np.flatnonzero(~np.isnan(self.pos))

    def snapshot(self, t: float) -> Snapshot:
        k = self.alive()
        z = np.zeros(len(k))
        return Snapshot(t, k, np.zeros(len(k), bool), self.movement[k], np.zeros((len(k), 2)),
                        self.speed[k].copy(), z, np.zeros(len(k), np.int64), -self.pos[k], z,
                        np.zeros(0, np.int64), np.zeros(0, np.int64), (), 0)

    def spawn(self, t: float) -> None:
        for k in np.flatnonzero(~self.spawned & (self.depart <= t)).tolist():
            same = self.alive()[self.lane[self.alive()] == self.lane[k]]
            tail = self.pos[same].min() if len(same) else np.inf
            if tail - self.length - MIN_GAP_M - 20.0 < -SPAWN_M:
                continue  # its lane is full at the spawn point: try again next step
            self.spawned[k] = True
            self.pos[k], self.speed[k] = -SPAWN_M, min(self.speed0[k], self.speed[same].min()
                                                         if len(same) else np.inf)

    def move(self, t: float, vehicles: np.ndarray, speeds: np.ndarray) -> None:
        veh = self.vehicles
        wanted = np.minimum(self.speed + veh.accel * DT, veh.max_speed)  # released: speed up
        wanted[vehicles] = speeds
        k = self.alive()
        # a random few brake hard on the approach, far enough out to still be asked to stop
        start = k[(self.pos[k] < -40.0) & (self.rng.random(len(k)) < 0.005)]
        self.brake_until[start] = t + self.rng.uniform(1.0, 4.0, len(start))
        braking = k[self.brake_until[k] > t]
        wanted[braking] = 0.0
        v = np.clip(wanted[k], np.maximum(self.speed[k] - veh.decel * DT, 0.0),
                    self.speed[k] + veh.accel * DT)
        # car following in each lane before the line and on each path after it
        for j in np.argsort(-self.pos[k]).tolist():
            i = k[j]
            same_lane = self.lane[k] == self.lane[i]
            ahead = k[(self.pos[k] > self.pos[i]) & np.where(
                self.pos[k] <= 0, same_lane, self.movement[k] == self.movement[i])]
            if len(ahead):
                leader = ahead[np.argmin(self.pos[ahead])]
                gap = self.pos[leader] + self.speed[leader] * DT - self.length - MIN_GAP_M \
                    - self.pos[i]
                v[j] = min(v[j], max(gap / DT, 0.0))
            self.speed[i] = v[j]
        self.pos[k] += self.speed[k] * DT
        gone = k[self.pos[k] > self.path_length[self.movement[k]] + 60.0]
        self.pos[gone] = np.nan


def test_bookings_never_overlap_and_cavs_keep_the_slots_they_enter_on(default_scenario):
    cancelled = [_stream(default_scenario, seed) for seed in range(6)]
    assert sum(cancelled) > 0, "no booking was ever cancelled: the brakes did not bite"


def _stream(default_scenario, seed: int) -> int:
    """Run one random stream, check every property, return how many bookings were cancelled."""
    rng = np.random.default_rng(seed)
    n, horizon = 180, 120.0
    world = World(default_scenario, rng, n, horizon)
    demand = Demand(world.depart, world.movement, np.zeros(n, bool))
    scenario = dataclasses.replace(default_scenario, demand=demand)
    ctrl = make_controller("reservation")
    ctrl.reset(scenario, np.array([m.index for m in scenario.net_signalized.movements]))
    length = scenario.vehicles.length
    zones = ctrl.zones
    # where each movement's body is in each zone: front between enter and leave + length
    spans = []
    for m in range(len(scenario.net.movements)):
        idx, enter, leave = zones.of_movement(m)
        spans.append((idx, enter, leave + length))
    in_zone_since = {}  # (vehicle, zone) -> entry time
    occupancy = []  # (zone, vehicle, movement, t_in, t_out)
    entry_booking = {}
    t = 0.0
    for _ in range(int((horizon + 60.0) / DT)):
        world.spawn(t)
        snap = world.snapshot(t)
        command = ctrl.act(snap)
        # (1) the schedule the manager acts on is free of overlaps: in a zone between its two
        # movements' slots, at a headway point between any two bookings
        slots = ctrl.schedule.intervals
        for z in range(zones.count):
            for a0, a1, _ in slots[2 * z]:
                for b0, b1, _ in slots[2 * z + 1]:
                    assert a1 <= b0 + 1e-9 or b1 <= a0 + 1e-9, (seed, t, z)
        for z, slot in enumerate(slots[2 * zones.count:]):
            bounds = sorted((a, b) for a, b, _ in slot)
            assert all(b0 >= a1 - 1e-9 for (_, a1), (b0, _) in pairwise(bounds)), \
                (seed, t, "headway point", z)
        # (2) a CAV crosses the line only on a booking it still keeps
        for row, k in enumerate(snap.index.tolist()):
            d = snap.dist_to_stop[row]
            if d <= 0 and k not in entry_booking:
                assert k in ctrl.bookings, f"seed {seed}: vehicle {k} entered unbooked at {t}"
                b = ctrl.bookings[k]
                entry_booking[k] = (b.start.copy(), b.end.copy())
        world.move(t, command.vehicles, command.speeds)
        t = round(t + DT, 6)
        for k in world.alive().tolist():
            idx, enter, leave = spans[world.movement[k]]
            inside = (world.pos[k] > enter) & (world.pos[k] < leave)
            for z, now_in in zip(idx.tolist(), inside.tolist()):
                if now_in and (k, z) not in in_zone_since:
                    in_zone_since[k, z] = t
                elif not now_in and (k, z) in in_zone_since:
                    occupancy.append((z, k, world.movement[k], in_zone_since.pop((k, z)), t))
    assert ctrl.overlaps == 0
    assert len(entry_booking) > 40, "too few vehicles crossed to test anything"
    occ = np.array([(z, k, m, a, b) for z, k, m, a, b in occupancy])
    for z in np.unique(occ[:, 0]).astype(int):
        rows = occ[occ[:, 0] == z]
        rows = rows[np.argsort(rows[:, 3])]
        for a, b in pairwise(rows):
            if a[2] != b[2]:  # same movement: car following keeps them apart
                assert b[3] >= a[4] - 1e-9, f"seed {seed}: zone {z} shared by {a} and {b}"
    # each CAV's time in each zone lies within the interval it held when it crossed the line
    for z, k, _, t_in, t_out in occupancy:
        start, end = entry_booking[int(k)]
        idx = spans[world.movement[int(k)]][0]
        j = int(np.flatnonzero(idx == z)[0])
        assert t_in >= start[j] - KEEP_TOLERANCE_S - ROUNDING_S, (seed, k, z)
        assert t_out <= end[j] + KEEP_TOLERANCE_S + ROUNDING_S, (seed, k, z)
    return int(ctrl.cancelled.sum())
