"""`rllib`: a policy trained with RLlib on `harl_aim.env.rllib_env()`, as a controller, so that
it is judged by the same metrics, collision audit, `compare` and tables as every other method.

`--policy DIR` (or `--checkpoint`) is the folder RLlib's `algo.save()` wrote. The controller
loads its RL module (the only one, or the one named `shared`) and drives every CAV in the
control zone and the junction through the decision process of the environment it was trained
on (the single-level process, rl/process.py), deciding every 0.5 s with the deterministic
action: the mean of the module's action distribution, mapped to the action bounds as RLlib
does (`normalize_actions`) or clipped to them. The control zone comes from the checkpoint's
`env_config`. Needs the optional extra `pip install -e '.[rllib]'`.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from harl_aim.control.base import NO_COMMAND, Command, Controller, register_controller
from harl_aim.errors import UsageError
from harl_aim.rl.process import SINGLE, DecisionConfig, RoleBatch, SingleLevelProcess
from harl_aim.rl.rollout import DecisionClock
from harl_aim.scenario.build import Scenario
from harl_aim.scenario.config import CONTROL_ZONE_M
from harl_aim.sim.snapshot import Snapshot

MODULES = Path("learner_group") / "learner" / "rl_module"
"""Where `algo.save()` puts the RL modules, one folder per module id."""


@register_controller("rllib")
class RLlibPolicy(Controller):
    """An RLlib policy (the folder of `algo.save()`) driving every CAV."""

    takes_policy: ClassVar[bool] = True

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        if not checkpoint:
            raise UsageError("--method rllib needs --policy DIR: the folder RLlib's "
                             "algo.save() wrote")
        self.checkpoint = Path(checkpoint)
        modules = self.checkpoint / MODULES
        ids = sorted(p.name for p in modules.glob("*") if (p / "metadata.json").is_file()) \
            if modules.is_dir() else []
        if not ids:
            raise UsageError(f"--policy {self.checkpoint} is not a checkpoint of RLlib's "
                             f"algo.save(): it has no RL module under {MODULES}")
        if len(ids) > 1 and "shared" not in ids:
            raise UsageError(f"--policy {self.checkpoint} holds modules {', '.join(ids)}; "
                             "one, or one named 'shared', drives every CAV")
        self.module_id = "shared" if "shared" in ids else ids[0]
        try:
            import torch
            from ray.rllib.core.rl_module.rl_module import RLModule
        except ImportError as exc:
            raise UsageError(f"--method rllib needs RLlib: pip install -e '.[rllib]' ({exc})")\
                from None
        self._torch = torch
        torch.set_num_threads(1)  # the same actions on any runner (see control/learned.py)
        try:
            # an absolute path: RLlib reads it through pyarrow, which takes a relative one for
            # a URI without a scheme and fails
            self.module = RLModule.from_checkpoint(str((modules / self.module_id).resolve()))
        except Exception as exc:
            raise UsageError(f"--policy {self.checkpoint}: RLlib cannot load module "
                             f"{self.module_id!r} ({type(exc).__name__}: "
                             f"{str(exc).splitlines()[0][:120] if str(exc) else ''})") from None
        self.module.eval()
        algo = _algorithm_config(self.checkpoint)
        self.normalize_actions = bool(algo.get("normalize_actions", True))
        env_config = dict(algo.get("env_config") or {})
        self.control_zone = float(env_config.get("control_zone", CONTROL_ZONE_M))

    def settings(self) -> dict[str, Any]:
        return {"rllib": {"module": self.module_id, "normalize_actions": self.normalize_actions,
                          "control_zone": self.control_zone}}

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        super().reset(scenario, signal_links)
        self.process = SingleLevelProcess(scenario, DecisionConfig(control_zone=self.control_zone))
        dim, expected = self.process.obs_dims()[SINGLE], self.module.observation_space.shape
        if expected != (dim,):
            raise UsageError(f"--policy {self.checkpoint} takes observations of shape "
                             f"{expected}; this scenario's are ({dim},): it was trained on "
                             "another junction layout")
        low, high = self.process.action_bounds(SINGLE)
        space = self.module.action_space
        if space.shape != (1,) or not np.allclose([space.low[0], space.high[0]], [low, high]):
            raise UsageError(f"--policy {self.checkpoint} acts in {space}; this scenario's "
                             f"speed changes lie in [{low:g}, {high:g}] m/s")
        self.clock = DecisionClock(self.process)

    def _act(self, batch: RoleBatch) -> np.ndarray:
        if not len(batch.obs):
            return np.zeros(0)
        torch = self._torch
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(batch.obs)})
        mean = out["action_dist_inputs"][:, :1].numpy().astype(float).reshape(-1)
        low, high = self.process.action_bounds(SINGLE)
        if self.normalize_actions:  # RLlib's unsquash: [-1, 1] onto the bounds
            mean = low + (mean + 1.0) * (high - low) / 2.0
        return np.clip(mean, low, high)

    def act(self, snap: Snapshot) -> Command:
        if self.clock.feed(snap) is None:
            return NO_COMMAND
        return Command(*self.process.decide(self._act))


def _algorithm_config(folder: Path) -> dict[str, Any]:
    """The algorithm's settings as `algo.save()` pickled them (empty when unreadable)."""
    try:
        with open(folder / "class_and_ctor_args.pkl", "rb") as f:
            data = pickle.load(f)  # the user's own checkpoint, read as RLlib reads it
        args, kwargs = data["ctor_args_and_kwargs"]
        config = args[0] if args else kwargs.get("config", {})
        return dict(config) if isinstance(config, dict) else vars(config)
    except Exception:
        return {}
