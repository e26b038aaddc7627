"""Per-vehicle records, updated from each snapshot with array operations only.

The measurement window of the paper's t_cross and F starts when the vehicle's front crosses
the line `window_start` metres before the stop line and ends when its front leaves the
junction (reaches the exit lane). Crossing times are interpolated inside the step: SUMO's
Euler update moves a vehicle linearly in time within a step.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass

import numpy as np

from harl_aim.scenario.config import CONTROL_ZONE_M, WINDOW_START_M
from harl_aim.sim.snapshot import Collision, Snapshot

HISTORY_S = 3.0
"""Speed history kept of every vehicle, reported for the two vehicles of a collision [s]."""


@dataclass(frozen=True)
class Impact:
    """The two vehicles of a collision (collider, victim) at the last step before it."""

    xy: np.ndarray
    """(2, 2) front positions [m]."""
    speed: np.ndarray
    """(2,) [m/s]."""
    accel: np.ndarray
    """(2,) over that last step [m/s^2]."""
    speed_history: np.ndarray
    """(2, steps) speeds over the last HISTORY_S, oldest first; NaN before insertion [m/s]."""
    controller_state: tuple[str, str] = ("", "")
    """What the controller had decided for each (`Controller.describe`)."""


STOPPED_M_S = 0.1
"""A vehicle slower than this [m/s] is waiting."""
DEADLOCK_AFTER_S = 120.0
"""Default stall that makes a deadlock [s]: a whole fixed-time cycle without any vehicle leaving
the junction."""


class Recorder:
    def __init__(self, n_vehicles: int, path_length: np.ndarray, step_length: float,
                 window_start: float = WINDOW_START_M, deadlock_after: float = DEADLOCK_AFTER_S,
                 waiting_zone: float = CONTROL_ZONE_M) -> None:
        self.step_length = step_length
        self.window_start = window_start
        self.deadlock_after, self.waiting_zone = deadlock_after, waiting_zone
        self.path_length = path_length
        self._exit_line = -path_length
        """Per movement: distance to the stop line where its path leaves the junction [m]."""
        nan = np.full(n_vehicles, np.nan)
        self.depart = nan.copy()
        """Actual insertion time [s]."""
        self.t_enter = nan.copy()
        """Front crosses the window's start line [s]."""
        self.t_exit = nan.copy()
        """Front leaves the junction [s]."""
        self.arrive = nan.copy()
        """Trip completed, collided vehicles excluded [s]."""
        self.fuel_window_mg = np.zeros(n_vehicles)
        self.fuel_read_mg = np.zeros(n_vehicles)
        """Fuel over every step in which it was read: the whole trip when the simulation reads
        fuel everywhere [mg]."""
        self.time_loss = nan.copy()
        """SUMO's time loss of the whole trip, from its tripinfo (`set_time_loss`) [s]."""
        self.collided = np.zeros(n_vehicles, dtype=bool)
        self._prev_dist = np.full(n_vehicles, np.nan)
        self.collisions: list[Collision] = []
        self.pending = 0
        """Vehicles waiting for insertion after the last step (the insertion backlog)."""
        self.stalls: list[list[float]] = []
        """[start, end] of each deadlock: `deadlock_after` s or more in which no vehicle left
        the junction while some waited in the control zone; end is NaN while it lasts [s]."""
        self._stall_since: float | None = None
        # each vehicle's speed over the last HISTORY_S, as (index, speed) of every step, and the
        # last snapshot, so that a collision, whose vehicles SUMO removes in its step, is told
        # with their state (references, nothing copied on the per-step path; only these two
        # arrays of each step are held, so the rest of a snapshot is freed after its step)
        self._recent: deque[tuple[np.ndarray, np.ndarray]] = \
            deque(maxlen=max(2, round(HISTORY_S / step_length)))
        self._last: Snapshot | None = None
        self.impacts: list[Impact] = []
        """Per collision event, in the order of `collisions`: both vehicles' last state."""

    def update(self, snap: Snapshot) -> None:
        t, dt = snap.time, self.step_length
        if len(snap.departed):
            self.depart[snap.departed] = t
        k, d = snap.index, snap.dist_to_stop
        # NaN for a vehicle inserted this step: it compares False, so it crosses no line yet
        prev = self._prev_dist[k]
        exit_line = self._exit_line[snap.movement]
        for line, times in ((self.window_start, self.t_enter), (exit_line, self.t_exit)):
            crossed = ((prev > line) & (d <= line)).nonzero()[0]
            if len(crossed):
                at = line if np.isscalar(line) else line[crossed]
                frac = (prev[crossed] - at) / (prev[crossed] - d[crossed])
                times[k[crossed]] = t - dt + frac * dt
        # `crossed` is now of the last line, the junction's exit: who left it this step
        self._watch_stall(t, moving=len(crossed) > 0 or not (
            (snap.speed < STOPPED_M_S) & (d > 0) & (d <= self.waiting_zone)).any())
        read = (~np.isnan(snap.fuel_rate)).nonzero()[0]
        if len(read):
            kr, fuel_step = k[read], snap.fuel_rate[read] * dt
            self.fuel_read_mg[kr] += fuel_step
            # a step counts for the window when the vehicle ends it inside the window
            dr = d[read]
            inside = (dr <= self.window_start) & (dr > exit_line[read]) & \
                ~np.isnan(self.t_enter[kr])
            self.fuel_window_mg[kr[inside]] += fuel_step[inside]
        self._prev_dist[k] = d
        if len(snap.arrived):
            self.arrive[snap.arrived] = t
        self.pending = snap.pending
        for c in snap.collisions:  # before the state below is overwritten with this step's
            self.collisions.append(c)
            self.collided[[c.collider, c.victim]] = True
            self.impacts.append(self._impact(c))
        self._recent.append((snap.index, snap.speed))
        self._last = snap

    def describe_impacts(self, states: list[tuple[str, str]]) -> None:
        """The controller's view of both vehicles of each of the last `len(states)` impacts
        (those of the step just recorded)."""
        first = len(self.impacts) - len(states)
        for i, state in enumerate(states, start=first):
            self.impacts[i] = dataclasses.replace(self.impacts[i], controller_state=state)

    def _impact(self, c: Collision) -> Impact:
        """The state both vehicles had at the step before SUMO reported their collision."""
        pair = [c.collider, c.victim]
        speeds = np.full((2, len(self._recent)), np.nan)  # oldest first
        xy = np.full((2, 2), np.nan)
        for j, (index, speed) in enumerate(self._recent):
            rows = [np.flatnonzero(index == k) for k in pair]
            for i, row in enumerate(rows):
                if len(row):
                    speeds[i, j] = speed[row[0]]
                    if j == len(self._recent) - 1:
                        xy[i] = self._last.xy[row[0]]
        accel = (speeds[:, -1] - speeds[:, -2]) / self.step_length if speeds.shape[1] > 1 \
            else np.full(2, np.nan)
        return Impact(xy, speeds[:, -1].copy(), accel, speeds)

    def _watch_stall(self, t: float, moving: bool) -> None:
        """A stall starts at the first step with vehicles waiting and none leaving, and ends
        at the next step in which one leaves or none waits."""
        if moving:
            if self.stalls and np.isnan(self.stalls[-1][1]):
                self.stalls[-1][1] = t
            self._stall_since = None
        elif self._stall_since is None:
            self._stall_since = t
        elif t - self._stall_since >= self.deadlock_after - 1e-9 and \
                not (self.stalls and self.stalls[-1][0] == self._stall_since):
            self.stalls.append([self._stall_since, float("nan")])

    def set_time_loss(self, time_loss: dict[int, float]) -> None:
        """Whole-trip time loss per vehicle index, as SUMO's tripinfo reports it [s]."""
        if time_loss:
            k = np.fromiter(time_loss, dtype=np.int64, count=len(time_loss))
            self.time_loss[k] = np.fromiter(time_loss.values(), dtype=float, count=len(k))
