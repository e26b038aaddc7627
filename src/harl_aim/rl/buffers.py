"""Replay memory over preallocated arrays; batches are named tuples. A transition's `done` is a
termination (the agent's task ended). A truncation (the episode's time limit) never makes a
transition done: it is stored as not terminal, so its next state is bootstrapped (gym_check.py),
or not stored at all (the traffic trainer drops a decision cut by the end of an episode,
rl/trainer.py `Transitions`). Either way no stored transition needs SB3's `timeouts` flag. A
task that ends exactly at the time limit is still a termination."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Batch(NamedTuple):
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    dones: np.ndarray
    """1.0 where the transition ended the task (no bootstrap), else 0.0."""
    guides: np.ndarray
    """A demonstrator's action in the state (the table's rule); NaN where none was kept."""


ARRAYS = ("obs", "next_obs", "actions", "rewards", "terminations", "guides")
"""The arrays a checkpoint stores, row for row (checkpoints from before `guides` lack it)."""


class ReplayBuffer:
    def __init__(self, capacity: int, obs_dim: int, action_dim: int, seed: int = 0,
                 obs_dtype: type = np.float32) -> None:
        """`obs_dtype` float16 halves the memory of observations bounded in [-1, 1] (their
        resolution stays below 1e-3); batches come out as float32 either way. The arrays are
        allocated lazily by the OS, so memory grows with the transitions stored."""
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_dim), dtype=obs_dtype)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=obs_dtype)
        self.actions = np.zeros((capacity, action_dim), dtype=np.float32)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminations = np.zeros(capacity, dtype=np.float32)
        self.guides = np.full((capacity, action_dim), np.nan, dtype=np.float32)
        self.pos, self.full = 0, False
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return self.capacity if self.full else self.pos

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
            next_obs: np.ndarray, terminations: np.ndarray,
            guides: np.ndarray | None = None) -> None:
        """Add a batch of transitions (rows), e.g. one per CAV of an agent; without `guides`,
        none are kept (NaN)."""
        n = len(rewards)
        idx = (self.pos + np.arange(n)) % self.capacity
        self.obs[idx], self.actions[idx], self.rewards[idx] = obs, actions, rewards
        self.next_obs[idx], self.terminations[idx] = next_obs, terminations
        self.guides[idx] = np.nan if guides is None else guides
        self.full = self.full or self.pos + n >= self.capacity
        self.pos = int((self.pos + n) % self.capacity)

    def sample(self, batch_size: int, as_stored: bool = False) -> Batch:
        """A batch drawn uniformly with replacement; observations as float32, or with
        `as_stored` in the memory's own dtype (half the bytes to gather for float16; the
        learner converts them once, into its padded batch)."""
        idx = self.rng.integers(0, len(self), size=batch_size)
        obs, next_obs = self.obs[idx], self.next_obs[idx]
        if not as_stored:
            obs, next_obs = obs.astype(np.float32), next_obs.astype(np.float32)
        return Batch(obs, self.actions[idx], self.rewards[idx], next_obs,
                     self.terminations[idx], self.guides[idx])

    def state(self) -> dict:
        """The stored transitions and the sampling state, as tensors and plain data (for a
        checkpoint loaded with `weights_only=True`)."""
        import torch

        n = len(self)
        arrays = {name: torch.from_numpy(getattr(self, name)[:n]) for name in ARRAYS}
        return {"arrays": arrays, "pos": self.pos, "full": self.full,
                "rng": self.rng.bit_generator.state}

    def load_state(self, state: dict) -> None:
        arrays = state["arrays"]
        n = len(arrays["rewards"])
        if n > self.capacity or arrays["obs"].shape[1:] != self.obs.shape[1:]:
            raise ValueError(f"replay memory of {n} x {tuple(arrays['obs'].shape[1:])} does "
                             f"not fit {self.capacity} x {self.obs.shape[1:]}")
        for name in ARRAYS:  # checkpoints of format 1 also hold an unused, all-zero `timeouts`
            if name in arrays:
                getattr(self, name)[:n] = arrays[name].numpy()
            elif name == "guides":  # a checkpoint from before them: none kept
                self.guides[:n] = np.nan
            else:
                raise ValueError(f"replay memory without its {name!r}")
        self.pos, self.full = int(state["pos"]), bool(state["full"])
        self.rng.bit_generator.state = state["rng"]
