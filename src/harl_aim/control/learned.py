"""The learned methods as controllers, one per entry of `rl.process.LEARNED_METHODS` (`harl`:
four agents at two time scales; `sac`: the single-level baseline). Each drives the CAVs with
its deterministic policy through the decision process and the decision clock it was trained
with, and with the decision settings its policy file carries (control zone, observation and
table settings, decision period), so evaluation sees exactly the training's decisions.

Decisions are taken every 0.5 s (every 5 SUMO steps of 0.1 s; or the period the policy was
trained with) from the first step on; the speeds set at a decision hold until the next. By
default a method uses the policy shipped in the package (`harl_aim/policies/METHOD/policy.pt`);
`checkpoint` names any other policy file or checkpoint.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from harl_aim.control.base import (
    CONTROLLERS,
    NO_COMMAND,
    Command,
    Controller,
    policy_method,
    policy_methods,
    register_controller,
)
from harl_aim.errors import UsageError
from harl_aim.reservation.table import ASSIGNED, HOLD, UNASSIGNED
from harl_aim.rl.hierarchy import AREA, JUNCTION
from harl_aim.rl.process import LEARNED_METHODS, Outcome
from harl_aim.rl.rollout import DecisionClock
from harl_aim.scenario.build import Scenario
from harl_aim.sim.snapshot import Snapshot

SHIPPED = Path(__file__).resolve().parent.parent / "policies"


def shipped_policy(method: str) -> Path:
    """The shipped policy of a learned method; its training log lies beside it."""
    return SHIPPED / method / "policy.pt"


def shipped_name(method: str) -> str:
    """The folder of the controller `method`'s shipped policy under harl_aim/policies: its own
    (`shipped_as`, e.g. `harl-shield`, trained behind the shield), or its policy method's."""
    return getattr(CONTROLLERS[method], "shipped_as", None) or policy_method(method)


def training_of(method: str) -> dict[str, Any]:
    """The `TrainConfig` settings the controller `method`'s policy is trained with: its policy
    method, and what it needs beyond `train`'s defaults (`training`)."""
    return {"method": policy_method(method), **getattr(CONTROLLERS[method], "training", {})}


def policy_identity(method: str, checkpoint: str | None) -> dict[str, str] | None:
    """Which policy file a run of `method` uses, with its SHA-256 (None for the methods that
    need none): saved beside a run's results, so a retrained policy is never mistaken for the
    one a complete run measured."""
    if method not in policy_methods():
        return None
    path = Path(checkpoint) if checkpoint else shipped_policy(shipped_name(method))
    return {"path": str(path), "sha256": content_digest(path)}


def content_digest(path: Path) -> str:
    """SHA-256 of a policy file, or of a checkpoint folder's files (their relative names and
    bytes, in name order); "missing" when there is none."""
    digest = hashlib.sha256()
    if path.is_file():
        digest.update(path.read_bytes())
    elif path.is_dir():
        for f in sorted(p for p in path.rglob("*") if p.is_file()):
            digest.update(str(f.relative_to(path)).encode() + b"\0" + f.read_bytes())
    else:
        return "missing"
    return digest.hexdigest()


class LearnedController(Controller):
    learned: ClassVar[bool] = True
    policy_method: ClassVar[str | None] = None
    """The learned method whose policy drives this controller (None: its own name)."""
    shipped_as: ClassVar[str | None] = None
    """The folder of its shipped policy (None: its policy method's)."""
    training: ClassVar[dict[str, Any]] = {}
    """`TrainConfig` settings its policy is trained with beyond `train`'s defaults."""

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        from harl_aim.rl.checkpoint import load_policy  # torch: only when a policy is used

        method = self.policy_method or self.name
        path = Path(checkpoint) if checkpoint else shipped_policy(self.shipped_as or method)
        if not checkpoint and not path.is_file():
            flags = "".join(f" --{k.replace('_', '-')} {v}" for k, v in self.training.items())
            raise UsageError(f"no {self.name} policy is shipped at {path}; train one with "
                             f"`harl-aim train --method {method}{flags}` and pass --checkpoint")
        self.checkpoint = path
        self.policy = load_policy(path, method)
        self.outcomes: dict[int, Outcome] = {}
        """What the last decision earned (the rewards of training; for logs and tests)."""

    def settings(self) -> dict[str, Any]:
        return {"decision": dataclasses.asdict(self.policy.decision)}

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        super().reset(scenario, signal_links)
        self.process = self.policy.process_for(scenario)
        self.clock = DecisionClock(self.process)

    def describe(self, vehicle: int, time: float) -> str:
        """Where the CAV was and what the expected reservation table said of it at the last
        decision: assigned, HOLD or unassigned, and whether it clashed (asked for a slot held
        by an earlier-assigned vehicle) or was clashed (held one that a later one asked for)."""
        snap = getattr(self.process, "snap", None)
        rows = np.flatnonzero(snap.index == vehicle) if snap is not None else []
        if not len(rows) or snap.is_hv[rows[0]]:
            return ""
        r, table = rows[0], self.process.table
        zone = {AREA: "control zone", JUNCTION: "junction"}.get(int(self.process.zone[r]),
                                                                 "outside")
        status = {ASSIGNED: "assigned", HOLD: "HOLD", UNASSIGNED: "unassigned"}[
            int(table.status[r])]
        if status == "HOLD" and not self.process.config.hold_rule:
            status = "unassigned"  # the rule is off: a clashing CAV takes its agents' action
        flags = [name for name, on in (("clash", table.clash[r]),
                                       ("clashed", table.clashed[r])) if on]
        return (f"learned: {zone}, table {status}" + (f" ({', '.join(flags)})" if flags else "")
                + f" at the decision of {self.process.time:.1f} s")

    def act(self, snap: Snapshot) -> Command:
        outcomes = self.clock.feed(snap)
        if outcomes is None:
            return NO_COMMAND
        self.outcomes = outcomes
        return Command(*self.process.decide(self.policy.act))


def _register(method: str) -> None:
    doc = LEARNED_METHODS[method].__doc__ or method
    cls = type(f"Learned_{method}", (LearnedController,), {"__doc__": doc.splitlines()[0]})
    register_controller(method)(cls)


for _method in LEARNED_METHODS:
    _register(_method)
