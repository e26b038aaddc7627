"""libsumo (in-process, the default) and TraCI (socket, used for sumo-gui) give the same run."""

import numpy as np
import pytest

from harl_aim.control import make_controller
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.scenario import ScenarioConfig, build_scenario

pytestmark = pytest.mark.sumo


def test_traci_and_libsumo_records_are_identical(tmp_path):
    run = RunConfig(duration=60.0, warmup=0.0)
    sc = build_scenario(ScenarioConfig(flow=600.0, hv_share=0.5), tmp_path, end_time=60.0,
                        seed=5)
    a = run_scenario(sc, make_controller("fixed-time"), run, backend="libsumo")
    b = run_scenario(sc, make_controller("fixed-time"), run, backend="traci")
    assert np.isfinite(a.t_exit).sum() > 10
    for field in ("depart", "t_enter", "t_exit", "fuel_window_mg", "time_loss"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
