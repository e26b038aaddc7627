"""`reservation`: Dresner and Stone's first-come-first-served reservation AIM (2004, 2008).

Each CAV, once at the front of its lane and within the request distance, asks for its own
trajectory through the junction; the manager grants it if no conflict point is reserved at
the times it needs, whatever earlier requests are still waiting. A refused CAV slows down
and asks again. HVs wait for a grant behind a virtual traffic light (docs/design.md says why
not FCFS-Light's green lanes); the front HV of a lane asks as it approaches, from
`HV_REQUEST_DISTANCE_M`, with bounds on any driving from its state on, so that a driver
granted in time never brakes for the light (docs/design.md, "HVs ask as they approach").
"""

from __future__ import annotations

from dataclasses import dataclass

from harl_aim.config import param
from harl_aim.control.aim import AIMConfig, AIMController
from harl_aim.control.base import register_controller

HV_REQUEST_DISTANCE_M = 70.0
"""An HV at the front of its lane asks from this distance to the line [m]: about where an IDM
driver at the top speed (15 m/s) begins to brake for a red light, its desired gap
s0 + vT + v^2 / (2 sqrt(ab)) = 2 + 15 x 1.5 + 225 / 5 = 69.5 m (docs/design.md)."""

MAX_WAIT_S = 30.0
"""A request refused this long [s] holds back later conflicting ones: without a cap, HVs asking
as they approach pass a waiting left turn again and again (up to 613 s at 900 veh/lane/h, HV
share 0.8; docs/design.md, "A cap on waiting")."""


@dataclass(frozen=True)
class ReservationConfig(AIMConfig):
    hv_request_distance: float = param(HV_REQUEST_DISTANCE_M, "an HV at the front of its lane "
                                       "asks as it approaches, once this close to the line "
                                       "(0: only once it waits there)", "m", ge=0)
    max_wait: float = param(MAX_WAIT_S, "a request refused for this long holds back every later "
                            "request that conflicts with it until it is granted (0: never)", "s",
                            ge=0)


@register_controller("reservation")
class Reservation(AIMController):
    strict_fcfs = False
    group = "single"
    settings_class = ReservationConfig
