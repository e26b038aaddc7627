"""The trainer of the learned methods (HARL's four SAC agents at two time scales, and the
single-level SAC baseline): SUMO episodes, one replay memory per agent filled from every CAV it
controls, random actions until the start time of learning, updates after every lower decision
step, and an atomic checkpoint after every epoch.

One epoch is one episode: a fresh Poisson demand (seed * 1000 + epoch), `warmup` seconds
without control, then `episode_length` seconds in which every CAV in the control zone or the
junction is driven by the agents, through the method's decision process and the same rollout
driver that evaluation and the PettingZoo environment use. The episode's traffic is measured
by the evaluation's own Recorder and summary, so the logged C, t_cross, std_t and F mean what
they mean in a table.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from harl_aim.errors import UsageError
from harl_aim.io import atomic_write_text
from harl_aim.metrics import Recorder, summarize
from harl_aim.rl import checkpoint
from harl_aim.rl.buffers import ReplayBuffer
from harl_aim.rl.config import SACConfig, TrainConfig
from harl_aim.rl.hierarchy import LOWER_DT
from harl_aim.rl.process import DecisionConfig, DecisionProcess, Outcome, RoleBatch, learned_method
from harl_aim.rl.rollout import Rollout, run_episode
from harl_aim.rl.sac import SAC
from harl_aim.scenario import Scenario, ScenarioConfig, build_scenario


class Transitions:
    """Pairs one agent's decisions for each CAV with their rewards and the CAV's next state.

    A decision waits for its outcome; an outcome that ends the agent's task (done) makes a
    transition at once, with no next state needed; any other waits for the next decision for
    the same CAV, whose state is the next state. An outcome cut by the end of the episode
    (truncated, not done) is dropped rather than bootstrapped: it is one per CAV and episode.
    """

    def __init__(self) -> None:
        self._decision: dict[int, tuple[np.ndarray, float]] = {}
        self._awaiting: dict[int, tuple[np.ndarray, float, float]] = {}
        self.ready: list[tuple[np.ndarray, float, float, np.ndarray, float]] = []

    def decided(self, vehicles: np.ndarray, obs: np.ndarray, actions: np.ndarray) -> None:
        for j, k in enumerate(vehicles.tolist()):
            waiting = self._awaiting.pop(k, None)
            if waiting is not None:
                self.ready.append((*waiting, obs[j], 0.0))
            self._decision[k] = (obs[j], float(actions[j]))

    def feedback(self, outcome: Outcome) -> None:
        for k, r, done in zip(outcome.vehicles.tolist(), outcome.reward.tolist(),
                              outcome.done.tolist()):
            obs, a = self._decision.pop(k)
            if done:
                self.ready.append((obs, a, r, obs, 1.0))
            elif not outcome.truncated:
                self._awaiting[k] = (obs, a, r)

    def drain_into(self, memory: ReplayBuffer) -> int:
        n = len(self.ready)
        if n:
            obs, a, r, nxt, d = zip(*self.ready)
            memory.add(np.stack(obs), np.array(a, dtype=np.float32)[:, None],
                       np.array(r, dtype=np.float32), np.stack(nxt),
                       np.array(d, dtype=np.float32))
            self.ready.clear()
        return n


LOG_FIELDS = ["epoch", "sim_time_s", "wall_s", "decisions", "sim/collisions_per_h",
              "sim/t_cross_s", "sim/std_t_s", "sim/fuel_ml", "sim/throughput_veh_h",
              "sim/cavs", "time/sim_s_per_wall_s", "time/updates_per_s"]
AGENT_LOG = ["episode_reward", "transitions", "qf_loss", "vf_loss", "actor_loss", "alpha",
             "alpha_loss"]


def log_fields(method: str) -> list[str]:
    return LOG_FIELDS + [f"train/agent{a}/{name}" for a in learned_method(method).agents
                         for name in AGENT_LOG]


class Trainer:
    def __init__(self, cfg: TrainConfig, scenario_cfg: ScenarioConfig,
                 sac_cfg: SACConfig, out: Path) -> None:
        self.cfg, self.scenario_cfg, self.sac_cfg, self.out = cfg, scenario_cfg, sac_cfg, out
        self.process_class = learned_method(cfg.method)
        self.agents_of = self.process_class.agents
        self.decision = DecisionConfig(control_zone=cfg.control_zone)
        self.scenario = self._scenario(1)
        process = self._process(self.scenario)
        self.obs_dims = process.obs_dims()
        self.agents = {}
        self.memories = {}
        for a in self.agents_of:
            low, high = process.action_bounds(a)
            self.agents[a] = SAC(self.obs_dims[a], np.array([low]), np.array([high]), sac_cfg,
                                 seed=cfg.seed * 10 + a)
            # float16: the observations lie in [-1, 1]; 500,000 float32 pairs of 1,600 inputs
            # would take 6.5 GB per agent
            self.memories[a] = ReplayBuffer(sac_cfg.buffer_size, self.obs_dims[a], 1,
                                            seed=cfg.seed * 10 + a, obs_dtype=np.float16)
        self.rng = np.random.default_rng(cfg.seed)
        self.epoch = 0
        self.decisions = 0
        self.history: list[dict[str, float]] = []
        self.best: dict[str, float] | None = None
        self.seconds: dict[str, float] = defaultdict(float)
        """Wall time by part (sumo, observe, inference, update, other) [s]."""

    # -- the configuration a checkpoint must match -------------------------------------------
    def settings(self) -> dict[str, Any]:
        train = dataclasses.asdict(self.cfg)
        train.pop("epochs")  # a resumed run may train for more epochs
        return {"train": train, "scenario": dataclasses.asdict(self.scenario_cfg),
                "sac": dataclasses.asdict(self.sac_cfg)}

    def _scenario(self, epoch: int) -> Scenario:
        end = self.cfg.warmup + self.cfg.episode_length
        return build_scenario(self.scenario_cfg, self.out / "scenario", end_time=end + 1.0,
                              seed=self.cfg.seed * 1000 + epoch)

    def _process(self, scenario: Scenario) -> DecisionProcess:
        return self.process_class(scenario, self.decision,
                                  end_time=self.cfg.warmup + self.cfg.episode_length)

    # -- one epoch ------------------------------------------------------------------------------
    def _act(self, process: DecisionProcess, batch: RoleBatch) -> np.ndarray:
        started = time.perf_counter()
        if self.decisions * LOWER_DT < self.cfg.learning_starts:  # random before learning
            low, high = process.action_bounds(batch.agent)
            a = self.rng.uniform(low, high, len(batch.obs))
        elif len(batch.obs):
            a = self.agents[batch.agent].act(batch.obs).reshape(-1)
        else:
            a = np.zeros(0)
        self.seconds["inference"] += time.perf_counter() - started
        return a

    def _learn(self, sums: dict[str, float], counts: dict[str, int]) -> None:
        if self.decisions * LOWER_DT < self.cfg.learning_starts:
            return
        started = time.perf_counter()
        for a in self.agents_of:
            memory = self.memories[a]
            if len(memory) < self.sac_cfg.batch_size:
                continue
            for _ in range(self.cfg.updates_per_step):
                for name, value in self.agents[a].update(
                        memory.sample(self.sac_cfg.batch_size)).items():
                    key = f"train/agent{a}/{name.removeprefix('train/')}"
                    sums[key] += value
                    counts[key] += 1
        self.seconds["update"] += time.perf_counter() - started

    def run_epoch(self, progress: Any = None) -> dict[str, float]:
        """Train one epoch and return its log row."""
        cfg = self.cfg
        epoch = self.epoch + 1
        started = time.perf_counter()
        scenario = self.scenario if epoch == 1 else self._scenario(epoch)
        end = cfg.warmup + cfg.episode_length
        process = self._process(scenario)
        rec = Recorder(len(scenario.demand), scenario.net.path_lengths, scenario.step_length)
        rollout = Rollout(process, start=cfg.warmup, recorder=rec)
        pairs = {a: Transitions() for a in self.agents_of}
        running = {a: np.zeros(len(scenario.demand)) for a in self.agents_of}
        returns: dict[int, list[np.ndarray]] = {a: [] for a in self.agents_of}
        added = dict.fromkeys(self.agents_of, 0)
        sums: dict[str, float] = defaultdict(float)
        counts: dict[str, int] = defaultdict(int)
        updates_before = sum(ag.updates for ag in self.agents.values())

        def act(batch: RoleBatch) -> np.ndarray:
            actions = self._act(process, batch)
            pairs[batch.agent].decided(batch.vehicles, batch.obs, actions)
            return actions

        def learn_from(outcomes: dict[int, Outcome]) -> None:
            self.decisions += 1
            for a, o in outcomes.items():
                pairs[a].feedback(o)
                running[a][o.vehicles] += o.reward
                finished = o.vehicles[o.done]
                returns[a].append(running[a][finished])
                running[a][finished] = 0.0
                added[a] += pairs[a].drain_into(self.memories[a])
            self._learn(sums, counts)
            if progress is not None:
                done = np.concatenate(returns[self.agents_of[0]])
                progress.update(1)
                progress.set_postfix_str(
                    f"t={process.time:.0f}s C={len(rec.collisions)} "
                    f"r={np.mean(done) if len(done) else float('nan'):.1f}", refresh=False)

        run_episode(rollout, act, learn_from)
        for part, seconds in rollout.seconds.items():
            self.seconds[part] += seconds
        summary = summarize(rec, cfg.warmup, end)
        wall = time.perf_counter() - started
        updates = sum(ag.updates for ag in self.agents.values()) - updates_before
        row: dict[str, float] = {
            "epoch": epoch, "sim_time_s": epoch * cfg.episode_length, "wall_s": wall,
            "decisions": self.decisions, "sim/collisions_per_h": summary.collisions_per_hour,
            "sim/t_cross_s": summary.t_cross_mean, "sim/std_t_s": summary.t_cross_std,
            "sim/fuel_ml": summary.fuel_ml_per_vehicle,
            "sim/throughput_veh_h": summary.throughput_veh_per_hour,
            "sim/cavs": int((~scenario.demand.is_hv).sum()),
            "time/sim_s_per_wall_s": (cfg.episode_length + cfg.warmup) / wall,
            "time/updates_per_s": updates / wall}
        for a in self.agents_of:
            done = np.concatenate(returns[a]) if returns[a] else np.zeros(0)
            row[f"train/agent{a}/episode_reward"] = float(np.mean(done)) if len(done) else math.nan
            row[f"train/agent{a}/transitions"] = added[a]
            for name in AGENT_LOG[2:]:
                key = f"train/agent{a}/{name}"
                row[key] = sums[key] / counts[key] if counts[key] else math.nan
        self.epoch = epoch
        self.history.append(row)
        return row

    # -- checkpoints ----------------------------------------------------------------------------
    def is_better(self, row: dict[str, float]) -> bool:
        """The best epoch: fewest collisions per hour, then the shortest mean t_cross (epochs
        with random actions only do not count)."""
        if self.decisions * LOWER_DT <= self.cfg.learning_starts:
            return False
        key = (row["sim/collisions_per_h"], _or_inf(row["sim/t_cross_s"]))
        if self.best is None or key < (self.best["sim/collisions_per_h"],
                                       _or_inf(self.best["sim/t_cross_s"])):
            self.best = dict(row)
            return True
        return False

    def policy(self, info: dict[str, Any]) -> dict[str, Any]:
        return checkpoint.policy_data(self._process(self.scenario),
                                      {a: ag.actor for a, ag in self.agents.items()},
                                      self.sac_cfg.hidden, {**self.settings(), **info})

    def state(self) -> dict[str, Any]:
        return {**self.policy({"epoch": self.epoch}), "settings": self.settings(),
                "epoch": self.epoch, "decisions": self.decisions, "history": self.history,
                "best": self.best, "seconds": dict(self.seconds),
                "agents": {str(a): ag.state() for a, ag in self.agents.items()},
                "memories": {str(a): m.state() for a, m in self.memories.items()},
                "rng": self.rng.bit_generator.state, "torch_rng": torch.get_rng_state()}

    def load_state(self, data: dict[str, Any], source: Path) -> None:
        if data.get("settings") != self.settings():
            theirs, ours = data.get("settings") or {}, self.settings()
            diff = sorted(f"{part}.{k}" for part in ours for k in ours[part]
                          if (theirs.get(part) or {}).get(k) != ours[part][k])
            raise UsageError(f"checkpoint {source} was trained with other settings "
                             f"({', '.join(diff) or 'unknown'}); resume with the same flags")
        try:
            for a in self.agents_of:
                self.agents[a].load_state(data["agents"][str(a)])
                self.memories[a].load_state(data["memories"][str(a)])
            self.rng.bit_generator.state = data["rng"]
            torch.set_rng_state(data["torch_rng"])
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise UsageError(f"checkpoint {source} is incomplete or incompatible "
                             f"({str(exc).splitlines()[0][:120]})") from None
        self.epoch, self.decisions = int(data["epoch"]), int(data["decisions"])
        self.history, self.best = list(data["history"]), data["best"]
        self.seconds = defaultdict(float, data["seconds"])


def _or_inf(x: float) -> float:
    return math.inf if math.isnan(x) else x


def history_csv(method: str, history: list[dict[str, float]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=log_fields(method), lineterminator="\n")
    writer.writeheader()
    writer.writerows(history)
    return buf.getvalue()


def train(cfg: TrainConfig, scenario_cfg: ScenarioConfig, sac_cfg: SACConfig, out: Path, *,
          resume: bool = False, progress: bool = True) -> Trainer:
    """Train to `cfg.epochs` epochs, writing after every epoch: checkpoints/last.pt (all state,
    for --resume), best.pt (the best epoch's policy), policy.pt (the last epoch's policy),
    train.csv and TensorBoard events under tb/."""
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    out = Path(out)
    last = out / "checkpoints" / "last.pt"
    if last.exists() and not resume:
        raise UsageError(f"{out} already holds a training run; pass --resume to continue it, "
                         "or choose another --out")
    if resume and not last.exists():
        raise UsageError(f"--resume: no checkpoint at {last}")
    trainer = Trainer(cfg, scenario_cfg, sac_cfg, out)
    if resume:
        trainer.load_state(checkpoint.load(last, cfg.method), last)
    steps = round(cfg.episode_length / LOWER_DT)
    writer = SummaryWriter(str(out / "tb"))
    try:
        while trainer.epoch < cfg.epochs:
            with tqdm(total=steps, desc=f"{cfg.method} epoch {trainer.epoch + 1}/{cfg.epochs}",
                      unit="step", disable=not progress, mininterval=1.0) as bar:
                row = trainer.run_epoch(bar)
            for key, value in row.items():
                if "/" in key:
                    writer.add_scalar(key, value, trainer.epoch)
            writer.flush()
            if trainer.is_better(row):
                checkpoint.save(out / "best.pt", trainer.policy({"epoch": trainer.epoch,
                                                                 "log": row}))
            checkpoint.save(out / "policy.pt", trainer.policy({"epoch": trainer.epoch,
                                                               "log": row}))
            checkpoint.save(last, trainer.state())
            atomic_write_text(out / "train.csv", history_csv(cfg.method, trainer.history))
            if not progress:
                print(f"epoch {trainer.epoch}/{cfg.epochs}: C={row['sim/collisions_per_h']:.1f}"
                      f"/h t_cross={row['sim/t_cross_s']:.2f} s "
                      f"({row['wall_s']:.0f} s wall)", flush=True)
    finally:
        writer.close()
    return trainer


def trained_policy(out: Path) -> Path:
    """The policy a training folder offers: its best epoch's, or the last epoch's while no
    epoch has learned yet."""
    best = Path(out) / "best.pt"
    return best if best.is_file() else Path(out) / "policy.pt"
