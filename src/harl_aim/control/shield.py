"""`harl-shield`: HARL's learned policy behind the reservation core's safety layer (beyond the
paper).

The policy decides every CAV's target speed as in `harl` (the same decision process and
clock, the same net without a signal). Its shipped policy is its own: a `harl` policy trained
behind this shield (`harl-aim train --method harl --shield 1 --rewards time --hold-rule 0
--reward-scale 0.01`; `--checkpoint` runs any other `harl` policy, the shipped `harl` one
included, behind it). Every SUMO step the reservation core
of `control/aim.py` then decides what a CAV may do with it:
- a CAV is let over the stop line, onto the junction's conflict zones, only on a slot the core
  holds for it; to be granted, a CAV asks as `reservation`'s do (the front of its lane, an
  exact trajectory at the top acceleration), from anywhere in the policy's control zone, and,
  once granted, drives that trajectory, which the core checks and keeps at every step;
- a CAV without a slot gets the policy's speed as long as it can still stop before the line,
  and otherwise the strongest speed that can (the core's `hold`);
- HVs (`--set shield.hvs=...`): by default (`lights`) they wait for a slot behind a virtual
  traffic light, as under `reservation` (asking as they approach), so every vehicle crosses
  on a slot; with
  `right-of-way` they drive by SUMO's right of way on the net without a signal, as under
  `harl`, and are booked as they come: the path of one that may have to wait at the line
  counts as occupied from its earliest arrival on while it is before the line (the H-AIM
  rule), except to the CAVs it yields to while it can still stop.
The shield intervenes in a step where its speed differs from the policy's by more than
`INTERVENTION_M_S`; an intervention is a run of such steps. `report()` gives, over the CAVs the
policy drove, the interventions per CAV and the seconds overridden per CAV.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from harl_aim.config import param
from harl_aim.control.aim import AIMConfig, AIMController
from harl_aim.control.base import NO_COMMAND, Command, register_controller
from harl_aim.control.learned import LearnedController
from harl_aim.control.reservation import HV_REQUEST_DISTANCE_M, MAX_WAIT_S
from harl_aim.scenario.build import Scenario
from harl_aim.scenario.config import CONTROL_ZONE_M
from harl_aim.sim.snapshot import Snapshot

INTERVENTION_M_S = 0.1
"""A step's speed differs from the policy's by more than this [m/s]: the shield intervened."""


HV_MODES = ("lights", "right-of-way")


@dataclass(frozen=True)
class ShieldConfig(AIMConfig):
    request_distance: float = param(CONTROL_ZONE_M, "CAVs ask for a reservation from this "
                                    "distance to the stop line (default: the policy's whole "
                                    "control zone)", "m", gt=0)
    hv_request_distance: float = param(HV_REQUEST_DISTANCE_M, "with lights: an HV at the "
                                       "front of its lane asks as it approaches, once this "
                                       "close to the line, as under reservation (0: only once "
                                       "it waits there)", "m", ge=0)
    max_wait: float = param(MAX_WAIT_S, "a request refused for this long holds back every later "
                            "request that conflicts with it until it is granted, as under "
                            "reservation (0: never)", "s", ge=0)
    hvs: str = param("lights", "how HVs cross: 'lights' (a virtual traffic light, as under "
                     "reservation) or 'right-of-way' (SUMO's priority rules, as under harl)",
                     choices=HV_MODES)


class ShieldCore(AIMController):
    """The reservation core driving each CAV at the policy's target speed wherever that is
    safe (`targets`, NaN where the policy has none)."""

    settings_key, settings_class = "shield", ShieldConfig
    strict_fcfs = False
    group = "single"

    def __init__(self, config: ShieldConfig | None = None) -> None:
        super().__init__(config)
        self.hv_light = self.signalized = self.config.hvs == "lights"

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        super().reset(scenario, signal_links)
        n = len(scenario.demand)
        self.targets = np.full(n, np.nan)
        self.driven = np.zeros(n, dtype=bool)
        """CAVs the policy gave a target speed."""
        self.interventions = np.zeros(n, dtype=np.int64)
        """Runs of steps in which the shield overrode the policy, per vehicle."""
        self.overridden_steps = np.zeros(n, dtype=np.int64)
        self._overridden = np.zeros(n, dtype=bool)

    def _cav_speeds(self, snap: Snapshot, rows: np.ndarray, granted: np.ndarray, go: np.ndarray,
                    hold: np.ndarray) -> np.ndarray:
        k = snap.index[rows]
        target = self.targets[k]
        mine = np.where(np.isnan(target), hold, np.minimum(target, hold))
        speeds = np.where(granted, go, mine)
        overridden = ~np.isnan(target) & (np.abs(speeds - target) > INTERVENTION_M_S)
        self.driven[k[~np.isnan(target)]] = True
        self.overridden_steps[k[overridden]] += 1
        self.interventions[k[overridden & ~self._overridden[k]]] += 1
        self._overridden[k] = overridden
        return speeds

    def drive(self, vehicles: np.ndarray, speeds: np.ndarray) -> None:
        """A decision of the policy: these CAVs' target speeds [m/s] until the next one; a CAV
        it no longer drives has none."""
        self.targets[:] = np.nan
        self.targets[vehicles] = speeds

    def report(self) -> dict[str, float]:
        n = max(int(self.driven.sum()), 1)
        return {"shield_interventions_per_cav": float(self.interventions.sum() / n),
                "shield_overridden_s_per_cav": float(self.overridden_steps.sum()
                                                     * self.scenario.step_length / n)}


def training_shield(cfg: Any) -> type[ShieldCore] | None:
    """What a training with `cfg` (a `TrainConfig`) trains behind: this shield with its default
    settings when `cfg.shield` is set, else nothing (the trainer, below the controllers, is
    handed it)."""
    return ShieldCore if cfg.shield else None


@register_controller("harl-shield")
class HarlShield(LearnedController):
    """HARL's policy with a safety layer: no CAV enters a conflict zone without a slot."""

    policy_method = "harl"
    shipped_as = "harl-shield"
    training: ClassVar[dict[str, Any]] = {"shield": 1, "rewards": "time", "hold_rule": 0,
                                          "reward_scale": 0.01}
    settings_key, settings_class = "shield", ShieldConfig

    def __init__(self, checkpoint: str | Path | None = None,
                 config: ShieldConfig | None = None) -> None:
        super().__init__(checkpoint)
        self.core = ShieldCore(config)
        self.config = self.core.config
        self.signalized = self.core.signalized

    def settings(self) -> dict[str, Any]:
        return {**super().settings(), **self.core.settings()}

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        super().reset(scenario, signal_links)
        self.core.reset(scenario, signal_links)

    def act(self, snap: Snapshot) -> Command:
        policy = super().act(snap)
        if policy is not NO_COMMAND:
            self.core.drive(policy.vehicles, policy.speeds)
        return self.core.act(snap)

    def describe(self, vehicle: int, time: float) -> str:
        return self.core.describe(vehicle, time)

    def report(self) -> dict[str, float]:
        return self.core.report()
