"""`rllib_env()`: the intersection as an RLlib `MultiAgentEnv`, over the same decision process
as `parallel_env()` (rl/process.py, `SingleLevelProcess`), with the same arguments (net,
demand and reward scheme included). Needs the optional extra: `pip install -e '.[rllib]'`.

RLlib's own PettingZoo wrapper fixes the agents at the first reset; here they follow the
environment, as CAVs come and go:
- `agents` after a step are the agents of that step's dicts: those still driving and those that
  have just finished (RLlib's checks ask every key of a step's dicts to be an agent);
- RLlib fixes its per-agent space dicts when it builds its runner, so `possible_agents` (and
  `observation_spaces`, `action_spaces`) name every vehicle index any demand of the episode's
  length can reach: `v0` ... `v{B-1}`, B = n + 10 sqrt(n) + 100 for the first demand's n
  vehicles, ten standard deviations above a Poisson count of the same flows (a demand beyond it
  is refused in one line). Every agent has the same spaces;
- `terminateds["__all__"]` stays False (the junction never ends by itself) and
  `truncateds["__all__"]` is True at the episode's end;
- a reset without a seed draws the next demand (seed, seed + 1, ...), so that an RLlib runner,
  which seeds only its first reset, trains on a new demand every episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from harl_aim.env.parallel import IntersectionEnv
from harl_aim.errors import UsageError
from harl_aim.scenario.demand import vehicle_id

try:
    from ray.rllib.env.multi_agent_env import MultiAgentEnv
except ImportError as exc:  # pragma: no cover - depends on the optional extra
    raise UsageError("the RLlib environment needs RLlib: pip install -e '.[rllib]' "
                     f"(import failed: {exc})") from None


class RLlibIntersectionEnv(MultiAgentEnv):
    """The intersection for RLlib; `config` (RLlib's `env_config`) and `options` are the
    arguments of `parallel_env()`."""

    def __init__(self, config: dict[str, Any] | None = None, **options: Any) -> None:
        super().__init__()
        self.options = {**dict(config or {}), **options}
        self.env = IntersectionEnv(**self.options)
        self._next_seed = self.env.default_seed
        self.observation_space_shared = self.env.observation_space("v0")
        self.action_space_shared = self.env.action_space("v0")
        n = len(self.env.process.scenario.demand)
        self.max_vehicles = int(n + 10 * n ** 0.5 + 100)
        self.possible_agents = [vehicle_id(k) for k in range(self.max_vehicles)]
        self.observation_spaces = dict.fromkeys(self.possible_agents,
                                                self.observation_space_shared)
        self.action_spaces = dict.fromkeys(self.possible_agents, self.action_space_shared)
        self.agents: list[str] = []

    def get_observation_space(self, agent_id: str):
        return self.observation_space_shared

    def get_action_space(self, agent_id: str):
        return self.action_space_shared

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None:
            seed = self._next_seed
        self._next_seed = seed + 1
        obs, infos = self.env.reset(seed=seed, options=options)
        vehicles = len(self.env.process.scenario.demand)
        if vehicles > self.max_vehicles:
            raise UsageError(f"the demand of seed {seed} has {vehicles} vehicles, more than "
                             f"the {self.max_vehicles} agent ids this environment declared; "
                             "make it with that seed")
        self.agents = list(obs)
        return obs, infos

    def step(self, action_dict: dict[str, np.ndarray]):
        obs, rewards, terminateds, truncateds, infos = self.env.step(action_dict)
        self.agents = list(dict.fromkeys([*obs, *rewards]))
        terminateds["__all__"] = False
        truncateds["__all__"] = bool(self.env.process.truncated)
        return obs, rewards, terminateds, truncateds, infos

    def state(self) -> np.ndarray:
        """The global state (`parallel_env().state()`)."""
        return self.env.state()

    def close(self) -> None:
        self.env.close()


def rllib_env(config: dict[str, Any] | None = None, **options: Any) -> RLlibIntersectionEnv:
    """The environment for RLlib with `parallel_env()`'s arguments; also RLlib's env creator:
    `config.environment(RLlibIntersectionEnv, env_config={...})`."""
    return RLlibIntersectionEnv(config, **options)
