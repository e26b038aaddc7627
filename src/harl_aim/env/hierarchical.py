"""The interface the hierarchical trainer uses: at every lower decision (0.5 s) the batches of
CAVs each of HARL's four agents decides for, their observations, and, after the step, what
each agent's decisions earned.

An upper agent (1 in the area, 3 in the junction) decides for a CAV when the CAV enters its
zone and every N = 4 lower steps after; its action is held in between, and its reward is the
sum of the step rewards over those N steps (the paper's r_t), delivered when the period ends,
the CAV leaves the zone (done) or the episode ends (truncated). A lower agent (2, 4) decides
every step for every CAV in its zone and sees the upper agent's current action.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from harl_aim.env.state import decision_state
from harl_aim.metrics.recorder import Recorder
from harl_aim.reservation import HOLD, ReservationBuilder
from harl_aim.rl.hierarchy import AGENTS, AREA, JUNCTION, LOWER_DT, N_RATIO, compose_action
from harl_aim.rl.observations import ObservationBuilder
from harl_aim.rl.rewards import lower_reward, upper_step_reward
from harl_aim.scenario.build import Scenario
from harl_aim.sim.simulation import Simulation, libsumo_available
from harl_aim.sim.snapshot import Snapshot

UPPER_OF_ZONE = {AREA: 1, JUNCTION: 3}
LOWER_OF_ZONE = {AREA: 2, JUNCTION: 4}


@dataclass(frozen=True)
class RoleBatch:
    """The CAVs one agent decides for now, and their states (one forward pass for all)."""

    agent: int
    vehicles: np.ndarray
    obs: np.ndarray
    """(B, dim) float32, the paper's s_agent flattened."""


@dataclass(frozen=True)
class Outcome:
    """Rewards of one agent's decisions whose feedback period ended in the last step."""

    agent: int
    vehicles: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    """The agent's task for that CAV ended: it left the agent's zone or collided."""
    truncated: bool
    """The episode ended (not a termination: the value of the next state still counts)."""
    collided: np.ndarray
    """SUMO's collision signal for that CAV, kept apart from the table-based rewards."""


class HierarchicalCore:
    def __init__(self, scenario: Scenario, end_time: float, control_zone: float = 150.0,
                 backend: str | None = None) -> None:
        self.scenario, self.end_time, self.control_zone = scenario, end_time, control_zone
        self.backend = backend
        self.obs_builder = ObservationBuilder(scenario)
        self.table_builder = ReservationBuilder(scenario.conflicts)
        self.sim: Simulation | None = None
        self.recorder: Recorder | None = None
        self._steps_per_decision = round(LOWER_DT / scenario.step_length)
        self.seconds = {"sumo": 0.0, "observe": 0.0}
        """Wall time in SUMO steps (with the recorder) and in building decisions (reservation
        table and observations) [s]."""

    def reset(self, warmup: float = 0.0, recorder: Recorder | None = None) -> None:
        """Start SUMO, run `warmup` seconds without control, and build the first decision.
        A `recorder` sees every SUMO step (the metrics of evaluation, measured while
        training)."""
        self.close()
        backend = self.backend or ("libsumo" if libsumo_available() else "traci")
        self.sim = Simulation(self.scenario, backend=backend)
        self.sim.start()
        self.recorder = recorder
        snap = self._sim_step()
        for _ in range(round(warmup / self.scenario.step_length)):
            snap = self._sim_step()
        self.begin(snap)

    def begin(self, snap: Snapshot) -> None:
        """Forget every decision and build the first one from `snap` (also used by the
        learned controllers, which see SUMO through `Controller.act`)."""
        n = len(self.scenario.demand)
        self._assigned = np.zeros(n, dtype=bool)
        self.upper_zone = np.full(n, -1)
        """Zone of the CAV's current upper decision (-1: none yet)."""
        self.upper_action = np.zeros(n)
        self.upper_steps = np.zeros(n, dtype=np.int64)
        self.upper_reward = np.zeros(n)
        self._snap = snap
        self._refresh()

    def _sim_step(self) -> Snapshot:
        started = time.perf_counter()
        snap = self.sim.step()
        if self.recorder is not None:
            self.recorder.update(snap)
        self.seconds["sumo"] += time.perf_counter() - started
        return snap

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            time_loss = self.sim.trip_time_loss()
            if self.recorder is not None:
                self.recorder.set_time_loss(time_loss)
            self.sim = None

    @property
    def time(self) -> float:
        return self._snap.time

    # -- what to decide now -------------------------------------------------------------------
    def _refresh(self) -> None:
        started = time.perf_counter()
        self._build_decision()
        self.seconds["observe"] += time.perf_counter() - started

    def _build_decision(self) -> None:
        snap = self._snap
        state = decision_state(snap, self.scenario, self.table_builder, self.obs_builder,
                               self._assigned, self.control_zone)
        self.table, self.zone, self.rows, self.obs = state.table, state.zone, state.rows, \
            state.obs
        k = snap.index[self.rows]
        self.due = (self.upper_zone[k] != self.zone[self.rows]) | (self.upper_steps[k] >= N_RATIO)

    def upper_batches(self) -> dict[int, RoleBatch]:
        """Agents 1 and 3: the CAVs whose upper decision is due now."""
        out = {}
        for zone, agent in UPPER_OF_ZONE.items():
            pick = self.due & (self.zone[self.rows] == zone)
            out[agent] = RoleBatch(agent, self._snap.index[self.rows[pick]],
                                   self.obs.subset(pick).flat(agent).astype(np.float32))
        return out

    def lower_batches(self, upper_actions: dict[int, np.ndarray]) -> dict[int, RoleBatch]:
        """Record the upper decisions just taken (one action per vehicle of each upper batch,
        in its order) and return agents 2 and 4's batches, which see those actions."""
        for agent, batch in self.upper_batches().items():
            a = np.asarray(upper_actions.get(agent, np.zeros(0)), dtype=float).reshape(-1)
            if len(a) != len(batch.vehicles):
                raise ValueError(f"agent {agent} needs {len(batch.vehicles)} actions "
                                 f"(got {len(a)})")
            spec = AGENTS[agent]
            k = batch.vehicles
            self.upper_action[k] = np.clip(a, spec.low, spec.high)
            self.upper_zone[k] = spec.zone
            self.upper_steps[k] = 0
            self.upper_reward[k] = 0.0
        self.due[:] = False
        out = {}
        for zone, agent in LOWER_OF_ZONE.items():
            pick = self.zone[self.rows] == zone
            k = self._snap.index[self.rows[pick]]
            out[agent] = RoleBatch(agent, k, self.obs.subset(pick)
                                   .flat(agent, self.upper_action[k]).astype(np.float32))
        return out

    # -- acting -------------------------------------------------------------------------------
    def step(self, lower_actions: dict[int, np.ndarray]) -> dict[int, Outcome]:
        """Apply the composed speed changes, advance one lower step, and return what the
        decisions whose feedback period ended have earned."""
        vehicles, speeds = self.speeds(lower_actions)
        self.sim.apply_speeds(vehicles, speeds)
        collided: set[int] = set()
        for _ in range(self._steps_per_decision):
            snap = self._sim_step()
            for c in snap.collisions:
                collided |= {c.collider, c.victim}
        return self.advance(snap, collided)

    def speeds(self, lower_actions: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The target speeds [m/s] of the acting CAVs (vehicle indices, speeds) from the lower
        agents' actions (one per vehicle of each lower batch, in its order)."""
        snap = self._snap
        self._acted: dict[int, np.ndarray] = {}
        vehicles, speeds = [], []
        for zone, agent in LOWER_OF_ZONE.items():
            pick = self.rows[self.zone[self.rows] == zone]
            a_low = np.asarray(lower_actions.get(agent, np.zeros(0)), dtype=float).reshape(-1)
            if len(a_low) != len(pick):
                raise ValueError(f"agent {agent} needs {len(pick)} actions (got {len(a_low)})")
            spec = AGENTS[agent]
            k = snap.index[pick]
            a = compose_action(self.upper_action[k], np.clip(a_low, spec.low, spec.high),
                               snap.speed[pick], self.table.status[pick] == HOLD,
                               v_max=self.scenario.vehicles.max_speed)
            vehicles.append(k)
            speeds.append(snap.speed[pick] + a)
            self._acted[agent] = k
        return np.concatenate(vehicles), np.concatenate(speeds)

    def advance(self, snap: Snapshot, collided: set[int]) -> dict[int, Outcome]:
        """Take `snap`, one lower step after the last decision, as the new decision state;
        `collided` holds the vehicles SUMO reported in a collision in between."""
        self._snap = snap
        self._refresh()
        return self._outcomes(self._acted, collided)

    def _outcomes(self, acted: dict[int, np.ndarray], collided: set[int]) -> dict[int, Outcome]:
        snap = self._snap
        truncated = snap.time >= self.end_time - 1e-9
        n = len(self.scenario.demand)
        zone_now = np.full(n, -1)
        zone_now[snap.index] = self.zone
        clash, clashed = np.zeros(n, bool), np.zeros(n, bool)
        clash[snap.index], clashed[snap.index] = self.table.clash, self.table.clashed
        hit = np.zeros(n, bool)
        hit[list(collided)] = True
        out = {}
        for zone, agent in LOWER_OF_ZONE.items():
            k = acted[agent]
            stays = zone_now[k] == zone
            out[agent] = Outcome(agent, k, lower_reward(stays, clash[k]), ~stays | hit[k],
                                 truncated, hit[k])
        # upper agents: one step reward per CAV with a running decision, summed over the period
        for zone, agent in UPPER_OF_ZONE.items():
            k = np.flatnonzero(self.upper_zone == zone)
            inside = zone_now[k] == zone
            left = ~inside & ~hit[k]
            self.upper_reward[k] += upper_step_reward(inside, left, clashed[k])
            self.upper_steps[k] += 1
            done = ~inside | hit[k]
            ends = done | (self.upper_steps[k] >= N_RATIO) | truncated
            k_end = k[ends]
            out[agent] = Outcome(agent, k_end, self.upper_reward[k_end].copy(), done[ends],
                                 truncated, hit[k_end])
            self.upper_reward[k_end] = 0.0
            self.upper_zone[k[done]] = -1
        # a CAV whose period just ended decides again now
        k = snap.index[self.rows]
        self.due = (self.upper_zone[k] != self.zone[self.rows]) | (self.upper_steps[k] >= N_RATIO)
        return out
