"""HARL's four agents (the paper's Table 1), the zones they serve, and how their actions make
one speed change per CAV.

Agents 1 (upper) and 2 (lower) drive a CAV in the optimization area, the control zone before
the stop line; agents 3 (upper) and 4 (lower) inside the junction. An upper agent decides every
2 s, a lower one every 0.5 s; the speed change applied at each lower decision is
a_upper / N + a_lower (N = 2 s / 0.5 s = 4), limited by the vehicles' deceleration and
acceleration over dt = 0.5 s and so that the new speed stays in [0, v_max]; it is 0 for a
vehicle whose assignment holds after an adaptive clash (the paper's rule).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.scenario.config import VehicleSpec

AREA, JUNCTION, OUTSIDE = 0, 1, 2


@dataclass(frozen=True)
class AgentSpec:
    agent: int
    zone: int
    action_length: float
    """[s]"""
    low: float
    """Smallest action: a speed change [m/s]."""
    high: float


AGENTS = {
    1: AgentSpec(1, AREA, 2.0, 0.0, 2.0),
    2: AgentSpec(2, AREA, 0.5, -0.55, 0.4),
    3: AgentSpec(3, JUNCTION, 2.0, 0.0, 2.0),
    4: AgentSpec(4, JUNCTION, 0.5, -0.55, 0.4),
}
#: Lower action length dt [s] and the ratio N of upper to lower action length.
LOWER_DT = AGENTS[2].action_length
N_RATIO = round(AGENTS[1].action_length / LOWER_DT)


def speed_change_bounds(vehicles: VehicleSpec, dt: float = LOWER_DT) -> tuple[float, float]:
    """The largest speed changes [m/s] a vehicle can make over `dt`: (-decel dt, accel dt)."""
    return -vehicles.decel * dt, vehicles.accel * dt


def zone_of(dist_to_stop: np.ndarray, path_length: np.ndarray,
            control_zone: float) -> np.ndarray:
    """AREA within `control_zone` m before the stop line, JUNCTION until the exit, else
    OUTSIDE (before the area or after the junction)."""
    return np.where((dist_to_stop > 0) & (dist_to_stop <= control_zone), AREA,
                    np.where((dist_to_stop <= 0) & (dist_to_stop > -path_length), JUNCTION,
                             OUTSIDE))


def compose_action(a_upper: np.ndarray, a_lower: np.ndarray, speed: np.ndarray,
                   hold: np.ndarray, vehicles: VehicleSpec, dt: float = LOWER_DT,
                   n_ratio: int = N_RATIO) -> np.ndarray:
    """Speed change [m/s] applied over the next lower step for each CAV."""
    a = np.clip(np.asarray(a_upper) / n_ratio + np.asarray(a_lower),
                *speed_change_bounds(vehicles, dt))
    a = np.clip(speed + a, 0.0, vehicles.max_speed) - speed
    return np.where(hold, 0.0, a)
