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


def test_global_state_render_and_use_after_close(monkeypatch):
    from harl_aim.errors import UsageError

    env = parallel_env(**SMALL)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\) or state\(\)"):
        env.state()
    env.reset(seed=3)
    n_c, points = len(env.process.scenario.net.movements), env.process.scenario.conflicts.count
    horizon = env.process.config.reservation.horizon
    assert env.state_space.shape == (n_c * 9 * 6 + points * horizon,)
    states = [env.state()]
    for _ in range(10):
        env.step({a: env.action_space(a).sample() for a in env.agents})
        states.append(env.state())
    assert all(env.state_space.contains(s) for s in states)
    table = np.stack([s[n_c * 54:] for s in states])
    assert set(np.unique(table)) <= {0.0, 1.0} and table.any()  # M is 0/1 and not empty
    np.testing.assert_array_equal(states[-1][n_c * 54:].reshape(points, horizon),
                                  env.process.table.occupied)
    assert not np.array_equal(states[0], states[-1])
    assert env.render() is None and env.render_mode is None
    env.close()
    for call in (lambda: env.step({}), lambda: env.reset(), env.state):
        with pytest.raises(RuntimeError, match="this environment is closed"):
            call()
    with pytest.raises(UsageError, match="render_mode must be None or 'human'"):
        parallel_env(**SMALL, render_mode="rgb_array")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(UsageError, match="render_mode='human' needs a display"):
        parallel_env(**SMALL, render_mode="human")


def test_a_shorter_decision_period_steps_that_long_within_its_bounds():
    """`decision_period=0.2` (Table 3's t_action): one step is 0.2 s, and the action space is
    the speed change the vehicles can make in 0.2 s."""
    env = parallel_env(**SMALL, decision_period=0.2)
    try:
        env.reset(seed=3)
        assert env.process.steps_per_decision == 2 and env.agents
        for a in env.agents:
            space = env.action_space(a)
            assert (float(space.low[0]), float(space.high[0])) == (-1.0, 0.5)
        before = env.process.time
        env.step({a: np.array([0.0], dtype=np.float32) for a in env.agents})
        assert env.process.time == pytest.approx(before + 0.2)
    finally:
        env.close()
