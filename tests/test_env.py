"""The PettingZoo environment: PettingZoo's own API and seed tests, and its agents' life."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from harl_aim.env import parallel_env

pytestmark = pytest.mark.sumo

SMALL = {"flow": 900.0, "hv_share": 0.3, "episode_length": 40.0, "warmup": 20.0}


def test_pettingzoo_parallel_api():
    env = parallel_env(**SMALL)
    try:
        parallel_api_test(env, num_cycles=100)
    finally:
        env.close()


def test_pettingzoo_parallel_api_on_a_t_junction(tmp_path):
    from harl_aim.scenario.examples import t_junction

    env = parallel_env(**SMALL, net=t_junction(tmp_path / "net"))
    try:
        parallel_api_test(env, num_cycles=100)
        env.reset(seed=1)
        assert env.process.scenario.net.movements and len(env.process.scenario.net.movements) == 6
    finally:
        env.close()


def test_pettingzoo_parallel_seed():
    parallel_seed_test(lambda: parallel_env(**SMALL), num_cycles=100)


def test_defaults_and_agents_that_come_and_go():
    env = parallel_env()  # no arguments needed
    try:
        obs, _ = env.reset(seed=2)
        first = set(env.agents)
        assert first and all(obs[a].shape == env.observation_space(a).shape for a in first)
        seen, left = set(first), set()
        for _ in range(60):
            actions = {a: np.array([0.5], dtype=np.float32) for a in env.agents}
            obs, rewards, term, _, _ = env.step(actions)
            assert set(rewards) >= set(env.agents)
            left |= {a for a in term if term[a]}
            seen |= set(env.agents)
            for a in env.agents:
                assert env.observation_space(a).contains(obs[a])
        assert seen - first, "new CAVs became agents"
        assert left, "agents left when they crossed the junction"
        assert not (left & set(env.agents)), "a finished agent never comes back"
        assert set(env.agents) <= set(env.possible_agents)
    finally:
        env.close()
