"""SAC on a Gymnasium task (Pendulum-v1), to show the implementation is right before it meets
traffic: random actions for the first steps, one update per step after, then a deterministic
evaluation."""

from __future__ import annotations

import numpy as np
import torch

from harl_aim.rl.buffers import ReplayBuffer
from harl_aim.rl.config import SACConfig
from harl_aim.rl.sac import SAC


def train_and_evaluate(env_id: str = "Pendulum-v1", steps: int = 20_000,
                       learning_starts: int = 1_000, eval_episodes: int = 10,
                       seed: int = 0) -> float:
    """Mean return of the deterministic policy over `eval_episodes` after `steps` steps."""
    import gymnasium as gym

    torch.set_num_threads(max(1, torch.get_num_threads()))
    env = gym.make(env_id)
    obs_dim, n_a = env.observation_space.shape[0], env.action_space.shape[0]
    agent = SAC(obs_dim, env.action_space.low, env.action_space.high,
                SACConfig(buffer_size=steps), seed=seed)
    buffer = ReplayBuffer(steps, obs_dim, n_a, seed=seed)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    for step in range(steps):
        if step < learning_starts:  # the paper's random actions before learning starts
            action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
        else:
            action = agent.act(obs[None])[0]
        next_obs, reward, terminated, truncated, _ = env.step(action)
        # a time-limit truncation is stored as not terminal: its next state is bootstrapped
        buffer.add(obs[None], action[None], np.array([reward]), next_obs[None],
                   np.array([float(terminated)]))
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
        if step >= learning_starts:
            agent.update(buffer.sample(agent.cfg.batch_size))
    returns = []
    evaluation = gym.make(env_id)
    for episode in range(eval_episodes):
        obs, _ = evaluation.reset(seed=10_000 + episode)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = evaluation.step(
                agent.act(obs[None], deterministic=True)[0])
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))
