"""Shared fixtures: the default generated intersection, built once per test session, and a
controller run in SUMO step by step.

Both run netconvert, so a test that uses them is marked `sumo`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harl_aim.control import make_controller
from harl_aim.evaluate import RunConfig, control_step, pin_blas_branch
from harl_aim.metrics import Recorder
from harl_aim.scenario import Scenario, ScenarioConfig, build_scenario
from harl_aim.sim.simulation import Simulation

# the products of the suite's own process take the path `harl-aim`'s do, so a learned run in
# a test is the same run as the command's
pin_blas_branch()


@pytest.fixture(scope="session")
def default_scenario(tmp_path_factory: pytest.TempPathFactory) -> Scenario:
    folder: Path = tmp_path_factory.mktemp("default_scenario")
    return build_scenario(ScenarioConfig(), folder, end_time=60.0, seed=1)


@pytest.fixture
def run_controller(tmp_path: Path):
    """Run a controller by name in SUMO from t = 0 (no warm-up): returns the scenario, the
    controller, the records and the time each vehicle's front first crossed its stop line."""

    def run(method: str, *, settings=None, demand=None, flow=600.0, hv_share=0.8,
            duration=240.0, seed=2):
        run_cfg = RunConfig(duration=duration, warmup=0.0)
        sc = build_scenario(ScenarioConfig(flow=flow, hv_share=hv_share), tmp_path,
                            end_time=run_cfg.end_time, seed=seed, demand=demand)
        ctrl = make_controller(method, settings=settings)
        rec = Recorder(len(sc.demand), sc.net.path_lengths, run_cfg.step_length)
        entered = np.full(len(sc.demand), np.nan)
        with Simulation(sc, signalized=ctrl.signalized) as sim:
            ctrl.reset(sc, sim.signal_links)
            for _ in range(round(run_cfg.end_time / run_cfg.step_length)):
                snap = control_step(sim, ctrl, rec)
                inside = snap.index[snap.dist_to_stop < 0]
                entered[inside] = np.fmin(entered[inside], snap.time)
        return sc, ctrl, rec, entered

    return run


OWN_NETS = ("t-junction", "four-way-3", "five-arms", "traffic-light")
"""Nets built with netconvert's defaults (turnarounds included), as a user would build them."""


def own_net(name: str, folder: Path) -> Path:
    from harl_aim.scenario.examples import five_arms, four_way, four_way_three_lanes, t_junction

    build = {"t-junction": t_junction, "four-way-3": four_way_three_lanes,
             "five-arms": five_arms,
             "traffic-light": lambda f, **kw: four_way(f, junction="traffic_light", **kw)}[name]
    return build(folder, turnarounds=True)
