"""The rollout driver: feeds a decision process SUMO's snapshots, one decision every
`steps_per_decision` steps, with the vehicles SUMO reported in a collision in between.

`DecisionClock` follows snapshots it is handed (a learned controller inside an evaluation run,
where the evaluation owns SUMO); `Rollout` owns the simulation of one episode (the trainer and
the PettingZoo environment) and uses the same clock, so the three decide at the same times.
The first decision is at the first snapshot at or after `start` (the warm-up without control).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

import numpy as np

from harl_aim.metrics.recorder import Recorder
from harl_aim.rl.process import TIME_EPS_S, Act, DecisionProcess, Outcome
from harl_aim.sim.simulation import Simulation, libsumo_available
from harl_aim.sim.snapshot import Snapshot

if TYPE_CHECKING:
    from harl_aim.scenario.build import Scenario
    from harl_aim.sim.command import Command


class Shield(Protocol):
    """A safety layer between a decision process and SUMO (`harl-shield`'s, control/shield.py):
    it takes each decision's speeds as targets and drives the CAVs, and maybe a signal, at
    every step."""

    signalized: bool
    """It needs the net with a traffic light (the HVs' virtual light)."""

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None: ...

    def drive(self, vehicles: np.ndarray, speeds: np.ndarray) -> None: ...

    def act(self, snap: Snapshot) -> Command: ...


class DecisionClock:
    def __init__(self, process: DecisionProcess, start: float = 0.0) -> None:
        self.process, self.start = process, start
        self._since: int | None = None
        """SUMO steps since the last decision; None before the first."""
        self._collided: set[int] = set()

    def feed(self, snap: Snapshot) -> dict[int, Outcome] | None:
        """Take one SUMO step's snapshot: None while no decision is due, else the outcomes of
        the last decision (empty at the first decision)."""
        if self._since is None:
            if snap.time < self.start - TIME_EPS_S:
                return None
            self.process.begin(snap)
            self._since = 0
            return {}
        for c in snap.collisions:
            self._collided |= {c.collider, c.victim}
        self._since += 1
        if self._since < self.process.steps_per_decision:
            return None
        outcomes = self.process.advance(snap, self._collided)
        self._since, self._collided = 0, set()
        return outcomes


class Rollout:
    """One SUMO episode of a decision process: `reset`, then `step` with each decision's
    target speeds until `done`. A `recorder` sees every SUMO step (the evaluation's metrics,
    measured while training). With a `shield` (`harl-shield`'s safety layer,
    control/shield.py) the decisions' speeds are its targets, and the shield drives the CAVs
    (and the HVs' virtual light) at every SUMO step, as `harl-shield` does in evaluation."""

    def __init__(self, process: DecisionProcess, *, start: float = 0.0,
                 recorder: Recorder | None = None, backend: str | None = None,
                 gui: bool = False, shield: Shield | None = None) -> None:
        """`gui`: run in sumo-gui through TraCI (a display is needed)."""
        self.process, self.start, self.recorder, self.backend = process, start, recorder, backend
        self.gui, self.shield = gui, shield
        self.sim: Simulation | None = None
        self._snap: Snapshot | None = None
        self.seconds = {"sumo": 0.0, "observe": 0.0}
        """Wall time in SUMO steps (with the recorder) and in the decision process (reservation
        table, observations, rewards; the shield's steps, when there is one) [s]."""

    def reset(self) -> None:
        """Start SUMO and run it without control up to the first decision."""
        self.close()
        backend = self.backend or ("libsumo" if libsumo_available() else "traci")
        self.sim = Simulation(self.process.scenario, backend=backend, gui=self.gui,
                              signalized=self.shield is not None and self.shield.signalized)
        self.sim.start()
        if self.shield is not None:
            self.shield.reset(self.process.scenario, self.sim.signal_links)
        self.clock = DecisionClock(self.process, self.start)
        while self._sim_step() is None:
            pass

    def step(self, vehicles: np.ndarray, speeds: np.ndarray) -> dict[int, Outcome]:
        """Drive `vehicles` at `speeds` [m/s] up to the next decision; what the last earned."""
        if self.shield is None:
            self.sim.apply_speeds(vehicles, speeds)
        else:
            self.shield.drive(vehicles, speeds)
            self.sim.apply(self.shield.act(self._snap))
        while (outcomes := self._sim_step()) is None:
            pass
        return outcomes

    @property
    def done(self) -> bool:
        """The episode's end (the process's `end_time`) is reached."""
        return self.process.truncated

    def _sim_step(self) -> dict[int, Outcome] | None:
        started = time.perf_counter()
        snap = self.sim.step()
        if self.recorder is not None:
            self.recorder.update(snap)
        fed = time.perf_counter()
        outcomes = self.clock.feed(snap)
        if outcomes is None and self.shield is not None:  # at a decision: in `step`
            self.sim.apply(self.shield.act(snap))
        self._snap = snap
        self.seconds["sumo"] += fed - started
        self.seconds["observe"] += time.perf_counter() - fed
        return outcomes

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            time_loss = self.sim.trip_time_loss()
            if self.recorder is not None:
                self.recorder.set_time_loss(time_loss)
            self.sim = None


def run_episode(rollout: Rollout, act: Act,
                on_outcomes: Callable[[dict[int, Outcome]], None] | None = None) -> None:
    """One whole episode: every decision asks `act`, every outcome goes to `on_outcomes`."""
    rollout.reset()
    try:
        while not rollout.done:
            outcomes = rollout.step(*rollout.process.decide(act))
            if on_outcomes is not None:
                on_outcomes(outcomes)
    finally:
        rollout.close()
