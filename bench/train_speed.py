"""Speed of HARL training at 900 veh/lane/h on this machine: simulated seconds per wall second,
gradient updates per second (all four agents together), and where the time goes (SUMO with
the metrics recorder, building decisions: reservation table and observations, policy
inference, gradient updates, the rest: transitions, memories, bookkeeping).

The training runs exactly as `harl-aim train` does, with Table 3's settings (batch 256,
one update per agent and lower step), after a short random phase so the memories hold a
batch; one epoch of `--episode-length` simulated seconds, no checkpoint written. The last
line is `sim_s_per_wall_s=<value>`.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from harl_aim.rl.config import SACConfig, TrainConfig
from harl_aim.rl.trainer import Trainer
from harl_aim.scenario import ScenarioConfig


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--episode-length", type=float, default=600.0,
                   help="controlled simulated time [s]")
    p.add_argument("--method", default="harl", help="harl or sac")
    p.add_argument("--flow", type=float, default=900.0, help="[veh/lane/h]")
    args = p.parse_args()
    cfg = TrainConfig(method=args.method, epochs=1, episode_length=args.episode_length,
                      warmup=60.0, learning_starts=30.0, seed=7)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg, ScenarioConfig(flow=args.flow), SACConfig(), Path(tmp))
        started = time.perf_counter()
        row = trainer.run_epoch()
        wall = time.perf_counter() - started
    parts = dict(trainer.seconds)
    parts["other"] = wall - sum(parts.values())
    simulated = cfg.warmup + cfg.episode_length
    updates = sum(agent.updates for agent in trainer.agents.values())
    print(f"{args.method} at {args.flow:g} veh/lane/h: {simulated:g} s simulated "
          f"({cfg.warmup:g} s uncontrolled warm-up) in {wall:.1f} s wall, "
          f"{int(row['decisions'])} lower steps, {updates} gradient updates, "
          f"{sum(int(row[f'train/agent{a}/transitions']) for a in trainer.agents_of)} "
          "transitions")
    for name in ("sumo", "observe", "inference", "update", "other"):
        print(f"  {name:<10} {parts[name]:7.1f} s  {100 * parts[name] / wall:5.1f} %")
    print(f"updates_per_s={updates / wall:.1f}")
    print(f"sim_s_per_wall_s={simulated / wall:.2f}")


if __name__ == "__main__":
    main()
