"""The scenario's settings: geometry of the generated intersection, demand, and vehicle types."""

from __future__ import annotations

from dataclasses import dataclass

from harl_aim.config import check_fields, param

#: The paper's named demand levels (Tables 4-6) [veh/lane/h].
FLOW_LEVELS = {"low": 450.0, "medium": 900.0, "high": 1200.0}

WINDOW_START_M = 30.0
"""Distance before the stop line [m] where the measurement window of t_cross and F starts: the
paper's 30 m "boundary of intersection area" (docs/design.md, "Crossing window")."""

CONTROL_ZONE_M = 150.0
"""Default length of the control zone before the stop line [m], where the learned methods drive
the CAVs (their optimization area) and where waiting vehicles make a stall a deadlock: 10 s at
the 15 m/s speed limit, with room on the 250 m approaches for queues behind it."""


@dataclass(frozen=True)
class ScenarioConfig:
    """One intersection and its demand; every field has a unit and a checked range."""

    flow: float = param(450.0, "arrival rate on each incoming lane (Poisson)", "veh/lane/h",
                        gt=0, le=3600)
    hv_share: float = param(0.8, "share of human-driven vehicles among arrivals", "", ge=0, le=1)
    turn_share: float = param(0.25, "share of a lane's arrivals that turn (left lane: left, "
                              "right lane: right)", "", ge=0, le=1)
    approach_length: float = param(250.0, "length of each incoming road, stop line to its start",
                                   "m", ge=160, le=2000)
    exit_length: float = param(100.0, "length of each outgoing road", "m", ge=20, le=2000)
    lane_width: float = param(3.2, "width of every lane", "m", ge=2.5, le=5)
    speed_limit: float = param(15.0, "speed limit on every road", "m/s", gt=0, le=40)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class VehicleSpec:
    """Physical parameters shared by both vehicle types (the paper's Table 3)."""

    length: float = param(5.0, "vehicle length", "m", gt=0)
    width: float = param(1.8, "vehicle width", "m", gt=0)
    accel: float = param(2.5, "maximum acceleration", "m/s^2", gt=0)
    decel: float = param(5.0, "maximum deceleration", "m/s^2", gt=0)
    max_speed: float = param(15.0, "maximum speed", "m/s", gt=0)
    min_gap: float = param(2.0, "standstill gap kept behind the leader", "m", ge=0)
    hv_comfort_decel: float = param(2.5, "IDM comfortable deceleration b of human drivers",
                                    "m/s^2", gt=0)
    hv_headway: float = param(1.5, "IDM desired time headway T of human drivers", "s", gt=0)

    def __post_init__(self) -> None:
        check_fields(self)
