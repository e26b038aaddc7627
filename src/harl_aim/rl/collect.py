"""The simulation side of training: a `Collector` runs one episode at a time in chunks of
decisions and hands back what its agents' memories need (transitions, returns, the episode's
metrics at its end). The trainer owns the memories and the learner; it drives a collector in
its own process (`--workers 0`), or several in Ray workers (`--workers N`), each on a core of
its own, so that SUMO and the gradient updates run at the same time.

A collector acts with the actors' weights it was last given (`set_weights`), sampled actions
(while `explore` is set, uniform random ones, the paper's random start, or the table's rule
with noise: `TrainConfig.start_actions`), and pairs each agent's
decisions for a CAV with their rewards and the CAV's next state (`Transitions`). `evaluate`
runs an evaluation episode instead: the mean actions, as `harl-aim evaluate` takes them, on a
demand no training episode draws, nothing stored.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from harl_aim.metrics import Recorder, summarize
from harl_aim.reservation import ReservationConfig
from harl_aim.rl.config import RULE_NOISE, TrainConfig
from harl_aim.rl.observations import ObservationConfig
from harl_aim.rl.process import DecisionConfig, DecisionProcess, Outcome, RoleBatch, learned_method
from harl_aim.rl.rollout import Rollout, Shield
from harl_aim.rl.sac import GroupActor
from harl_aim.scenario import Scenario, ScenarioConfig, build_scenario


class Transitions:
    """Pairs one agent's decisions for each CAV with their rewards and the CAV's next state.

    A decision waits for its outcome; an outcome that ends the agent's task (done) makes a
    transition at once, with no next state needed; any other waits for the next decision for
    the same CAV, whose state is the next state. An outcome cut by the end of the episode
    (truncated, not done) is dropped rather than bootstrapped: it is one per CAV and episode.
    Each transition also keeps the table's rule's action in its state (`guides`), which
    `SACConfig.imitate` pulls the actors towards.
    """

    def __init__(self, reward_scale: float = 1.0) -> None:
        """`reward_scale`: the rewards the memories get are the outcomes' times this."""
        self.reward_scale = reward_scale
        self._decision: dict[int, tuple[np.ndarray, float, float]] = {}
        self._awaiting: dict[int, tuple[np.ndarray, float, float, float]] = {}
        self.ready: list[tuple[np.ndarray, float, float, np.ndarray, float, float]] = []

    def decided(self, vehicles: np.ndarray, obs: np.ndarray, actions: np.ndarray,
                guides: np.ndarray) -> None:
        for j, k in enumerate(vehicles.tolist()):
            waiting = self._awaiting.pop(k, None)
            if waiting is not None:
                state, a, r, g = waiting
                self.ready.append((state, a, r, obs[j], 0.0, g))
            self._decision[k] = (obs[j], float(actions[j]), float(guides[j]))

    def feedback(self, outcome: Outcome) -> None:
        for k, r, done in zip(outcome.vehicles.tolist(), outcome.reward.tolist(),
                              outcome.done.tolist()):
            obs, a, g = self._decision.pop(k)
            if done:
                self.ready.append((obs, a, r, obs, 1.0, g))
            elif not outcome.truncated:
                self._awaiting[k] = (obs, a, r, g)

    def take(self) -> tuple[np.ndarray, ...] | None:
        """The ready transitions as arrays, in `ReplayBuffer.add`'s order (obs and next_obs in
        float16, as the memories keep them), or None; they are handed out once."""
        if not self.ready:
            return None
        obs, a, r, nxt, d, g = zip(*self.ready)
        self.ready.clear()
        return (np.stack(obs).astype(np.float16), np.array(a, dtype=np.float32)[:, None],
                np.array(r, dtype=np.float32) * self.reward_scale,
                np.stack(nxt).astype(np.float16),
                np.array(d, dtype=np.float32), np.array(g, dtype=np.float32)[:, None])


@dataclass
class Chunk:
    """What one call of `Collector.collect` gathered."""

    decisions: int
    transitions: dict[int, tuple[np.ndarray, ...]] = field(default_factory=dict)
    """Per agent: (obs, actions, rewards, next_obs, dones, guides) rows."""
    returns: dict[int, np.ndarray] = field(default_factory=dict)
    """Per agent: the returns of the CAVs whose task ended."""
    time: float = 0.0
    """Simulation time at the end [s]."""
    collisions: int = 0
    """Collisions so far in the episode."""
    summary: dict[str, float] | None = None
    """At the episode's end: its metrics, as the trainer's log names them."""
    seconds: dict[str, float] = field(default_factory=dict)
    """Wall time by part (sumo, observe, inference) [s]."""


EVALUATION_STREAM = 2
"""Tags the demand seeds of evaluation episodes (`evaluation_seed`) apart from the training's."""


def evaluation_seed(seed: int, number: int) -> int:
    """The demand seed of evaluation episode `number` of a training run with `seed`: the same in
    every evaluation of the run, so that its epochs are compared on the same traffic, and drawn
    from a stream of its own, apart from the training episodes' seed * 1000 + episode."""
    return int(np.random.SeedSequence([seed, EVALUATION_STREAM, number]).generate_state(1)[0]
               >> 1)


class Collector:
    """Runs training episodes for one simulation worker. `actor` is the agents' group of
    actors: the learner's own in its process (so it always acts with the latest weights), a
    copy in a worker, which `set_weights` keeps up to date."""

    def __init__(self, cfg: TrainConfig, scenario_cfg: ScenarioConfig, actor: GroupActor,
                 folder: Path | None = None, net_file: Path | None = None,
                 demand_file: Path | None = None,
                 shield: Callable[[], Shield] | None = None) -> None:
        """`net_file`: a user's single-intersection net instead of the generated one;
        `demand_file`: a user's flows per turn instead of Poisson arrivals at the flow;
        `shield`: makes the safety layer of each episode, which `cfg.shield` asks for (the
        layer is a controller's, above this package: the caller names it)."""
        if cfg.shield and shield is None:
            raise ValueError("TrainConfig.shield is set: pass the shield to train behind")
        self.cfg, self.scenario_cfg, self.actor = cfg, scenario_cfg, actor
        self.shield = shield if cfg.shield else None
        self.net_file, self.demand_file = net_file, demand_file
        self.folder = Path(folder) if folder else Path(tempfile.mkdtemp(prefix="harl-collect-"))
        self.process_class = learned_method(cfg.method)
        self.agents = self.process_class.agents
        table = ReservationConfig(arrival=cfg.arrival, clearance=cfg.clearance, order=cfg.order,
                                  claim=cfg.claim, hv_right_of_way=cfg.hv_right_of_way,
                                  turn_speeds=cfg.turn_speeds, queues=cfg.queues,
                                  order_by=cfg.order_by, standing_hvs=cfg.standing_hvs,
                                  hvs_give_way=cfg.hvs_give_way, front_hvs=cfg.front_hvs,
                                  follow_own=cfg.follow_own,
                                  waiting_credit=cfg.waiting_credit,
                                  wait_inside=cfg.wait_inside,
                                  lane_queues=cfg.lane_queues,
                                  hvs_wait_inside=cfg.hvs_wait_inside)
        view = ObservationConfig(layout=cfg.observation, ego_conflict=cfg.ego_conflict,
                                 stopping=cfg.stopping_inputs)
        self.decision = DecisionConfig(control_zone=cfg.control_zone, hold_rule=cfg.hold_rule,
                                       observation=view, reservation=table,
                                       decision_period=cfg.decision_period,
                                       follow_lanes=cfg.follow_lanes,
                                       line_guard=cfg.line_guard)
        self.scenario: Scenario | None = None
        self.episode = 0
        self.evaluating = False
        """The running episode is an evaluation episode (`evaluate`)."""
        self.rollout: Rollout | None = None

    def set_weights(self, state: dict[str, torch.Tensor]) -> None:
        self.actor.load_state_dict(state)

    def scenario_of(self, episode: int, evaluation: bool = False) -> Scenario:
        """Episode `episode`'s scenario: its flow and HV share (`TrainConfig.episode_scenario`),
        and its own Poisson demand, seed * 1000 + episode; with `evaluation`, evaluation
        episode `episode`'s: the same flow, HV share and net, on the demand of
        `evaluation_seed`."""
        if self.scenario is None or (self.episode, self.evaluating) != (episode, evaluation):
            end = self.cfg.warmup + self.cfg.episode_length
            seed = evaluation_seed(self.cfg.seed, episode) if evaluation else \
                self.cfg.seed * 1000 + episode
            self.scenario = build_scenario(self.cfg.episode_scenario(self.scenario_cfg, episode),
                                           self.folder / "scenario",
                                           end_time=end + 1.0,
                                           net_file=self.cfg.episode_net(episode, self.net_file),
                                           demand_file=self.demand_file, seed=seed)
            self.episode, self.evaluating = episode, evaluation
        return self.scenario

    def process(self, scenario: Scenario) -> DecisionProcess:
        return self.process_class(scenario, self.decision,
                                  end_time=self.cfg.warmup + self.cfg.episode_length,
                                  rewards=self.cfg.rewards)

    def start(self, episode: int, evaluation: bool = False) -> None:
        """Begin episode `episode` (evaluation episode `episode` with `evaluation`) and run it
        without control up to the first decision."""
        scenario = self.scenario_of(episode, evaluation)
        self._process = self.process(scenario)
        self.recorder = Recorder(len(scenario.demand), scenario.net.path_lengths,
                                 scenario.step_length)
        self.rollout = Rollout(self._process, start=self.cfg.warmup, recorder=self.recorder,
                               shield=self.shield() if self.shield else None)
        self.pairs = {a: Transitions(self.cfg.reward_scale) for a in self.agents}
        self.running = {a: np.zeros(len(scenario.demand)) for a in self.agents}
        # the random actions of the start: a stream of their own per episode, so that a resumed
        # training draws what an uninterrupted one would
        self.rng = np.random.default_rng([self.cfg.seed, episode])
        self.inference = 0.0
        self.rollout.reset()
    def _act(self, batch: RoleBatch, explore: bool) -> np.ndarray:
        started = time.perf_counter()
        rule = self._process.table_rule(batch, self.cfg.rule)
        if explore:
            low, high = self._process.action_bounds(batch.agent)
            if self.cfg.start_actions == "table-rule":
                noise = self.rng.normal(0.0, RULE_NOISE * (high - low), len(batch.obs))
                actions = np.clip(rule + noise, low, high)
            else:
                actions = self.rng.uniform(low, high, len(batch.obs))
        elif len(batch.obs):
            sampled, _ = self.actor.act(self.agents.index(batch.agent),
                                        torch.as_tensor(batch.obs, dtype=torch.float32))
            actions = sampled.numpy().reshape(-1)
        else:
            actions = np.zeros(0)
        self.pairs[batch.agent].decided(batch.vehicles, batch.obs, actions, rule)
        self.inference += time.perf_counter() - started
        return actions

    def collect(self, decisions: int, explore: bool) -> Chunk:
        """Up to `decisions` decisions of the running episode (fewer at its end)."""
        chunk = Chunk(0, returns={a: [] for a in self.agents})
        rollout = self.rollout
        while chunk.decisions < decisions and not rollout.done:
            outcomes = rollout.step(*self._process.decide(lambda b: self._act(b, explore)))
            chunk.decisions += 1
            for a, o in outcomes.items():
                self.pairs[a].feedback(o)
                self.running[a][o.vehicles] += o.reward
                finished = o.vehicles[o.done]
                chunk.returns[a].append(self.running[a][finished])
                self.running[a][finished] = 0.0
        for a in self.agents:
            rows = self.pairs[a].take()
            if rows is not None:
                chunk.transitions[a] = rows
            chunk.returns[a] = (np.concatenate(chunk.returns[a]) if chunk.returns[a]
                                else np.zeros(0))
        chunk.time, chunk.collisions = self._process.time, len(self.recorder.collisions)
        if rollout.done:
            rollout.close()
            chunk.summary = self._summary()
            chunk.seconds = {**rollout.seconds, "inference": self.inference}
        return chunk

    def evaluate(self, number: int) -> dict[str, Any]:
        """Evaluation episode `number` (from 1), whole: the scenario of training episode
        `number` on a demand of its own (`evaluation_seed`), every CAV driven by the actors'
        mean actions, as `harl-aim evaluate` drives them; nothing is stored and no random
        number drawn, so the training goes on as it would have without it. Its summary, named
        as a training episode's."""
        self.start(number, evaluation=True)
        try:
            rollout = self.rollout
            while not rollout.done:
                rollout.step(*self._process.decide(self._mean_action))
        finally:
            self.close()
        return self._summary()

    def _mean_action(self, batch: RoleBatch) -> np.ndarray:
        if not len(batch.obs):
            return np.zeros(0)
        _, mean = self.actor.act(self.agents.index(batch.agent),
                                 torch.as_tensor(batch.obs, dtype=torch.float32), sample=False)
        return mean.numpy().reshape(-1)

    def _summary(self) -> dict[str, Any]:
        cfg = self.cfg
        s = summarize(self.recorder, cfg.warmup, cfg.warmup + cfg.episode_length)
        scenario = self.cfg.episode_scenario(self.scenario_cfg, self.episode)
        return {"sim/flow": scenario.flow, "sim/hv_share": scenario.hv_share,
                "sim/collisions_per_h": s.collisions_per_hour, "sim/t_cross_s": s.t_cross_mean,
                "sim/std_t_s": s.t_cross_std, "sim/fuel_ml": s.fuel_ml_per_vehicle,
                "sim/throughput_veh_h": s.throughput_veh_per_hour,
                "sim/cavs": int((~self.scenario.demand.is_hv).sum()),
                "sim/deadlocked": s.deadlocked}

    def close(self) -> None:
        if self.rollout is not None:
            self.rollout.close()
