"""Intersection geometry, seeded demand, SUMO net/route/config files and conflict points."""

from harl_aim.scenario.build import Scenario, build_scenario
from harl_aim.scenario.config import FLOW_LEVELS, WINDOW_START_M, ScenarioConfig, VehicleSpec

__all__ = ["FLOW_LEVELS", "WINDOW_START_M", "Scenario", "ScenarioConfig", "VehicleSpec",
           "build_scenario"]
