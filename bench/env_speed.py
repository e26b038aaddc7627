"""Speed of the PettingZoo environment with random actions against the bare simulation layer
on the same scenario: steps per second, agent-steps per second and simulated seconds per wall
second of `harl_aim.env.parallel_env()` at each flow, and the same episode through
`Simulation` alone (snapshots every SUMO step, nobody controlled). Both run the same demand,
seed and length, one after the other, alternating which goes first over the repeats; the last
line is `env_ratio=<median over flows and repeats of env / bare simulated s per wall s>`
(issue 15's target: at least 0.5).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from harl_aim.env import parallel_env
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.sim.simulation import Simulation


def env_run(flow: float, hv_share: float, length: float, warmup: float, seed: int
            ) -> tuple[float, int, int]:
    """(wall s, env steps, agent-steps) of one episode with uniformly random actions."""
    env = parallel_env(flow=flow, hv_share=hv_share, episode_length=length, warmup=warmup,
                       seed=seed)
    rng = np.random.default_rng(seed)
    started = time.perf_counter()
    try:
        env.reset(seed=seed)
        steps = agent_steps = 0
        while env.agents:
            low, high = env.action_space(env.agents[0]).low, env.action_space(env.agents[0]).high
            actions = {a: rng.uniform(low, high).astype(np.float32) for a in env.agents}
            env.step(actions)
            steps += 1
            agent_steps += len(actions)
    finally:
        env.close()
    return time.perf_counter() - started, steps, agent_steps


def bare_run(flow: float, hv_share: float, length: float, warmup: float, seed: int) -> float:
    """Wall s of the same episode through the simulation layer, nobody controlled."""
    with tempfile.TemporaryDirectory() as tmp:
        end = warmup + length
        sc = build_scenario(ScenarioConfig(flow=flow, hv_share=hv_share), Path(tmp),
                            end_time=end + 1.0, seed=seed)
        started = time.perf_counter()
        with Simulation(sc) as sim:
            for _ in range(round(end / sc.step_length)):
                sim.step()
        return time.perf_counter() - started


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--flows", default="450,1200", help="veh/lane/h (default 450,1200)")
    p.add_argument("--hv-share", type=float, default=0.5, help="(default 0.5)")
    p.add_argument("--length", type=float, default=300.0,
                   help="controlled simulated s per episode (default 300)")
    p.add_argument("--warmup", type=float, default=30.0, help="s without control (default 30)")
    p.add_argument("--repeats", type=int, default=2, help="episodes of each kind (default 2)")
    args = p.parse_args()
    ratios = []
    simulated = args.warmup + args.length
    for flow in (float(f) for f in args.flows.split(",")):
        for r in range(args.repeats):
            seed = 1 + r
            order = ("env", "bare") if r % 2 == 0 else ("bare", "env")
            result = {}
            for kind in order:
                if kind == "env":
                    result["env"] = env_run(flow, args.hv_share, args.length, args.warmup, seed)
                else:
                    result["bare"] = bare_run(flow, args.hv_share, args.length, args.warmup,
                                              seed)
            wall, steps, agent_steps = result["env"]
            ratio = (simulated / wall) / (simulated / result["bare"])
            ratios.append(ratio)
            print(f"flow {flow:g} veh/lane/h, HV share {args.hv_share:g}, seed {seed}: env "
                  f"{steps / wall:.0f} steps/s, {agent_steps / wall:.0f} agent-steps/s, "
                  f"{simulated / wall:.1f} sim s per wall s; bare "
                  f"{simulated / result['bare']:.1f} sim s per wall s; ratio {ratio:.2f}",
                  flush=True)
    print(f"env_ratio={statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
