"""A lone CAV held at 15 m/s crosses the 30 m + junction window in distance / speed."""

import numpy as np
import pytest

from harl_aim.control import make_controller
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.scenario.demand import Demand

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("movement", [1, 2, 5, 14])  # straight movements, both lanes
def test_single_cav_crosses_in_free_flow_time(tmp_path, movement):
    demand = Demand(depart=np.array([1.0]), movement=np.array([movement]),
                    is_hv=np.array([False]))
    run = RunConfig(duration=40.0, warmup=0.0)
    sc = build_scenario(ScenarioConfig(), tmp_path, end_time=run.end_time, seed=1,
                        demand=demand)
    rec = run_scenario(sc, make_controller("no-control"), run)
    free_flow = (run.window_start + sc.net.movements[movement].path_length) / 15.0
    assert abs((rec.t_exit[0] - rec.t_enter[0]) - free_flow) <= run.step_length
    assert rec.t_enter[0] > rec.depart[0]
