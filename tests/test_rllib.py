"""RLlib on the intersection (the optional extra `.[rllib]`; skipped without it): RLlib's own
environment checks, agents that come and go, and PPO trained by the example and judged by
`harl-aim evaluate --method rllib`."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray.rllib.env.multi_agent_env", reason="the RLlib extra is not installed")

from harl_aim.env import rllib_env

pytestmark = pytest.mark.sumo
ROOT = Path(__file__).resolve().parents[1]
SMALL = {"flow": 900.0, "hv_share": 0.3, "episode_length": 40.0, "warmup": 20.0}


def test_rllib_checks_pass_and_agents_follow_the_environment():
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    env = rllib_env(SMALL)
    try:
        check_multiagent_environments(env)
        obs, _ = env.reset(seed=5)
        assert set(obs) == set(env.agents) and set(env.agents) <= set(env.possible_agents)
        seen, finished, steps = set(obs), set(), 0
        while True:
            actions = {a: env.get_action_space(a).sample() for a in obs}
            obs, rewards, terminateds, truncateds, _ = env.step(actions)
            steps += 1
            assert set(rewards) <= set(env.agents) and set(obs) <= set(env.agents)
            assert terminateds["__all__"] is False
            finished |= {a for a, t in terminateds.items() if t and a != "__all__"}
            seen |= set(obs)
            for a, o in obs.items():
                assert env.get_observation_space(a).contains(o)
            if truncateds["__all__"]:
                break
        assert steps == 80 and finished and seen - finished  # 40 s in steps of 0.5 s
        # a reset without a seed draws the next demand
        first = env.env.process.scenario.demand.depart.copy()
        env.reset()
        assert not np.array_equal(first, env.env.process.scenario.demand.depart)
        assert np.isclose(env.state().shape[0], env.env.state_space.shape[0])
    finally:
        env.close()


@pytest.mark.slow
def test_ppo_two_iterations_then_evaluate_the_saved_policy(tmp_path):
    out = tmp_path / "ppo"
    train = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "rllib_ppo.py"), "--out", str(out),
         "--iterations", "2", "--episode-length", "40", "--batch", "300",
         "--env-runners", "0", "--flow", "900", "--hv-share", "0.3"],
        capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert train.returncode == 0, train.stderr[-2000:]
    assert "iteration 2:" in train.stdout and (out / "harl_aim_env.json").is_file()
    ev = subprocess.run(  # a relative --policy, as a user types it
        [sys.executable, "-m", "harl_aim.cli", "evaluate", "--method", "rllib", "--policy",
         "ppo", "--flow", "900", "--hv-share", "0.3", "--duration", "60", "--warmup", "20",
         "--out", str(tmp_path / "ev")], capture_output=True, text=True, timeout=600,
        cwd=tmp_path)
    assert ev.returncode == 0, ev.stderr[-2000:]
    metrics = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert metrics["method"] == "rllib" and metrics["vehicles_measured"] > 0
    config = json.loads((tmp_path / "ev" / "config.json").read_text())
    assert config["policy"]["path"] == "ppo" and config["policy"]["sha256"] != "missing"
    # a policy of another layout is one line and exit 2
    from harl_aim.scenario.examples import t_junction

    net = t_junction(tmp_path / "net")
    bad = subprocess.run(
        [sys.executable, "-m", "harl_aim.cli", "evaluate", "--method", "rllib", "--policy",
         str(out), "--net", str(net), "--duration", "20", "--out", str(tmp_path / "bad")],
        capture_output=True, text=True, timeout=600)
    lines = [line for line in bad.stderr.splitlines() if line.startswith("harl-aim:")]
    assert bad.returncode == 2 and len(lines) == 1 and "another junction layout" in lines[0]
    assert not (tmp_path / "bad").exists()
