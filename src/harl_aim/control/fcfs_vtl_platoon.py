"""`fcfs-vtl-platoon`: FCFS-VTL where the vehicles of a lane whose crossing times are close
form a platoon that reserves together, at most 8 vehicles (the paper's setting)."""

from __future__ import annotations

from harl_aim.control.aim import AIMController
from harl_aim.control.base import register_controller

MAX_PLATOON = 8


@register_controller("fcfs-vtl-platoon")
class FCFSVirtualTrafficLightPlatoon(AIMController):
    strict_fcfs = True
    group = "platoon"
    max_group = MAX_PLATOON
