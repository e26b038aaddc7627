"""The decision process of the learned methods, as plain code over snapshots (no SUMO): who
decides, when, on which observation, and for which reward.

At every decision snapshot (every `steps_per_decision` SUMO steps: 0.5 s, or the policy's
`DecisionConfig.decision_period`) a process builds the expected reservation table, each
vehicle's zone and the observations of the CAVs it drives, then takes their actions level by
level (HARL: the upper agents first, then the lower ones, which see the upper actions) and
composes the target speeds. Given the next decision snapshot and the collisions SUMO reported in
between, it returns what each decision earned.

The rollout driver (rl/rollout.py) feeds a process its snapshots; the trainer, the learned
controllers and the PettingZoo environment all use the same processes and the same driver.
The learned methods are looked up by name in `LEARNED_METHODS`.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from harl_aim.config import check_fields, param
from harl_aim.errors import UsageError
from harl_aim.registry import register
from harl_aim.reservation import (
    ASSIGNED,
    HOLD,
    UNASSIGNED,
    ReservationBuilder,
    ReservationConfig,
)
from harl_aim.rl.hierarchy import (
    AGENTS,
    AREA,
    JUNCTION,
    LOWER_DT,
    N_RATIO,
    OUTSIDE,
    compose_action,
    speed_change_bounds,
    zone_of,
)
from harl_aim.rl.observations import ObservationBuilder, ObservationConfig, Observations
from harl_aim.rl.rewards import REWARD_SCHEMES, RewardScheme
from harl_aim.scenario.build import Scenario
from harl_aim.scenario.config import CONTROL_ZONE_M
from harl_aim.sim.following import LaneFollowing
from harl_aim.sim.snapshot import Snapshot

TIME_EPS_S = 1e-9
"""Tolerance when comparing simulation times [s] (SUMO's clock is a multiple of its step)."""
TABLE_RULES = ("stop", "roll")
ROLL_DECEL = 2.0
"""[m/s^2] The `roll` rule keeps a clashing CAV at a speed from which this braking stops it
`ROLL_MARGIN_M` before its line (below the table's default `commit_decel`, 2.5, so the CAV
still counts as able to stop), or from which `ROLL_BRAKING_SHARE` of its agent's strongest
braking does where that is less (HARL's lower agents brake at most 0.55 m/s per decision:
2.75 m/s^2 at Table 3's 0.2 s, 1.1 at 0.5 s)."""
ROLL_BRAKING_SHARE = 0.8
ROLL_MARGIN_M = 1.0
FOLLOW_GAP_M = 0.5
"""[m] With `follow_lanes`, a CAV can still stop this far behind a vehicle of another movement
from its lane in their shared stretch (the reservation core's gap, control/aim.py)."""
FOLLOW_LATERAL_GAP_M = 0.5
"""[m] Two paths closer than a vehicle's width plus this still share their stretch (the
reservation core's default `lateral_gap`)."""


@dataclass(frozen=True)
class DecisionConfig:
    """Every setting that shapes a learned method's decisions. A policy file carries the one it
    was trained with, and evaluation applies it."""

    control_zone: float = param(CONTROL_ZONE_M, "length of the optimization area before the "
                                "stop line", "m", gt=0)
    observation: ObservationConfig = dataclasses.field(default_factory=ObservationConfig)
    reservation: ReservationConfig = dataclasses.field(default_factory=ReservationConfig)
    hold_rule: int = param(1, "the paper's HOLD rule: a CAV that clashes but was assigned at "
                           "the previous decision keeps its speed (1), or takes its agents' "
                           "action like any other (0)", "", ge=0, le=1)
    decision_period: float = param(LOWER_DT, "time between two lower decisions (Table 1's "
                                   "0.5 s; Table 3's t_action is 0.2 s); the upper agents "
                                   f"decide every {N_RATIO} lower decisions", "s", gt=0, le=2)
    follow_lanes: int = param(0, "a CAV's speed is capped so that it can still stop behind a "
                              "vehicle of another movement from its entrance lane while their "
                              "paths have not parted (1; docs/design.md, 'Following into the "
                              "junction'), or left to SUMO's car following, which loses that "
                              "vehicle past the line (0, the paper)", "", ge=0, le=1)
    line_guard: int = param(0, "a CAV that the table says clashes is held, before its line, to "
                            "the highest speed from which it can still stop there (the roll "
                            "rule's; 1; docs/design.md, 'A guard at the line'), or takes its "
                            "agents' action (0, the paper)", "", ge=0, le=1)

    def __post_init__(self) -> None:
        check_fields(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DecisionConfig:
        """The settings a policy file carries; one it lacks, from before that setting, is at
        the setting's default, the behaviour from before it (the paper's HOLD rule, a decision
        every 0.5 s, following left to SUMO, no guard at the line)."""
        kinds = {f.name: type(f.default) for f in dataclasses.fields(cls)
                 if f.default is not dataclasses.MISSING}  # the ones but the two parts
        return cls(observation=ObservationConfig(**data["observation"]),
                   reservation=ReservationConfig(**data["reservation"]),
                   **{k: kind(data[k]) for k, kind in kinds.items() if k in data})

    def held(self, status: np.ndarray) -> np.ndarray:
        """Which CAVs of a table's `status` keep their speed by the HOLD rule."""
        return (status == HOLD) & bool(self.hold_rule)


def steps_per_decision(step_length: float, period: float = LOWER_DT) -> int:
    """SUMO steps per lower decision; the decision period must be a whole number of steps."""
    steps = round(period / step_length)
    if steps < 1 or abs(steps * step_length - period) > 1e-6:
        raise UsageError(f"the decisions come every {period:g} s, which needs a SUMO step "
                         f"that divides it (got --step-length {step_length:g})")
    return steps


@dataclass(frozen=True)
class RoleBatch:
    """The CAVs one agent decides for now, and their states (one forward pass for all)."""

    agent: int
    vehicles: np.ndarray
    obs: np.ndarray
    """(B, dim) float32, the agent's state vectors."""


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


Act = Callable[[RoleBatch], np.ndarray]
"""A policy as the processes call it: one action per vehicle of a batch, in its order."""


class DecisionProcess(ABC):
    """One learned method's decisions over one scenario. Call `begin` with the first decision
    snapshot, then per decision `decide` (or `batches` and `take` level by level) and
    `advance` with the next decision snapshot."""

    method: ClassVar[str]
    agents: ClassVar[tuple[int, ...]]

    def __init__(self, scenario: Scenario, config: DecisionConfig | None = None,
                 end_time: float = math.inf, rewards: str = "paper") -> None:
        """`rewards`: the reward scheme of rl/rewards.py (`REWARD_SCHEMES`) the outcomes earn;
        it shapes training only, never a decision."""
        self.scenario, self.end_time = scenario, end_time
        self.config = config or DecisionConfig()
        self.rewards = reward_scheme(rewards)
        self.period = self.config.decision_period
        """Time between two lower decisions [s]."""
        self.steps_per_decision = steps_per_decision(scenario.step_length, self.period)
        self._observer = ObservationBuilder(scenario, self.config.observation)
        self._tables = ReservationBuilder(scenario.conflicts, self.config.reservation,
                                          scenario.vehicles, scenario.net)
        vehicles = scenario.vehicles
        self._following = LaneFollowing(scenario.net, vehicles.width + FOLLOW_LATERAL_GAP_M,
                                        vehicles.length, vehicles.decel) \
            if self.config.follow_lanes else None

    # -- the state of one decision --------------------------------------------------------------
    def begin(self, snap: Snapshot) -> None:
        """Forget every earlier decision and build the first one from `snap`."""
        self._assigned = np.zeros(len(self.scenario.demand), dtype=bool)
        """Per vehicle index: assigned in the table at the previous decision (the HOLD rule)."""
        self._clear = np.zeros(len(self.scenario.demand), dtype=bool)
        """Per vehicle index: a clear slot (ASSIGNED) in the table at the current decision."""
        self._zone = np.full(len(self.scenario.demand), OUTSIDE)
        """Per vehicle index: its zone at the current decision."""
        self._waited = np.zeros(len(self.scenario.demand))
        """Per vehicle index: seconds the CAV has waited in the zones so far (the rewards)."""
        self._stood = np.zeros(len(self.scenario.demand))
        """Per vehicle index: seconds it has stood before its line so far, a decision period
        for each decision it stood at (the table's `waiting_credit`)."""
        self._clashed = np.zeros(len(self.scenario.demand), dtype=bool)
        """Per vehicle index: clashed in the table at the previous decision (`wait_inside`)."""
        self._reset_books()
        self._observe(snap)
        self._new_decision()

    def advance(self, snap: Snapshot, collided: set[int]) -> dict[int, Outcome]:
        """Take `snap`, one decision period after the last, as the new decision state, and
        return what the decisions whose feedback period ended have earned; `collided` holds
        the vehicles SUMO reported in a collision in between."""
        self._observe(snap)
        outcomes = self._outcomes(collided)
        self._new_decision()
        return outcomes

    @property
    def time(self) -> float:
        """Simulation time of the current decision [s]."""
        return self.snap.time

    @property
    def truncated(self) -> bool:
        """The current decision is at the end of the episode."""
        return self.snap.time >= self.end_time - TIME_EPS_S

    def _observe(self, snap: Snapshot) -> None:
        """Reservation table, zones, the CAVs that are agents and their observations."""
        waited = None
        if self.config.reservation.waiting_credit:
            standing = (snap.speed < self.config.reservation.stopped_speed) & \
                (snap.dist_to_stop > 0)
            self._stood[snap.index[standing]] += self.period
            waited = self._stood[snap.index]
        table = self._tables.build(snap.movement, snap.dist_to_stop, snap.speed,
                                   self.scenario.vehicles.length, self._assigned[snap.index],
                                   snap.is_hv, waited, self._clashed[snap.index])
        self._assigned[snap.index] = table.status != UNASSIGNED
        self._clashed[snap.index] = table.clash
        self.snap, self.table = snap, table
        self.zone = zone_of(snap.dist_to_stop, self.scenario.net.path_lengths[snap.movement],
                            self.config.control_zone)
        """(N,) AREA, JUNCTION or OUTSIDE per snapshot row."""
        self._clear_before, self._zone_before = self._clear.copy(), self._zone.copy()
        self._clear[:], self._zone[:] = False, OUTSIDE
        self._clear[snap.index], self._zone[snap.index] = table.status == ASSIGNED, self.zone
        self.rows = np.flatnonzero(~snap.is_hv & np.isin(self.zone, (AREA, JUNCTION)))
        """Snapshot rows of the CAVs in the area or the junction: the agents' vehicles."""
        self._ahead = None if self._following is None else \
            self._following.ahead(snap, FOLLOW_GAP_M)
        """`follow_lanes`: who follows whom into the junction, for every agent's cap."""
        stopping = self._stopping(self.rows) if self.config.observation.stopping else None
        self.obs = self._observer.observe(snap, table, self.rows, stopping)

    def _entry_terms(self) -> np.ndarray:
        """Per vehicle index, the stop-line term of the reward scheme in the step that has just
        ended: for the CAVs that went from the area into the junction without a clear slot at
        the decision before."""
        unbooked = (self._zone_before == AREA) & (self._zone == JUNCTION) & ~self._clear_before
        return self.rewards.entered(unbooked & ~self.scenario.demand.is_hv)

    def _waiting_terms(self) -> np.ndarray:
        """Per vehicle index, the waiting term of the reward scheme in the step that has just
        ended (0 for a CAV not waiting now); counts the step into the CAVs' waiting time."""
        slow = self._per_vehicle(np.isin(self.zone, (AREA, JUNCTION)) & ~self.snap.is_hv
                                 & (self.snap.speed < self.rewards.wait_speed))
        self._waited[slow] += self.period
        return np.where(slow, self.rewards.waiting(self._waited), 0.0)

    def _capped(self, rows: np.ndarray, speeds: np.ndarray) -> np.ndarray:
        """The target speeds of the CAVs in snapshot `rows`, capped by `follow_lanes` (each can
        still stop FOLLOW_GAP_M behind a vehicle of another movement from its lane while their
        paths have not parted, a decision period after the speed is set) and by `line_guard`
        (one that clashes before its line, to the `roll` rule's speed there)."""
        if self._following is not None:
            speeds = np.minimum(speeds, self._following.allowed(self.snap, rows, self._ahead,
                                                                FOLLOW_GAP_M, self.period))
        if self.config.line_guard:
            guarded = self.table.clash[rows] & (self._to_wait(rows) > 0)
            speeds = np.where(guarded, np.minimum(speeds, self._stopping(rows)[1]), speeds)
        return speeds

    def _per_vehicle(self, row_values: np.ndarray, fill: Any = False) -> np.ndarray:
        """A per-snapshot-row array spread over vehicle indices."""
        out = np.full(len(self.scenario.demand), fill, dtype=np.asarray(row_values).dtype)
        out[self.snap.index] = row_values
        return out

    # -- deciding ---------------------------------------------------------------------------------
    def decide(self, act: Act) -> tuple[np.ndarray, np.ndarray]:
        """Ask `act` for every batch, level by level; the acting CAVs and their target speeds."""
        while True:
            command = self.take({a: act(b) for a, b in self.batches().items()})
            if command is not None:
                return command

    def table_rule(self, batch: RoleBatch, rule: str = "stop") -> np.ndarray:
        """The table's own rule (docs/design.md, "The table's own rule"), one action for each
        CAV of `batch`. `stop`: the lowest action for a CAV that the table says clashes, the
        highest for every other. `roll` ("Rolling to the line"): a CAV that clashes before its
        line gets the speed change towards the highest speed from which it can still stop
        `ROLL_MARGIN_M` before the line (at `ROLL_DECEL`, or less); one past it, the same
        towards the next conflict point it has not reached while it can still stop before that
        point, else the highest, to clear the junction; an agent whose action is held over
        several steps (HARL's upper ones) always the lowest, so that the CAV's step decides."""
        if rule not in TABLE_RULES:
            raise UsageError(f"the table's rule must be one of {', '.join(TABLE_RULES)} "
                             f"(got {rule!r})")
        low, high = self.action_bounds(batch.agent)
        row = self._per_vehicle(np.arange(len(self.snap.index)), -1)[batch.vehicles]
        clash = self.table.clash[row]
        if rule == "stop":
            return np.where(clash, low, high).astype(np.float32)
        held = self._held_part(batch)
        if held is None:
            return np.full(len(batch.vehicles), low, dtype=np.float32)
        d, v = self.snap.dist_to_stop[row], self.snap.speed[row]
        stop_at, stop_speed = self._stopping(row)
        # past its line it stops before the next point only if it still can (at its step's
        # strongest braking); else it goes on
        strongest = -low / self.period
        can_stop = (self._to_wait(row) > 0) | \
            (v ** 2 <= 2 * strongest * np.maximum(stop_at - v * self.period, 0))
        roll = np.clip(stop_speed - v - held, low, high)
        return np.where(clash & can_stop & np.isfinite(stop_at), roll, high).astype(np.float32)

    def _to_wait(self, rows: np.ndarray) -> np.ndarray:
        """[m] Per snapshot row, from the CAV's front to where it waits: its stop line, or with
        the table's `wait_inside` its movement's wait line past it; <= 0 once past that."""
        return self.snap.dist_to_stop[rows] + \
            self._tables.wait_line[self.snap.movement[rows]]

    def _stopping(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per snapshot row, where the CAV must be able to stop [m]: where it waits (its line,
        or its wait line, `_to_wait`), or short of the first point it clashes at if that is
        nearer; once past it, the next conflict point it has not reached (inf past its last);
        and the highest speed from which the `roll` rule's braking stops it `ROLL_MARGIN_M`
        before that point, a period on [m/s]: what that rule keeps a clashing CAV to, and the
        stopping inputs."""
        d, v = self.snap.dist_to_stop[rows], self.snap.speed[rows]
        to_wait = self._to_wait(rows)
        stop_at = np.where(to_wait > 0, np.minimum(to_wait, self.table.clash_at[rows]),
                           self._tables.to_next_point(self.snap.movement[rows], d))
        room = np.maximum(stop_at - ROLL_MARGIN_M - v * self.period, 0.0)
        strongest = -min(self.action_bounds(a)[0] for a in self.agents) / self.period
        decel = min(ROLL_DECEL, ROLL_BRAKING_SHARE * strongest)
        return stop_at, np.sqrt(2 * decel * room)

    def _held_part(self, batch: RoleBatch) -> np.ndarray | None:
        """Per CAV of `batch`, the part of its next speed change [m/s] already set by a decision
        held over several steps (none: 0); None when the batch's agent makes such decisions."""
        return np.zeros(len(batch.vehicles))

    @abstractmethod
    def batches(self) -> dict[int, RoleBatch]:
        """The batches of the current level, one per agent of that level."""

    @abstractmethod
    def take(self, actions: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
        """Take the current level's actions (one per vehicle of each batch, in its order);
        after the last level, the acting CAVs' indices and target speeds [m/s]."""

    def state(self) -> np.ndarray:
        """The global state at the current decision (`ObservationBuilder.state`)."""
        return self._observer.state(self.snap, self.table)

    def state_dim(self) -> int:
        """Length of `state`'s vector on this scenario's junction."""
        return self._observer.state_dim(self.scenario.conflicts.count,
                                        self.config.reservation.horizon)

    def obs_dims(self) -> dict[int, int]:
        """Length of each agent's state vector on this scenario's junction."""
        empty = self._observer.empty()
        return {a: self._flat(empty, a, np.zeros(0)).shape[1] for a in self.agents}

    @abstractmethod
    def action_bounds(self, agent: int) -> tuple[float, float]:
        """Bounds of an agent's one-dimensional action [m/s]."""

    @abstractmethod
    def _flat(self, obs: Observations, agent: int, extra: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _reset_books(self) -> None: ...

    @abstractmethod
    def _new_decision(self) -> None: ...

    @abstractmethod
    def _outcomes(self, collided: set[int]) -> dict[int, Outcome]: ...


def reward_scheme(name: str) -> RewardScheme:
    """The reward scheme `name`, or one line naming the known ones."""
    if name not in REWARD_SCHEMES:
        raise UsageError(f"--rewards must be one of {', '.join(REWARD_SCHEMES)} (got {name!r})")
    return REWARD_SCHEMES[name]


def _actions_for(actions: dict[int, np.ndarray], agent: int, n: int) -> np.ndarray:
    a = np.asarray(actions.get(agent, np.zeros(0)), dtype=float).reshape(-1)
    if len(a) != n:
        raise ValueError(f"agent {agent} needs {n} actions (got {len(a)})")
    return a


LEARNED_METHODS: dict[str, type[DecisionProcess]] = {}
"""The learned methods by name: each one's decision process (its agents, observations,
rewards); the CLI, the trainer, the controllers and the plots find them here."""


def register_learned_method(name: str) -> Callable[[type[DecisionProcess]],
                                                    type[DecisionProcess]]:
    """Class decorator: make a decision process trainable and evaluable by name."""
    return register(LEARNED_METHODS, name, "learned method", "method")


def learned_method(name: str) -> type[DecisionProcess]:
    """The decision process of a learned method, or one line naming the known ones."""
    if name not in LEARNED_METHODS:
        raise UsageError(f"--method must be one of {', '.join(LEARNED_METHODS)} (got {name!r})")
    return LEARNED_METHODS[name]


@register_learned_method("harl")
class HierarchicalProcess(DecisionProcess):
    """HARL: agents 1-4 of the paper's Table 1 at two time scales.

    An upper agent (1 in the area, 3 in the junction) decides for a CAV when the CAV enters its
    zone and every N = 4 lower steps after (2 s at the default period of 0.5 s, 0.8 s at Table
    3's 0.2 s); its action is held in between, and its reward is the sum of the step rewards
    over those N steps (the paper's r_t), delivered when the period ends, the CAV leaves the
    zone (done) or the episode ends (truncated). A lower agent (2, 4) decides every step for
    every CAV in its zone and sees the upper agent's current action.
    """

    agents = (1, 2, 3, 4)
    UPPER_OF_ZONE: ClassVar[dict[int, int]] = {AREA: 1, JUNCTION: 3}
    LOWER_OF_ZONE: ClassVar[dict[int, int]] = {AREA: 2, JUNCTION: 4}

    def action_bounds(self, agent: int) -> tuple[float, float]:
        return AGENTS[agent].low, AGENTS[agent].high

    def _held_part(self, batch: RoleBatch) -> np.ndarray | None:
        if batch.agent in self.UPPER_OF_ZONE.values():
            return None
        return self.upper_action[batch.vehicles] / N_RATIO

    def _flat(self, obs: Observations, agent: int, extra: np.ndarray) -> np.ndarray:
        return obs.flat(agent, extra if agent in self.LOWER_OF_ZONE.values() else None)

    def _reset_books(self) -> None:
        n = len(self.scenario.demand)
        self.upper_zone = np.full(n, -1)
        """Zone of the CAV's current upper decision (-1: none yet)."""
        self.upper_action = np.zeros(n)
        self.upper_steps = np.zeros(n, dtype=np.int64)
        self.upper_reward = np.zeros(n)

    def _new_decision(self) -> None:
        k = self.snap.index[self.rows]
        # an upper decision is due on entering a zone and when the last one's period is over
        self._due = (self.upper_zone[k] != self.zone[self.rows]) | \
            (self.upper_steps[k] >= N_RATIO)
        self._level = 0
        self._cached: dict[int, RoleBatch] | None = None

    def batches(self) -> dict[int, RoleBatch]:
        if self._cached is None:
            self._cached = self._upper_batches() if self._level == 0 else self._lower_batches()
        return self._cached

    def _upper_batches(self) -> dict[int, RoleBatch]:
        out = {}
        for zone, agent in self.UPPER_OF_ZONE.items():
            pick = self._due & (self.zone[self.rows] == zone)
            out[agent] = RoleBatch(agent, self.snap.index[self.rows[pick]],
                                   self.obs.subset(pick).flat(agent).astype(np.float32))
        return out

    def _lower_batches(self) -> dict[int, RoleBatch]:
        out = {}
        for zone, agent in self.LOWER_OF_ZONE.items():
            pick = self.zone[self.rows] == zone
            k = self.snap.index[self.rows[pick]]
            out[agent] = RoleBatch(agent, k, self.obs.subset(pick)
                                   .flat(agent, self.upper_action[k]).astype(np.float32))
        return out

    def take(self, actions: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
        batches = self.batches()
        self._cached = None
        if self._level == 0:
            for agent, batch in batches.items():
                spec, k = AGENTS[agent], batch.vehicles
                self.upper_action[k] = np.clip(_actions_for(actions, agent, len(k)),
                                               spec.low, spec.high)
                self.upper_zone[k] = spec.zone
                self.upper_steps[k] = 0
                self.upper_reward[k] = 0.0
            self._due[:] = False
            self._level = 1
            return None
        snap = self.snap
        self._acted: dict[int, np.ndarray] = {}
        vehicles, speeds = [], []
        for zone, agent in self.LOWER_OF_ZONE.items():
            pick = self.rows[self.zone[self.rows] == zone]
            spec = AGENTS[agent]
            a_low = np.clip(_actions_for(actions, agent, len(pick)), spec.low, spec.high)
            k = snap.index[pick]
            a = compose_action(self.upper_action[k], a_low, snap.speed[pick],
                               self.config.held(self.table.status[pick]), self.scenario.vehicles,
                               self.period)
            vehicles.append(k)
            speeds.append(self._capped(pick, snap.speed[pick] + a))
            self._acted[agent] = k
        return np.concatenate(vehicles), np.concatenate(speeds)

    def _outcomes(self, collided: set[int]) -> dict[int, Outcome]:
        truncated = self.truncated
        zone_now = self._per_vehicle(self.zone, -1)
        clash, clashed = self._per_vehicle(self.table.clash), self._per_vehicle(self.table.clashed)
        hit = np.zeros(len(self.scenario.demand), bool)
        hit[list(collided)] = True
        scheme, waiting, entry = self.rewards, self._waiting_terms(), self._entry_terms()
        out = {}
        for zone, agent in self.LOWER_OF_ZONE.items():
            k = self._acted[agent]
            stays = zone_now[k] == zone
            reward = scheme.lower(stays, clash[k]) + scheme.collided(hit[k]) + entry[k]
            out[agent] = Outcome(agent, k, reward, ~stays | hit[k], truncated, hit[k])
        # upper agents: one step reward per CAV with a running decision, summed over the period
        for zone, agent in self.UPPER_OF_ZONE.items():
            k = np.flatnonzero(self.upper_zone == zone)
            inside = zone_now[k] == zone
            left = ~inside & ~hit[k]
            self.upper_reward[k] += (scheme.upper_step(inside, left, clashed[k])
                                     + scheme.collided(hit[k]) + entry[k]
                                     + np.where(inside, waiting[k], 0.0))
            self.upper_steps[k] += 1
            done = ~inside | hit[k]
            ends = done | (self.upper_steps[k] >= N_RATIO) | truncated
            k_end = k[ends]
            out[agent] = Outcome(agent, k_end, self.upper_reward[k_end].copy(), done[ends],
                                 truncated, hit[k_end])
            self.upper_reward[k_end] = 0.0
            self.upper_zone[k[done]] = -1
        return out


SINGLE = 0
"""The single-level method's one agent."""


@register_learned_method("sac")
class SingleLevelProcess(DecisionProcess):
    """The single-level SAC baseline (the paper's "single-agent RL"): one agent (0) decides every
    decision period (0.5 s by default) the speed change of every CAV from entering the control
    zone to leaving the junction, with the same observations and reservation table as HARL but
    no hierarchy.

    Its action is the speed change over one step [m/s] within HARL's composed bounds, not
    applied while the CAV's assignment holds after a clash. Its reward per CAV and step is what
    HARL's agents would earn together for the same vehicle: the upper step reward (-1 in the
    zones, -300 while clashed, +50 on leaving the junction) plus the lower reward (-50 while it
    would clash others).
    """

    agents = (SINGLE,)

    def action_bounds(self, agent: int) -> tuple[float, float]:
        return speed_change_bounds(self.scenario.vehicles, self.period)

    def _flat(self, obs: Observations, agent: int, extra: np.ndarray) -> np.ndarray:
        return obs.flat_single(extra.astype(np.int64))

    def _reset_books(self) -> None:
        pass  # every decision is a single step: nothing is held between decisions

    def _new_decision(self) -> None:
        self._cached: dict[int, RoleBatch] | None = None

    def batches(self) -> dict[int, RoleBatch]:
        if self._cached is None:
            obs = self.obs.flat_single(self.zone[self.rows]).astype(np.float32)
            self._cached = {SINGLE: RoleBatch(SINGLE, self.snap.index[self.rows], obs)}
        return self._cached

    def take(self, actions: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        snap, rows = self.snap, self.rows
        a = np.clip(_actions_for(actions, SINGLE, len(rows)), *self.action_bounds(SINGLE))
        a = np.where(self.config.held(self.table.status[rows]), 0.0, a)
        speed = np.clip(snap.speed[rows] + a, 0.0, self.scenario.vehicles.max_speed)
        self._acted = snap.index[rows]
        return self._acted, self._capped(rows, speed)

    def _outcomes(self, collided: set[int]) -> dict[int, Outcome]:
        inside = self._per_vehicle(np.isin(self.zone, (AREA, JUNCTION)) & ~self.snap.is_hv)
        clash, clashed = self._per_vehicle(self.table.clash), self._per_vehicle(self.table.clashed)
        hit = np.zeros(len(self.scenario.demand), bool)
        hit[list(collided)] = True
        k = self._acted
        stays = inside[k] & ~hit[k]
        reward = (self.rewards.upper_step(stays, ~inside[k] & ~hit[k], clashed[k])
                  + self.rewards.lower(stays, clash[k]) + self.rewards.collided(hit[k])
                  + self._waiting_terms()[k] + self._entry_terms()[k])
        return {SINGLE: Outcome(SINGLE, k, reward, ~stays, self.truncated, hit[k])}
