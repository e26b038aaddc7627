"""The README's "Adding a controller" example runs as printed, and its controller is used."""

import re
from pathlib import Path

import numpy as np
import pytest

from harl_aim.control import CONTROLLERS, make_controller
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.scenario import WINDOW_START_M, ScenarioConfig, build_scenario
from harl_aim.scenario.demand import Demand

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.sumo
def test_readme_controller_example(tmp_path):
    code = next(b for b in re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
                if "register_controller" in b)
    exec(compile(code, "README.md", "exec"), {})
    try:
        demand = Demand(depart=np.array([1.0]), movement=np.array([1]), is_hv=np.array([False]))
        run = RunConfig(duration=60.0, warmup=0.0)
        sc = build_scenario(ScenarioConfig(), tmp_path, end_time=60.0, seed=1, demand=demand)
        rec = run_scenario(sc, make_controller("crawl"), run)
        free_flow = (WINDOW_START_M + sc.net.movements[1].path_length) / 15.0
        # held at 5 m/s from 50 m before the stop line: far slower than free flow
        assert rec.t_exit[0] - rec.t_enter[0] > 2.5 * free_flow
    finally:
        CONTROLLERS.pop("crawl", None)


@pytest.mark.sumo
def test_readme_environment_example():
    code = next(b for b in re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
                if "parallel_env" in b)
    short = code.replace("hv_share=0.2)", "hv_share=0.2, episode_length=20, warmup=10)")
    assert short != code  # the example is the one shown, made shorter
    scope: dict = {}
    exec(compile(short, "README.md", "exec"), scope)
    assert scope["env"].agents == []  # the loop ran to the end of the episode
