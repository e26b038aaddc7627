"""`no-control`: CAVs drive at their maximum speed and ignore the junction (a test fixture that
must produce collisions, so that collision counting is shown to work)."""

from __future__ import annotations

import numpy as np

from harl_aim.control.base import Command, Controller, register_controller
from harl_aim.sim.snapshot import Snapshot


@register_controller("no-control")
class NoControl(Controller):
    def act(self, snap: Snapshot) -> Command:
        new = snap.departed
        cavs = new[~self.scenario.demand.is_hv[new]]
        return Command(vehicles=cavs,
                       speeds=np.full(len(cavs), self.scenario.vehicles.max_speed))
