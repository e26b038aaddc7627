"""Speed of HARL training at 900 veh/lane/h on this machine, in the steady state in which every
agent updates at every lower decision step: simulated seconds per wall second, gradient updates
per second (all four agents together), and where the time goes (SUMO with the metrics
recorder, building decisions: reservation table and observations, policy inference, gradient
updates, and with workers the learner's wait for their chunks).

The training runs as `harl-aim train` does, with Table 3's settings (batch 256, one update of
every agent per lower step) and train's defaults for the rest unless given. First epochs of
the policies' actions, not timed, fill the memories with at least a batch each (the learning
starts when every memory holds one); the next epoch, timed, learns at every decision. No checkpoint
is written. The last line is `sim_s_per_wall_s=<value>` of the timed epoch. OpenMP's wait
policy is left as the user's environment has it, as `harl-aim train` leaves it (docs/design.md,
"The learner on every core").

Before it, `ceiling` bounds what this CPU can give at these settings: the floating-point
operations of one update of the group (counted by torch's FlopCounterMode) at the rate of one
batched product of the first layers' shape on one thread, times every core, plus the core time
the epoch spent outside the updates (SUMO, observations, inference), per simulated second as
the headline counts them (the warm-up included). It assumes perfect use of every core, so a
figure above it cannot be measured here.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from pathlib import Path

from harl_aim.rl.config import SACConfig, TrainConfig
from harl_aim.rl.observations import LAYOUTS
from harl_aim.rl.sac import resolved_precision
from harl_aim.rl.trainer import Trainer
from harl_aim.scenario import ScenarioConfig


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--episode-length", type=float, default=600.0,
                   help="controlled simulated time of each epoch [s] (default 600)")
    p.add_argument("--method", default="harl", help="harl or sac")
    p.add_argument("--flow", type=float, default=900.0, help="[veh/lane/h] (default 900)")
    p.add_argument("--hv-share", type=float, default=ScenarioConfig.hv_share,
                   help=f"(default {ScenarioConfig.hv_share:g})")
    p.add_argument("--hidden", type=int, default=SACConfig.hidden,
                   help=f"units per hidden layer (default train's, {SACConfig.hidden})")
    p.add_argument("--precision", default=SACConfig.precision,
                   help=f"float32, bfloat16 or auto (default train's, {SACConfig.precision})")
    p.add_argument("--observation", default=TrainConfig.observation, choices=LAYOUTS,
                   help=f"the agents' view, as train's --observation (default "
                        f"{TrainConfig.observation})")
    p.add_argument("--workers", type=int, default=0,
                   help="simulation workers on Ray; 0: in the learner's process, with torch's "
                        "threads on every core, as `harl-aim train` runs by default (default 0)")
    args = p.parse_args()
    cfg = TrainConfig(method=args.method, episode_length=args.episode_length, warmup=60.0,
                      learning_starts=0.0, seed=7, observation=args.observation)
    sac = SACConfig(hidden=args.hidden, precision=args.precision)
    scenario = ScenarioConfig(flow=args.flow, hv_share=args.hv_share)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg, scenario, sac, Path(tmp), workers=args.workers)
        try:
            filled = 0
            while any(len(m) < sac.batch_size for m in trainer.memories.values()):
                trainer.run_epoch()  # untimed: until every memory holds a batch
                filled += 1
            trainer.seconds.clear()
            updates_before = trainer.updates()
            started = time.perf_counter()
            row = trainer.run_epoch()
            wall = time.perf_counter() - started
        finally:
            trainer.close()
    parts = dict(trainer.seconds)
    simulated = args.workers * (cfg.warmup + cfg.episode_length) if args.workers else \
        cfg.warmup + cfg.episode_length
    updates = trainer.updates() - updates_before
    where = f"{args.workers} worker(s) on Ray" if args.workers else "one process"
    print(f"{args.method} at {args.flow:g} veh/lane/h, HV share {args.hv_share:g}, "
          f"{args.observation} observations ({trainer.learner.n_obs} inputs), hidden "
          f"{args.hidden}, {resolved_precision(sac.precision)} precision, {where}, after "
          f"{filled} untimed epoch(s): {simulated:g} s simulated "
          f"({cfg.warmup:g} s uncontrolled warm-up per episode) in {wall:.1f} s wall, "
          f"{updates} gradient updates, "
          f"{sum(int(row[f'train/agent{a}/transitions']) for a in trainer.agents_of)} "
          "transitions")
    for name in ("sumo", "observe", "inference", "update", "wait"):
        if name in parts:
            print(f"  {name:<10} {parts[name]:7.1f} s  {100 * parts[name] / wall:5.1f} % of "
                  "the wall time")
    print(ceiling(trainer, sac, parts, simulated, updates))
    print(f"updates_per_s={updates / wall:.1f}")
    print(f"sim_s_per_wall_s={simulated / wall:.2f}")


def ceiling(trainer: Trainer, sac: SACConfig, parts: dict[str, float], simulated: float,
            updates: int) -> str:
    """The line bounding the simulated seconds per wall second on this CPU (module doc)."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    learner, members = trainer.learner, len(trainer.agents_of)
    batches = [trainer.memories[a].sample(sac.batch_size) for a in trainer.agents_of]
    with FlopCounterMode(display=False) as counter:
        learner.update_group(batches)
    flops = counter.get_total_flops()
    dtype = torch.bfloat16 if learner.bfloat16 else torch.float32
    x = torch.randn(members, sac.batch_size, learner.n_obs, dtype=dtype)
    w = torch.randn(members, learner.n_obs, sac.hidden, dtype=dtype)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.bmm(x, w)
        reps, started = 0, time.perf_counter()
        while time.perf_counter() - started < 1.0:
            torch.bmm(x, w)
            reps += 1
        rate = 2 * x.numel() * sac.hidden * reps / (time.perf_counter() - started)
    finally:
        torch.set_num_threads(threads)
    cores = os.cpu_count() or 1
    outside = sum(parts.get(name, 0.0) for name in ("sumo", "observe", "inference"))
    per_sim_s = updates / members / simulated * flops / rate + outside / simulated
    bound = cores / per_sim_s if per_sim_s > 0 else math.inf
    return (f"  ceiling    {bound:7.2f} sim s per wall s on {cores} core(s): "
            f"{flops / 1e9:.2f} GFLOP per update of the {members} agents at "
            f"{rate / 1e9:.1f} GFLOP/s per core ({dtype}), {updates / members / simulated:.2f} "
            f"updates per simulated s, plus {outside / simulated:.3f} core-s per simulated s "
            "outside the updates")


if __name__ == "__main__":
    main()
