"""Deadlocks: a run in which nothing leaves the junction while vehicles wait in the control zone
is reported as deadlocked, from the right moment; one where traffic flows is not."""

import math

import numpy as np
import pytest

from harl_aim.control import Command, Controller, make_controller
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.metrics import summarize
from harl_aim.metrics.recorder import STOPPED_M_S
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.scenario.config import CONTROL_ZONE_M

pytestmark = pytest.mark.sumo


class StopAtTheLine(Controller):
    """Every CAV slows to a stop 3 m before its stop line and stays there."""

    name = "stop-at-the-line"

    def __init__(self) -> None:
        self.first_wait = math.nan
        """The first step with a vehicle standing in the control zone [s]."""

    def act(self, snap):
        waiting = (snap.dist_to_stop > 0) & (snap.dist_to_stop <= CONTROL_ZONE_M) & \
            (snap.speed < STOPPED_M_S)
        if waiting.any() and math.isnan(self.first_wait):
            self.first_wait = snap.time
        near = ~snap.is_hv & (snap.dist_to_stop < 60.0)
        return Command(snap.index[near], np.clip((snap.dist_to_stop[near] - 3.0) * 0.3, 0, 15))


def test_a_locked_junction_is_deadlocked_from_its_first_wait(tmp_path):
    sc = build_scenario(ScenarioConfig(flow=600.0, hv_share=0.0), tmp_path, end_time=200.0,
                        seed=5)
    controller = StopAtTheLine()
    run = RunConfig(duration=180.0, warmup=20.0, deadlock_after=60.0)
    summary = summarize(run_scenario(sc, controller, run), run.warmup, run.end_time)
    assert not math.isnan(controller.first_wait) and controller.first_wait < 140.0
    assert summary.throughput_veh_per_hour == 0
    assert summary.deadlocked == 1
    assert summary.deadlock_start_s == pytest.approx(controller.first_wait)
    # with more patience than the run has left, the same run is not (yet) deadlocked
    patient = RunConfig(duration=180.0, warmup=20.0,
                        deadlock_after=200.0 - controller.first_wait + 1.0)
    late = summarize(run_scenario(sc, StopAtTheLine(), patient), patient.warmup,
                     patient.end_time)
    assert late.deadlocked == 0 and math.isnan(late.deadlock_start_s)


def test_priority_junction_at_450_is_not_deadlocked(tmp_path):
    sc = build_scenario(ScenarioConfig(flow=450.0, hv_share=0.8), tmp_path, end_time=660.0,
                        seed=1)
    run = RunConfig(method="sumo-priority", duration=600.0, warmup=60.0)
    summary = summarize(run_scenario(sc, make_controller("sumo-priority"), run), run.warmup,
                        run.end_time)
    assert summary.throughput_veh_per_hour > 1000 and summary.deadlocked == 0
