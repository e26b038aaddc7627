"""The learned methods as controllers: `harl` (four agents at two time scales) and `sac` (the
single-level baseline), each driving the CAVs with its deterministic policy through the same
per-role interface it was trained on, so evaluation sees exactly the training's decisions.

Decisions are taken every 0.5 s (every 5 SUMO steps of 0.1 s); the speeds set at a decision
hold until the next. By default a method uses the policy shipped in the package
(`harl_aim/policies/METHOD/policy.pt`); `checkpoint` names any other policy file or checkpoint.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import ClassVar

import numpy as np

from harl_aim.control.base import NO_COMMAND, Command, Controller, register_controller
from harl_aim.errors import UsageError
from harl_aim.scenario.build import Scenario
from harl_aim.sim.snapshot import Snapshot

SHIPPED = Path(__file__).resolve().parent.parent / "policies"


def shipped_policy(method: str) -> Path:
    """The shipped policy of a learned method; its training log lies beside it."""
    return SHIPPED / method / "policy.pt"


def policy_identity(method: str, checkpoint: str | None) -> dict[str, str] | None:
    """Which policy file a run of `method` uses, with its SHA-256 (None for the methods that
    need none): saved beside a run's results, so a retrained policy is never mistaken for the
    one a complete run measured."""
    from harl_aim.control.base import learned_methods

    if method not in learned_methods():
        return None
    path = Path(checkpoint) if checkpoint else shipped_policy(method)
    digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else "missing"
    return {"path": str(path), "sha256": digest}


class LearnedController(Controller):
    learned: ClassVar[bool] = True

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        from harl_aim.rl.checkpoint import load_policy

        path = Path(checkpoint) if checkpoint else shipped_policy(self.name)
        if not checkpoint and not path.is_file():
            raise UsageError(f"no {self.name} policy is shipped at {path}; train one with "
                             f"`harl-aim train --method {self.name}` and pass --checkpoint")
        self.checkpoint = path
        self.policy = load_policy(path, self.name)

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        from harl_aim.rl.hierarchical import CORES, obs_dims

        super().reset(scenario, signal_links)
        self.policy.check(obs_dims(self.name, scenario))
        self.core = CORES[self.name](scenario, end_time=math.inf)
        self._every = self.core._steps_per_decision
        self._steps = 0
        self._collided: set[int] = set()

    def act(self, snap: Snapshot) -> Command:
        for c in snap.collisions:
            self._collided |= {c.collider, c.victim}
        self._steps += 1
        if (self._steps - 1) % self._every:
            return NO_COMMAND
        if self._steps == 1:
            self.core.begin(snap)
        else:
            self.core.advance(snap, self._collided)
            self._collided = set()
        upper = {a: self.policy.act(a, b.obs) for a, b in self.core.upper_batches().items()}
        lower = {a: self.policy.act(a, b.obs)
                 for a, b in self.core.lower_batches(upper).items()}
        vehicles, speeds = self.core.speeds(lower)
        return Command(vehicles, speeds)


@register_controller("harl")
class HARLController(LearnedController):
    """HARL: agents 1-4 of the paper's Table 1."""


@register_controller("sac")
class SACController(LearnedController):
    """The single-level SAC baseline (the paper's "single-agent RL")."""
