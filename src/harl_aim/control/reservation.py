"""`reservation`: Dresner and Stone's first-come-first-served reservation AIM (2004, 2008).

Each CAV, once at the front of its lane and within the request distance, asks for its own
trajectory through the junction; the manager grants it if no conflict point is reserved at
the times it needs, whatever earlier requests are still waiting. A refused CAV slows down
and asks again. HVs are served as in FCFS-VTL: from standstill at the line, behind a virtual
traffic light (docs/design.md says why not FCFS-Light's green lanes).
"""

from __future__ import annotations

from harl_aim.control.aim import AIMController
from harl_aim.control.base import register_controller


@register_controller("reservation")
class Reservation(AIMController):
    strict_fcfs = False
    group = "single"
