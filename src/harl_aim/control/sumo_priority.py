"""`sumo-priority`: no controller; every vehicle obeys SUMO's own right-of-way rules."""

from __future__ import annotations

from harl_aim.control.base import NO_COMMAND, Command, Controller, register_controller
from harl_aim.sim.snapshot import Snapshot


@register_controller("sumo-priority")
class SumoPriority(Controller):
    def act(self, snap: Snapshot) -> Command:
        return NO_COMMAND
