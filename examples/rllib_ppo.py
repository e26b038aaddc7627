"""Train one PPO policy shared by every CAV with RLlib on the intersection, then judge it with
this project's metrics:

    pip install -e '.[rllib]'
    python examples/rllib_ppo.py --out runs/ppo-shared --minutes 30
    harl-aim evaluate --method rllib --policy runs/ppo-shared --flow 900 --out runs/ppo-eval

One progress line per iteration; after each, the checkpoint (RLlib's `algo.save()`, written
whole, then renamed into place) holds the policy and, in `harl_aim_env.json`, the environment's
settings, which `--method rllib` applies. The rewards are the project's (`--rewards`, default
`paper`, as `harl-aim train`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

POLICY_ID = "shared"
ENV_FILE = "harl_aim_env.json"


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="checkpoint folder")
    p.add_argument("--minutes", type=float, default=30.0, help="wall time to train [min]")
    p.add_argument("--iterations", type=int, default=10_000, help="at most this many")
    p.add_argument("--flow", type=float, default=900.0, help="[veh/lane/h]")
    p.add_argument("--hv-share", type=float, default=0.5)
    p.add_argument("--episode-length", type=float, default=300.0, help="[s] per episode")
    p.add_argument("--rewards", default="paper", help="paper or safety (rl/rewards.py)")
    p.add_argument("--env-runners", type=int, default=1, help="SUMO processes that sample")
    p.add_argument("--batch", type=int, default=4000,
                   help="environment steps (0.5 s each) sampled per iteration")
    p.add_argument("--seed", type=int, default=1)
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    ns = parse(argv)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from harl_aim.env.rllib import RLlibIntersectionEnv

    env_config = {"flow": ns.flow, "hv_share": ns.hv_share, "episode_length": ns.episode_length,
                  "warmup": 60.0, "seed": ns.seed, "rewards": ns.rewards}
    probe = RLlibIntersectionEnv(env_config)  # the spaces, and a bad setting fails here
    obs_space, act_space = probe.observation_space_shared, probe.action_space_shared
    probe.close()
    ray.init(num_cpus=ns.env_runners + 1, include_dashboard=False, log_to_driver=False)
    config = (
        PPOConfig()
        .environment(RLlibIntersectionEnv, env_config=env_config)
        # a batch of thousands of steps takes longer than RLlib's default wait of 60 s
        .env_runners(num_env_runners=ns.env_runners, num_envs_per_env_runner=1,
                     sample_timeout_s=3600.0)
        .multi_agent(policies={POLICY_ID},
                     policy_mapping_fn=lambda agent_id, episode, **kwargs: POLICY_ID)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={POLICY_ID: RLModuleSpec(
            observation_space=obs_space, action_space=act_space,
            model_config=DefaultModelConfig(fcnet_hiddens=[128, 128]))}))
        .training(train_batch_size_per_learner=ns.batch, minibatch_size=256, num_epochs=5,
                  lr=3e-4, gamma=0.99)
        .debugging(seed=ns.seed)
    )
    algo = config.build_algo()
    started = time.perf_counter()
    try:
        for iteration in range(1, ns.iterations + 1):
            result = algo.train()
            runners = result.get("env_runners", {})
            print(f"iteration {iteration}: {runners.get('num_env_steps_sampled_lifetime', 0)} "
                  f"env steps, return per episode "
                  f"{runners.get('episode_return_mean', float('nan')):.1f}, "
                  f"{time.perf_counter() - started:.0f} s wall", flush=True)
            save(algo, ns.out, env_config)
            if time.perf_counter() - started > ns.minutes * 60:
                break
    finally:
        algo.stop()
        ray.shutdown()
    print(f"policy: {ns.out} (harl-aim evaluate --method rllib --policy {ns.out})")
    return 0


def save(algo, out: Path, env_config: dict) -> None:
    """The checkpoint, written whole into a scratch folder and renamed into place."""
    from harl_aim.io import written_whole

    with written_whole(Path(out).resolve()) as scratch:
        algo.save(str(scratch))
        (scratch / ENV_FILE).write_text(json.dumps({"env_config": env_config,
                                                    "policy_id": POLICY_ID}, indent=2))


if __name__ == "__main__":
    sys.exit(main())
