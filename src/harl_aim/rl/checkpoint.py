"""Checkpoints and policy files: tensors and plain data only, written atomically and read with
`torch.load(weights_only=True)`, so loading one never runs code from the file.

A training checkpoint (`last.pt`) holds everything `--resume` needs: the networks, optimizers,
temperatures, replay memories, random states, counters and the log so far. A policy file
(`best.pt`, `policy.pt`, the shipped policies) holds the actors and every setting that shaped
the decisions they were trained on: the decision settings (control zone, observation and
reservation-table settings), the SUMO step and decision period, and the junction's layout.
Evaluation applies those settings and refuses a scenario that differs. Both kinds carry
`format`, `method` and `obs_dims`; either can be evaluated.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from harl_aim.errors import UsageError
from harl_aim.io import atomic_write_with
from harl_aim.rl.process import DecisionConfig, DecisionProcess, RoleBatch, learned_method
from harl_aim.rl.sac import Actor
from harl_aim.scenario.build import Scenario

FORMAT = 2
"""2: policies carry their decision settings, SUMO step and layout (1 had none of them;
`scripts/upgrade_policy.py` rewrites a format-1 file)."""


def save(path: Path, data: dict[str, Any]) -> None:
    atomic_write_with(Path(path), lambda tmp: torch.save(data, tmp))


def read(path: Path) -> Any:
    """The raw content of a torch file, or one clear error for anything unreadable."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"checkpoint {path} does not exist")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds for a truncated or foreign file
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UsageError(f"checkpoint {path} is corrupt or not a harl-aim file "
                         f"({reason[:120]})") from None


def load(path: Path, method: str | None = None) -> dict[str, Any]:
    """Read a checkpoint or policy file of this format, for `method` if given."""
    data = read(path)
    if isinstance(data, dict) and data.get("format") == 1:
        raise UsageError(f"checkpoint {path} is of format 1, from before policies carried "
                         f"their settings; rewrite it with `python scripts/upgrade_policy.py "
                         f"{path}`")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise UsageError(f"checkpoint {path} is not a harl-aim checkpoint of format {FORMAT}")
    if method is not None and data.get("method") != method:
        raise UsageError(f"checkpoint {path} holds a {data.get('method')!r} policy, "
                         f"not {method!r}")
    return data


def layout_of(scenario: Scenario) -> dict[str, Any]:
    """The junction as a policy file records it: a signature and two counts people read."""
    return {"signature": scenario.layout_signature(), "movements": len(scenario.net.movements),
            "conflict_points": scenario.conflicts.count}


def policy_data(process: DecisionProcess, actors: dict[int, Actor], hidden: int,
                info: dict[str, Any]) -> dict[str, Any]:
    """What a policy file holds for actors trained on `process`; `info` is plain metadata
    (training settings, epoch, figures)."""
    return {"format": FORMAT, "method": process.method, "hidden": hidden,
            "obs_dims": {str(a): d for a, d in process.obs_dims().items()},
            "action_bounds": {str(a): list(process.action_bounds(a)) for a in process.agents},
            "decision": dataclasses.asdict(process.config),
            "timing": {"step_length_s": process.scenario.step_length,
                       "decision_period_s": process.period},
            "layout": layout_of(process.scenario),
            "actors": {str(a): actor.state_dict() for a, actor in actors.items()}, "info": info}


def upgrade_format_1(data: dict[str, Any], scenario: Scenario) -> dict[str, Any]:
    """A format-1 checkpoint or policy as format 2, for `scenario`, the one it was trained on:
    the decision settings it was trained with (its control zone; the observation and table
    settings had no other values then), that scenario's step and layout, its agents' bounds."""
    process = learned_method(data["method"])(
        scenario, DecisionConfig(control_zone=float(data["info"]["train"]["control_zone"])))
    dims = {str(a): d for a, d in process.obs_dims().items()}
    if dims != {str(a): int(d) for a, d in data["obs_dims"].items()}:
        raise UsageError(f"the scenario gives inputs {dims}, the checkpoint expects "
                         f"{data['obs_dims']}: not the scenario it was trained on")
    empty = policy_data(process, {}, int(data["hidden"]), {})
    return {**data, **{k: empty[k] for k in ("format", "action_bounds", "decision", "timing",
                                            "layout")}}


class Policy:
    """The deterministic actors of a learned method, one batched forward pass per agent, and
    the settings they were trained with."""

    def __init__(self, data: dict[str, Any], source: str) -> None:
        # one thread: the same sums in the same order whatever the runner, so `evaluate` (all
        # cores) and a `compare` worker (Ray gives it one) take exactly the same actions
        torch.set_num_threads(1)
        self.method, self.source = data["method"], source
        self.process_class = learned_method(self.method)
        self.actors: dict[int, Actor] = {}
        try:
            self.decision = DecisionConfig.from_dict(data["decision"])
            self.step_length = float(data["timing"]["step_length_s"])
            self.decision_period = float(data["timing"]["decision_period_s"])
            self.layout = dict(data["layout"])
            self.obs_dims = {int(a): int(d) for a, d in data["obs_dims"].items()}
            for agent in self.process_class.agents:
                low, high = data["action_bounds"][str(agent)]
                actor = Actor(self.obs_dims[agent], np.array([low]), np.array([high]),
                              int(data["hidden"]))
                actor.load_state_dict(data["actors"][str(agent)])
                actor.eval()
                self.actors[agent] = actor
        except (KeyError, RuntimeError, TypeError, AttributeError, ValueError) as exc:
            raise UsageError(f"checkpoint {source} has no usable actor networks or settings "
                             f"({str(exc).splitlines()[0][:120]})") from None

    def process_for(self, scenario: Scenario) -> DecisionProcess:
        """The decision process of this policy on `scenario`, with the settings it was trained
        with; a scenario it was not trained for is one line naming the difference."""
        if not math.isclose(self.decision_period, self.decision.decision_period):
            raise UsageError(f"policy {self.source} is inconsistent: its timing says it decides "
                             f"every {self.decision_period:g} s, its decision settings every "
                             f"{self.decision.decision_period:g} s")
        if not math.isclose(scenario.step_length, self.step_length):
            raise UsageError(f"policy {self.source} was trained with SUMO steps of "
                             f"{self.step_length:g} s; this run has {scenario.step_length:g} s "
                             f"(use --step-length {self.step_length:g})")
        ours = layout_of(scenario)
        local = self.decision.observation.layout == "local"  # the same inputs on any junction
        if not local and ours["signature"] != self.layout.get("signature"):
            raise UsageError(
                f"policy {self.source} was trained on another junction layout "
                f"({self.layout.get('movements')} movements, {self.layout.get('conflict_points')}"
                f" conflict points, signature {self.layout.get('signature')}); this net has "
                f"{ours['movements']} movements, {ours['conflict_points']} conflict points, "
                f"signature {ours['signature']}")
        process = self.process_class(scenario, self.decision)
        dims = process.obs_dims()
        for agent, dim in dims.items():
            if self.obs_dims.get(agent) != dim:  # the layout matched: a corrupt file
                raise UsageError(f"policy {self.source} expects {self.obs_dims.get(agent)} "
                                 f"inputs for agent {agent}, the scenario gives {dim}")
        return process

    @torch.no_grad()
    def act(self, batch: RoleBatch) -> np.ndarray:
        """The deterministic (mean) action for every vehicle of the batch."""
        if len(batch.obs) == 0:
            return np.zeros(0, dtype=np.float32)
        obs = torch.as_tensor(batch.obs, dtype=torch.float32)
        return self.actors[batch.agent].mean_action(obs).numpy().reshape(-1)


def load_policy(path: Path, method: str) -> Policy:
    return Policy(load(path, method), str(path))
