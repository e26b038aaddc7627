"""The single-level baseline's interface (the paper's "single-agent RL"): one agent (0) decides
every 0.5 s the speed change of every CAV from entering the control zone to leaving the
junction, with the same observations and reservation table as HARL but no hierarchy.

Its reward per CAV and step is what HARL's agents would earn together for the same vehicle:
the upper step reward (-1 in the zones, -300 while clashed, +50 on leaving the junction) plus
the lower reward (-50 while it would clash others); the PettingZoo environment uses the same.
"""

from __future__ import annotations

import numpy as np

from harl_aim.env.hierarchical import HierarchicalCore, Outcome, RoleBatch
from harl_aim.reservation import HOLD
from harl_aim.rl.hierarchy import AREA, JUNCTION, LOWER_DT, MAX_ACCEL, MAX_DECEL
from harl_aim.rl.rewards import lower_reward, upper_step_reward

SINGLE = 0
"""The one agent's number."""
SINGLE_LOW, SINGLE_HIGH = -MAX_DECEL * LOWER_DT, MAX_ACCEL * LOWER_DT
"""Its action: the speed change over one step [m/s], HARL's composed bounds."""


class SingleLevelCore(HierarchicalCore):
    def upper_batches(self) -> dict[int, RoleBatch]:
        return {}

    def lower_batches(self, upper_actions: dict[int, np.ndarray] | None = None
                      ) -> dict[int, RoleBatch]:
        obs = self.obs.flat_single(self.zone[self.rows]).astype(np.float32)
        return {SINGLE: RoleBatch(SINGLE, self._snap.index[self.rows], obs)}

    def speeds(self, lower_actions: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        snap, rows = self._snap, self.rows
        a = np.asarray(lower_actions.get(SINGLE, np.zeros(0)), dtype=float).reshape(-1)
        if len(a) != len(rows):
            raise ValueError(f"agent {SINGLE} needs {len(rows)} actions (got {len(a)})")
        a = np.where(self.table.status[rows] == HOLD, 0.0, np.clip(a, SINGLE_LOW, SINGLE_HIGH))
        speed = np.clip(snap.speed[rows] + a, 0.0, self.scenario.vehicles.max_speed)
        self._acted = {SINGLE: snap.index[rows]}
        return snap.index[rows], speed

    def _outcomes(self, acted: dict[int, np.ndarray], collided: set[int]) -> dict[int, Outcome]:
        snap = self._snap
        n = len(self.scenario.demand)
        inside = np.zeros(n, bool)
        inside[snap.index] = np.isin(self.zone, (AREA, JUNCTION)) & ~snap.is_hv
        clash, clashed, hit = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
        clash[snap.index], clashed[snap.index] = self.table.clash, self.table.clashed
        hit[list(collided)] = True
        k = acted[SINGLE]
        stays = inside[k] & ~hit[k]
        reward = (upper_step_reward(stays, ~inside[k] & ~hit[k], clashed[k])
                  + lower_reward(stays, clash[k]))
        truncated = snap.time >= self.end_time - 1e-9
        return {SINGLE: Outcome(SINGLE, k, reward, ~stays, truncated, hit[k])}
