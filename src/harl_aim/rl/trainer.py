"""The trainer of the learned methods (HARL's four SAC agents at two time scales, and the
single-level SAC baseline): SUMO episodes, one replay memory per agent filled from every CAV it
controls, random actions until the start time of learning, `updates_per_step` updates of every
agent per lower decision step, and an atomic checkpoint after every epoch.

One epoch is one episode per simulation worker: a fresh Poisson demand (seed * 1000 + the
episode's number), `warmup` seconds without control, then `episode_length` seconds in which
every CAV in the control zone or the junction is driven by the agents, through the method's
decision process and the same rollout driver that evaluation and the PettingZoo environment use.
The episode's traffic is measured by the evaluation's own Recorder and summary, so the logged C,
t_cross, std_t and F mean what they mean in a table.

Where the episodes run (rl/collect.py): with `workers=0` in this process, one decision at a
time, each followed by its updates (the reference: deterministic, and what the tests pin down);
with `workers=N`, in N Ray workers, each on a core of its own, in chunks of `CHUNK_DECISIONS`
decisions. The trainer then learns from one round of chunks while the workers simulate the next
with the weights of the round before (at most two chunks old), and still makes exactly
`updates_per_step` updates per decision, so the learning is the same kind; only the actions
lag the weights a little.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import dataclasses
import hashlib
import io
import math
import os
import shutil
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from harl_aim.errors import UsageError
from harl_aim.io import atomic_write_text
from harl_aim.rl import checkpoint
from harl_aim.rl.buffers import ReplayBuffer
from harl_aim.rl.collect import Chunk, Collector
from harl_aim.rl.config import SACConfig, TrainConfig
from harl_aim.rl.process import learned_method
from harl_aim.rl.rollout import Shield
from harl_aim.rl.sac import SAC
from harl_aim.scenario import ScenarioConfig

CHUNK_DECISIONS = 10
"""Decisions a worker simulates per round (5 s): long enough that a round's Ray calls and its
weights (a few MB) cost little beside its updates, short enough that actions lag little."""


LOG_FIELDS = ["epoch", "sim_time_s", "wall_s", "decisions", "sim/flow", "sim/hv_share",
              "sim/collisions_per_h",
              "sim/t_cross_s", "sim/std_t_s", "sim/fuel_ml", "sim/throughput_veh_h",
              "sim/cavs", "sim/deadlocked", "time/sim_s_per_wall_s", "time/updates_per_s"]
EVAL_FIELDS = ["sim/collisions_per_h", "sim/t_cross_s", "sim/throughput_veh_h", "sim/deadlocked"]
"""The figures of an evaluation (`TrainConfig.eval_every`) the log keeps, as eval/..., the means
over its episodes; empty in an epoch without one."""
AGENT_LOG = ["episode_reward", "transitions", "qf_loss", "vf_loss", "actor_loss", "alpha",
             "alpha_loss", "imitation_loss"]
"""Per agent, the episode's figures and the updates' means (imitation_loss: with
`SACConfig.imitate` only, else empty)."""


def log_fields(method: str) -> list[str]:
    return LOG_FIELDS + [_eval_key(k) for k in EVAL_FIELDS] + \
        [f"train/agent{a}/{name}" for a in learned_method(method).agents for name in AGENT_LOG]


def _eval_key(key: str) -> str:
    return "eval/" + key.removeprefix("sim/")


class Trainer:
    def __init__(self, cfg: TrainConfig, scenario_cfg: ScenarioConfig,
                 sac_cfg: SACConfig, out: Path, workers: int = 0,
                 address: str | None = None, device: str = "cpu",
                 net_file: Path | None = None, demand_file: Path | None = None,
                 shield: Callable[[], Shield] | None = None) -> None:
        self.cfg, self.scenario_cfg, self.sac_cfg, self.out = cfg, scenario_cfg, sac_cfg, out
        self.shield = shield
        self.net_file = Path(net_file) if net_file else None
        self.demand_file = Path(demand_file) if demand_file else None
        self.workers, self.address = workers, address
        if workers and not address:  # the learner takes the cores the local workers leave
            torch.set_num_threads(max(1, (os.cpu_count() or 1) - workers))
        self.process_class = learned_method(cfg.method)
        self.agents_of = self.process_class.agents
        self.local = Collector(cfg, scenario_cfg, None, folder=out, net_file=self.net_file,
                               demand_file=self.demand_file, shield=shield)
        self.scenario = self.local.scenario_of(1)
        process = self.local.process(self.scenario)
        self.period = process.period
        """Simulated time of one decision [s]."""
        self.obs_dims = process.obs_dims()
        # the agents' networks as one group (rl/sac.py): member i is agent agents_of[i]
        bounds = np.array([process.action_bounds(a) for a in self.agents_of], dtype=np.float32)
        self.learner = SAC([self.obs_dims[a] for a in self.agents_of], bounds[:, :1],
                           bounds[:, 1:], sac_cfg, seed=cfg.seed * 10, device=device)
        self.local.actor = self.learner.actor
        # float16: the observations lie in [-1, 1]; 500,000 float32 pairs of 1,600 inputs
        # would take 6.5 GB per agent
        self.memories = {a: ReplayBuffer(sac_cfg.buffer_size, self.obs_dims[a], 1,
                                         seed=cfg.seed * 10 + a, obs_dtype=np.float16)
                         for a in self.agents_of}
        self.recent: list[dict[str, float]] = []
        """The last `cfg.round_size` episodes' figures, oldest first."""
        self.evaluator: Collector | None = None
        """Runs the evaluation episodes (`TrainConfig.eval_every`), in a folder of its own."""
        self.evaluation: list[dict[str, float]] = []
        """The last epoch's evaluation episodes' figures (none: it had no evaluation)."""
        self.pool: list[Any] = []
        """The Ray workers' collectors, started at the first epoch that needs them."""
        self.epoch = 0
        self.decisions = 0
        self.history: list[dict[str, float]] = []
        self.best: dict[str, float] | None = None
        self.seconds: dict[str, float] = defaultdict(float)
        """Wall time by part (sumo, observe, inference, update, and with workers `wait`: the
        learner idle for their chunks) [s]; the workers' parts run beside the learner's."""

    # -- the configuration a checkpoint must match -------------------------------------------
    def settings(self) -> dict[str, Any]:
        train = dataclasses.asdict(self.cfg)
        for key in ("epochs", "checkpoint_every"):  # a resumed run may change these
            train.pop(key)
        def digest(path: Path | None) -> str | None:
            return None if path is None else hashlib.sha256(path.read_bytes()).hexdigest()[:16]

        return {"train": train, "scenario": {**dataclasses.asdict(self.scenario_cfg),
                                             "net": digest(self.net_file),
                                             "demand": digest(self.demand_file),
                                             **({"nets": [digest(n) for n in self.cfg.nets]}
                                                if self.cfg.nets else {})},
                "sac": dataclasses.asdict(self.sac_cfg)}

    def updates(self) -> int:
        """Gradient updates so far, of all agents together."""
        return self.learner.updates * len(self.agents_of)

    # -- one epoch ------------------------------------------------------------------------------
    def _exploring(self) -> bool:
        """Random actions: the start time of learning is not reached."""
        return self.decisions * self.period < self.cfg.learning_starts

    def _absorb(self, chunk: Chunk, stats: dict[str, Any]) -> None:
        for a, rows in chunk.transitions.items():
            self.memories[a].add(*rows)
            stats["added"][a] += len(rows[2])
        for a, returns in chunk.returns.items():
            stats["returns"][a].append(returns)
        for part, seconds in chunk.seconds.items():
            self.seconds[part] += seconds
        if chunk.summary is not None:
            stats["summaries"].append(chunk.summary)

    def _learn(self, decisions: int, stats: dict[str, Any]) -> None:
        """The updates owed for `decisions` more decisions: `updates_per_step` each, once the
        start time of learning is past and every memory holds a batch."""
        before = self.decisions
        self.decisions += decisions
        size = self.sac_cfg.batch_size
        due = sum(1 for d in range(before + 1, self.decisions + 1)
                  if d * self.period >= self.cfg.learning_starts)
        if not due or any(len(memory) < size for memory in self.memories.values()):
            return  # the agents learn together, once every memory holds a batch
        started = time.perf_counter()
        sums, counts = stats["sums"], stats["counts"]
        for _ in range(due * self.cfg.updates_per_step):
            logs = self.learner.update_group([self.memories[a].sample(size, as_stored=True)
                                              for a in self.agents_of])
            for name, values in logs.items():
                for a, value in zip(self.agents_of, values.tolist()):
                    key = f"train/agent{a}/{name.removeprefix('train/')}"
                    sums[key] += value
                    counts[key] += 1
        self.seconds["update"] += time.perf_counter() - started

    def _epoch_here(self, epoch: int, stats: dict[str, Any], progress: Any) -> None:
        self.local.start(epoch)
        try:
            while True:
                chunk = self.local.collect(1, self._exploring())
                self._absorb(chunk, stats)
                self._learn(chunk.decisions, stats)
                _show(progress, chunk)
                if chunk.summary is not None:
                    return
        finally:
            self.local.close()

    def _epoch_on_workers(self, epoch: int, stats: dict[str, Any], progress: Any) -> None:
        import ray

        if not self.pool:
            self.pool = start_pool(self, self.workers, self.address)
        n = len(self.pool)
        ray.get([w.start.remote((epoch - 1) * n + i + 1) for i, w in enumerate(self.pool)])
        live = list(self.pool)
        refs = self._submit(ray, live)
        while refs:
            waited = time.perf_counter()
            chunks = ray.get(refs)  # in the workers' order: the same rounds every time
            self.seconds["wait"] += time.perf_counter() - waited
            for chunk in chunks:
                self._absorb(chunk, stats)
            live = [w for w, chunk in zip(live, chunks) if chunk.summary is None]
            refs = self._submit(ray, live)  # the next round runs while this one is learned
            self._learn(sum(chunk.decisions for chunk in chunks), stats)
            _show(progress, chunks[0], sum(chunk.decisions for chunk in chunks) / n)

    def _submit(self, ray: Any, workers: list[Any]) -> list[Any]:
        if not workers:
            return []
        weights = ray.put({k: v.detach().cpu().clone() for k, v in
                           self.learner.actor.state_dict().items()})
        explore = self._exploring()
        return [w.collect_with.remote(weights, CHUNK_DECISIONS, explore) for w in workers]

    def run_epoch(self, progress: Any = None) -> dict[str, float]:
        """Train one epoch and return its log row."""
        cfg = self.cfg
        epoch = self.epoch + 1
        started = time.perf_counter()
        stats: dict[str, Any] = {"sums": defaultdict(float), "counts": defaultdict(int),
                                 "added": dict.fromkeys(self.agents_of, 0),
                                 "returns": {a: [] for a in self.agents_of}, "summaries": []}
        updates_before = self.updates()
        if self.workers:
            self._epoch_on_workers(epoch, stats, progress)
        else:
            self._epoch_here(epoch, stats, progress)
        wall = time.perf_counter() - started
        episodes = stats["summaries"]
        self.recent = (self.recent + episodes)[-cfg.round_size:]
        row: dict[str, float] = {
            "epoch": epoch, "sim_time_s": self.decisions * self.period, "wall_s": wall,
            "decisions": self.decisions,
            **{k: _finite_mean([e[k] for e in episodes]) for k in episodes[0]},
            "time/sim_s_per_wall_s": len(episodes) * (cfg.episode_length + cfg.warmup) / wall,
            "time/updates_per_s": (self.updates() - updates_before) / wall}
        sums, counts = stats["sums"], stats["counts"]
        for a in self.agents_of:
            returns = stats["returns"][a]
            done = np.concatenate(returns) if returns else np.zeros(0)
            row[f"train/agent{a}/episode_reward"] = float(np.mean(done)) if len(done) else math.nan
            row[f"train/agent{a}/transitions"] = stats["added"][a]
            for name in AGENT_LOG[2:]:
                key = f"train/agent{a}/{name}"
                row[key] = sums[key] / counts[key] if counts[key] else math.nan
        self.evaluation = self.evaluate() if self._evaluates(epoch) else []
        for key in EVAL_FIELDS:
            row[_eval_key(key)] = (_finite_mean([e[key] for e in self.evaluation])
                                   if self.evaluation else math.nan)
        self.epoch = epoch
        self.history.append(row)
        return row

    def _evaluates(self, epoch: int) -> bool:
        """Epoch `epoch` ends with an evaluation: one is due and the policies have learned."""
        every = self.cfg.eval_every
        return bool(every) and epoch % every == 0 and not self._exploring() and \
            self.learner.updates > 0

    def evaluate(self) -> list[dict[str, float]]:
        """One evaluation episode per scenario of the mix (and net of `mix_nets`), in this
        process, with the learner's actors as they are now: their figures, as a training
        episode's (rl/collect.py, `Collector.evaluate`)."""
        started = time.perf_counter()
        if self.evaluator is None:
            self.evaluator = Collector(self.cfg, self.scenario_cfg, self.learner.actor,
                                       folder=Path(tempfile.mkdtemp(prefix="harl-eval-")),
                                       net_file=self.net_file, demand_file=self.demand_file,
                                       shield=self.shield)
        episodes = [self.evaluator.evaluate(n) for n in range(1, self.cfg.round_size + 1)]
        self.seconds["evaluate"] += time.perf_counter() - started
        return episodes

    def close(self) -> None:
        """Stop the workers (and the local Ray cluster they run on), and remove the
        evaluation episodes' scratch folder."""
        if self.evaluator is not None:
            shutil.rmtree(self.evaluator.folder, ignore_errors=True)
            self.evaluator = None
        if self.pool:
            import ray

            # each worker's scratch folder goes before the worker does (a worker killed by
            # the shutdown cleans up nothing: every `train --workers` left one in /tmp)
            with contextlib.suppress(Exception):  # a dead worker leaves its folder, no more
                ray.get([w.discard.remote() for w in self.pool], timeout=60)
            self.pool = []
            ray.shutdown()

    # -- checkpoints ----------------------------------------------------------------------------
    def is_better(self, row: dict[str, float]) -> bool:
        """The best epoch by `epoch_rank` (epochs with random actions only do not count): of its
        evaluation episodes when the run has them (`TrainConfig.eval_every`; an epoch without
        one does not count), else of its training episodes. Training over a mix of flows and
        HV shares (and nets), the figures are the means over the last episodes that hold each
        of the mix's scenarios once, so that epochs are compared on the same traffic."""
        if self.decisions * self.period <= self.cfg.learning_starts:
            return False
        window = ranked_episodes(self.cfg, self.recent, self.evaluation)
        if window is None:
            return False
        key = epoch_rank(window)
        # a best from before the deadlock flag is not known to have moved: it counts as locked
        if self.best is None or key < (self.best.get("key/deadlocked", 1.0),
                                       self.best["key/collisions_per_h"],
                                       self.best["key/t_cross_s"]):
            self.best = {**row, "key/deadlocked": key[0], "key/collisions_per_h": key[1],
                         "key/t_cross_s": key[2]}
            return True
        return False

    def policy(self, info: dict[str, Any]) -> dict[str, Any]:
        return checkpoint.policy_data(self.local.process(self.scenario),
                                      {a: self.learner.export_actor(i)
                                       for i, a in enumerate(self.agents_of)},
                                      self.sac_cfg.hidden, {**self.settings(), **info})

    def state(self) -> dict[str, Any]:
        return {**self.policy({"epoch": self.epoch}), "settings": self.settings(),
                "epoch": self.epoch, "decisions": self.decisions, "history": self.history,
                "best": self.best, "recent": self.recent, "seconds": dict(self.seconds),
                "learner": self.learner.state(),
                "memories": {str(a): m.state() for a, m in self.memories.items()},
                "torch_rng": torch.get_rng_state()}

    def load_state(self, data: dict[str, Any], source: Path) -> None:
        # a setting added after the checkpoint was written had its default then
        theirs, ours = data.get("settings") or {}, self.settings()
        added = {"train": dataclasses.asdict(TrainConfig()),
                 "sac": dataclasses.asdict(SACConfig())}
        theirs = {part: {**{k: v for k, v in added.get(part, {}).items() if k in ours[part]},
                         **(theirs.get(part) or {})} for part in ours}
        if theirs != ours:
            diff = sorted(f"{part}.{k}" for part in ours for k in ours[part]
                          if theirs[part].get(k) != ours[part][k])
            raise UsageError(f"checkpoint {source} was trained with other settings "
                             f"({', '.join(diff) or 'unknown'}); resume with the same flags")
        try:
            self.learner.load_state(data["learner"])
            for a in self.agents_of:
                self.memories[a].load_state(data["memories"][str(a)])
            torch.set_rng_state(data["torch_rng"])
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise UsageError(f"checkpoint {source} is incomplete or incompatible "
                             f"({str(exc).splitlines()[0][:120]})") from None
        self.epoch, self.decisions = int(data["epoch"]), int(data["decisions"])
        self.history, self.best = list(data["history"]), data["best"]
        self.recent = list(data["recent"])
        self.seconds = defaultdict(float, data["seconds"])


def _show(progress: Any, chunk: Chunk, decisions: float | None = None) -> None:
    """The progress bar: the decisions of one episode (the first worker's), its time and
    collisions so far."""
    if progress is not None:
        progress.update(chunk.decisions if decisions is None else decisions)
        progress.set_postfix_str(f"t={chunk.time:.0f}s C={chunk.collisions}", refresh=False)


def ranked_episodes(cfg: TrainConfig, recent: list[dict[str, float]],
                    evaluation: list[dict[str, float]]) -> list[dict[str, float]] | None:
    """The episodes an epoch is ranked by: its evaluation episodes when the run has them, else
    the last training episodes that hold one round of the mix (every flow and HV share on
    every net of `mix_nets` once); None while the epoch has no evaluation or no full round has
    been trained yet."""
    if cfg.eval_every:
        return evaluation or None
    window = recent[-cfg.round_size:]
    return window if len(window) == cfg.round_size else None


def epoch_rank(episodes: list[dict[str, float]]) -> tuple[float, float, float]:
    """How an epoch's episodes rank, lowest first: the share of them that deadlocked, then
    their collisions per hour, then their mean t_cross. A deadlocked episode has few collisions
    and a short t_cross, because almost nothing crosses; ranked by those two alone it would win
    (the shipped `harl` policy was chosen so: its epoch passed 18 veh/h). An episode logged
    before the deadlock flag counts as deadlocked."""
    locked = [e.get("sim/deadlocked", math.nan) for e in episodes]
    return (float(np.mean([1.0 if math.isnan(x) else x for x in locked])),
            _finite_mean([e["sim/collisions_per_h"] for e in episodes]),
            _or_inf(_finite_mean([e["sim/t_cross_s"] for e in episodes])))


def _finite_mean(values: list[float]) -> float:
    """The mean over workers' episodes of a figure, NaN where none has it (no t_cross)."""
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def start_pool(trainer: Trainer, workers: int, address: str | None) -> list[Any]:
    """`workers` Ray actors, each a `Collector` on a CPU of its own, on a local cluster or the
    one at `address`."""
    from harl_aim.cluster import init_ray

    ray = init_ray(workers, address)
    remote = ray.remote(num_cpus=1, max_restarts=0)(RemoteCollector)
    actor = copy.deepcopy(trainer.learner.actor).cpu()  # the workers act on their CPU
    files = {name: path.read_bytes() for name, path in
             (("net", trainer.net_file), ("demand", trainer.demand_file)) if path is not None}
    return [remote.remote(trainer.cfg, trainer.scenario_cfg, actor, files, trainer.shield)
            for _ in range(workers)]


class RemoteCollector(Collector):
    """A `Collector` in a Ray worker: its own scratch folder, its own copy of the actors and of
    the user's files (`files`: "net" and "demand" bytes; the worker may be on another
    machine)."""

    def __init__(self, cfg: TrainConfig, scenario_cfg: ScenarioConfig, actor: Any,
                 files: dict[str, bytes], shield: Callable[[], Shield] | None = None) -> None:
        # one thread: SUMO and the small forward passes gain nothing from more, and a second
        # busy-waiting OpenMP thread would slow the learner on the next core
        torch.set_num_threads(1)
        super().__init__(cfg, scenario_cfg, actor, shield=shield)
        if "net" in files:
            self.net_file = self.folder / "user.net.xml"
            self.net_file.write_bytes(files["net"])
        if "demand" in files:
            self.demand_file = self.folder / "demand.csv"
            self.demand_file.write_bytes(files["demand"])

    def collect_with(self, weights: dict[str, torch.Tensor], decisions: int,
                     explore: bool) -> Chunk:
        self.set_weights(weights)
        return self.collect(decisions, explore)

    def discard(self) -> None:
        """End the episode and remove this worker's scratch folder: the trainer's last call."""
        self.close()
        shutil.rmtree(self.folder, ignore_errors=True)


def _or_inf(x: float) -> float:
    return math.inf if math.isnan(x) else x


def history_csv(method: str, history: list[dict[str, float]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=log_fields(method), lineterminator="\n")
    writer.writeheader()
    writer.writerows(history)
    return buf.getvalue()


def train(cfg: TrainConfig, scenario_cfg: ScenarioConfig, sac_cfg: SACConfig, out: Path, *,
          resume: bool = False, progress: bool = True, workers: int = 0,
          address: str | None = None, device: str = "cpu",
          net_file: Path | None = None, demand_file: Path | None = None,
          shield: Callable[[], Shield] | None = None) -> Trainer:
    """Train to `cfg.epochs` epochs, writing after every epoch: checkpoints/last.pt (all state,
    for --resume), best.pt (the best epoch's policy), policy.pt (the last epoch's policy),
    train.csv and TensorBoard events under tb/. `workers`: simulation workers on Ray (0: the
    episodes run in this process), on the cluster at `address` if given; `device`: where the
    networks learn (cpu, or cuda for a GPU); `net_file`, `demand_file`: a user's net and
    flows per turn to train on; `shield`: makes the safety layer `cfg.shield` trains behind
    (`harl_aim.control.shield.ShieldCore`; a class, so Ray workers can be sent it)."""
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    out = Path(out)
    last = out / "checkpoints" / "last.pt"
    if (last.exists() or (out / "policy.pt").exists()) and not resume:
        raise UsageError(f"{out} already holds a training run; pass --resume to continue it, "
                         "or choose another --out")
    if resume and not last.exists():
        raise UsageError(f"--resume: no checkpoint at {last}")
    fresh = not out.exists() or not any(out.iterdir())
    try:
        trainer = Trainer(cfg, scenario_cfg, sac_cfg, out, workers=workers, address=address,
                          device=device, net_file=net_file, demand_file=demand_file,
                          shield=shield)
        if resume:
            trainer.load_state(checkpoint.load(last, cfg.method), last)
    except BaseException:
        _forget(out, fresh, last)
        raise
    steps = round(cfg.episode_length / trainer.period)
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
            if trainer.epoch % cfg.checkpoint_every == 0 or trainer.epoch >= cfg.epochs:
                checkpoint.save(last, trainer.state())
            atomic_write_text(out / "train.csv", history_csv(cfg.method, trainer.history))
            if not progress:
                print(f"epoch {trainer.epoch}/{cfg.epochs}: {epoch_figures(row, 'sim/')} "
                      f"({row['wall_s']:.0f} s wall)"
                      + (f"; evaluation: {epoch_figures(row, 'eval/')}" if trainer.evaluation
                         else ""), flush=True)
    except BaseException:  # Ctrl-C or a fault: the completed epochs' files stay as written
        writer.close()
        trainer.close()
        _forget(out, fresh, last)
        raise
    writer.close()
    trainer.close()
    return trainer


def epoch_figures(row: dict[str, float], prefix: str) -> str:
    """An epoch's C, t_cross and throughput, of its training episodes (`sim/`) or of its
    evaluation (`eval/`), and whether they locked (for an evaluation: the share that did)."""
    locked = row.get(f"{prefix}deadlocked", 0.0)  # a row from before the flag has none
    return (f"C={row[f'{prefix}collisions_per_h']:.1f}/h t_cross={row[f'{prefix}t_cross_s']:.2f}"
            f" s {row[f'{prefix}throughput_veh_h']:.0f} veh/h"
            + ("" if not locked or math.isnan(locked) else " (deadlocked)" if locked == 1 else
               f" ({locked:.0%} deadlocked)"))


def _forget(out: Path, fresh: bool, last: Path) -> None:
    """A training stopped before its first epoch was saved leaves no folder behind (a folder
    that was there before, or one with a saved epoch, stays)."""
    if fresh and not last.exists() and not (out / "policy.pt").exists():
        shutil.rmtree(out, ignore_errors=True)


def trained_policy(out: Path) -> Path:
    """The policy a training folder offers: its best epoch's, or the last epoch's while no
    epoch has learned yet."""
    best = Path(out) / "best.pt"
    return best if best.is_file() else Path(out) / "policy.pt"
