"""`fcfs-vtl-platoon`: FCFS-VTL where the vehicles of a lane whose crossing times are close
form a platoon that reserves together, at most `MAX_PLATOON` vehicles (the paper's 8)."""

from __future__ import annotations

from harl_aim.control.aim import MAX_PLATOON, AIMController
from harl_aim.control.base import register_controller


@register_controller("fcfs-vtl-platoon")
class FCFSVirtualTrafficLightPlatoon(AIMController):
    strict_fcfs = True
    group = "platoon"
    max_group = MAX_PLATOON
