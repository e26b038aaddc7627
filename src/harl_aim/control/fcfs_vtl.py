"""`fcfs-vtl`: first-come-first-served reservation with a virtual traffic light for humans
(Ferreira et al. 2010). Requests are served strictly in order of arrival at the front of their
lane: a request waits while an earlier one on a conflicting movement waits. The HVs directly
behind a granted vehicle (up to the next CAV) follow it through on the same grant.
"""

from __future__ import annotations

from harl_aim.control.aim import MAX_PLATOON, AIMController
from harl_aim.control.base import register_controller


@register_controller("fcfs-vtl")
class FCFSVirtualTrafficLight(AIMController):
    strict_fcfs = True
    group = "hv-followers"
    max_group = MAX_PLATOON
