"""Checkpoints and policy files: tensors and plain data only, written atomically and read with
`torch.load(weights_only=True)`, so loading one never runs code from the file.

A training checkpoint (`last.pt`) holds everything `--resume` needs: the networks, optimizers,
temperatures, replay memories, random states, counters and the log so far. A policy file
(`best.pt`, the shipped policies) holds only the actors and what is needed to check them
against a scenario. Both carry `format`, `method` and `obs_dims`; either can be evaluated.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from harl_aim.errors import UsageError
from harl_aim.io import atomic_write_with
from harl_aim.rl.hierarchy import AGENTS
from harl_aim.rl.sac import Actor

FORMAT = 1
METHOD_AGENTS = {"harl": (1, 2, 3, 4), "sac": (0,)}
"""The agents of each learned method: HARL's four of Table 1, or the single-level agent 0."""


def action_bounds(agent: int) -> tuple[float, float]:
    """Bounds of an agent's one-dimensional action [m/s]."""
    if agent == 0:
        from harl_aim.env.single_level import SINGLE_HIGH, SINGLE_LOW

        return SINGLE_LOW, SINGLE_HIGH
    return AGENTS[agent].low, AGENTS[agent].high


def save(path: Path, data: dict[str, Any]) -> None:
    atomic_write_with(Path(path), lambda tmp: torch.save(data, tmp))


def load(path: Path, method: str | None = None) -> dict[str, Any]:
    """Read a checkpoint or policy file; anything unreadable or foreign is one clear error."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"checkpoint {path} does not exist")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds for a truncated or foreign file
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UsageError(f"checkpoint {path} is corrupt or not a harl-aim file "
                         f"({reason[:120]})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise UsageError(f"checkpoint {path} is not a harl-aim checkpoint of format {FORMAT}")
    if method is not None and data.get("method") != method:
        raise UsageError(f"checkpoint {path} holds a {data.get('method')!r} policy, "
                         f"not {method!r}")
    return data


class Policy:
    """The deterministic actors of a learned method, one batched forward pass per agent."""

    def __init__(self, data: dict[str, Any], source: str) -> None:
        self.method, self.source = data["method"], source
        self.actors: dict[int, Actor] = {}
        try:
            self.obs_dims = {int(a): int(d) for a, d in data["obs_dims"].items()}
            for agent in METHOD_AGENTS[self.method]:
                low, high = action_bounds(agent)
                actor = Actor(self.obs_dims[agent], np.array([low]), np.array([high]),
                              int(data["hidden"]))
                actor.load_state_dict(data["actors"][str(agent)])
                actor.eval()
                self.actors[agent] = actor
        except (KeyError, RuntimeError, TypeError, AttributeError) as exc:
            raise UsageError(f"checkpoint {source} has no usable actor networks "
                             f"({str(exc).splitlines()[0][:120]})") from None

    def check(self, obs_dims: dict[int, int]) -> None:
        """Fail in one line when the scenario's observations do not fit the networks."""
        for agent, dim in obs_dims.items():
            if self.obs_dims.get(agent) != dim:
                raise UsageError(f"policy {self.source} expects {self.obs_dims.get(agent)} "
                                 f"inputs for agent {agent}, the scenario gives {dim} (another "
                                 "intersection layout?)")

    @torch.no_grad()
    def act(self, agent: int, obs: np.ndarray) -> np.ndarray:
        if len(obs) == 0:
            return np.zeros(0, dtype=np.float32)
        _, _, mean = self.actors[agent](torch.as_tensor(obs, dtype=torch.float32))
        return mean.numpy().reshape(-1)


def load_policy(path: Path, method: str) -> Policy:
    return Policy(load(path, method), str(path))


def policy_data(method: str, actors: dict[int, Actor], obs_dims: dict[int, int], hidden: int,
                info: dict[str, Any]) -> dict[str, Any]:
    """What a policy file holds; `info` is plain metadata (scenario, epoch, figures)."""
    return {"format": FORMAT, "method": method, "hidden": hidden,
            "obs_dims": {str(a): d for a, d in obs_dims.items()},
            "actors": {str(a): actor.state_dict() for a, actor in actors.items()}, "info": info}
