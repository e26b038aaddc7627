"""The README's "Adding a controller" example runs as printed, through the Python API and the CLI
(plug-ins by module:Class and by entry point), and its controller is used."""

import json
import os
import re
import shlex
import subprocess
import sys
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


def _cli(cwd: Path, command: str, env: dict | None = None) -> subprocess.CompletedProcess:
    args = shlex.split(command)
    assert args[0] == "harl-aim"
    return subprocess.run([sys.executable, "-m", "harl_aim.cli", *args[1:]], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.sumo
def test_readme_controller_runs_from_the_cli(tmp_path):
    """The example saved as the README says, and the README's commands (made shorter) run it:
    `evaluate` in this process, `compare` in a Ray worker that imports it by its name."""
    text = README.read_text()
    code = next(b for b in re.findall(r"```python\n(.*?)```", text, re.S)
                if "register_controller" in b)
    (tmp_path / "crawl.py").write_text(code)
    commands = [line for block in re.findall(r"```sh\n(.*?)```", text, re.S)
                for line in block.splitlines() if "crawl:Crawl" in line]
    assert [c.split()[1] for c in commands] == ["evaluate", "compare"]
    short = " --duration 30 --warmup 10"
    evaluate = _cli(tmp_path, commands[0].replace(" --duration 300", short))
    assert evaluate.returncode == 0, evaluate.stderr
    metrics = json.loads((tmp_path / "runs/crawl/metrics.json").read_text())
    assert metrics["method"] == "crawl:Crawl" and metrics["vehicles_measured"] > 0
    compare = _cli(tmp_path, commands[1] + short + " --workers 1 --no-progress")
    assert compare.returncode == 0, compare.stderr
    assert "| crawl:Crawl |" in compare.stdout and "| reservation |" in compare.stdout
    run = tmp_path / "runs/vs-crawl/runs/crawl.Crawl/flow450/seed1"
    assert json.loads((run / "metrics.json").read_text())["method"] == "crawl:Crawl"


PLUGIN = '''
import numpy as np
from harl_aim.control import Command, Controller


class Slowpoke(Controller):
    def act(self, snap):
        cavs = snap.index[~snap.is_hv]
        return Command(vehicles=cavs, speeds=np.full(len(cavs), 3.0))


class NotAController:
    pass
'''


@pytest.mark.sumo
def test_entry_point_controllers_and_bad_plugins(tmp_path):
    site = tmp_path / "site"
    dist = site / "slowpoke_plugin-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: slowpoke-plugin\n"
                                   "Version: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[harl_aim.controllers]\nslowpoke = slowpoke_mod:Slowpoke\n"
        "broken = no_such_module:Thing\n")
    (site / "slowpoke_mod.py").write_text(PLUGIN)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(site), *filter(None, [os.environ.get("PYTHONPATH")])])}
    listed = _cli(tmp_path, "harl-aim evaluate --help", env)
    assert "slowpoke" in listed.stdout and "package.module:Class" in listed.stdout
    ok = _cli(tmp_path, "harl-aim evaluate --method slowpoke --duration 20 --warmup 10 "
              "--out out", env)
    assert ok.returncode == 0, ok.stderr
    assert json.loads((tmp_path / "out/metrics.json").read_text())["method"] == "slowpoke"
    for method, says in [
        ("broken", "entry point 'broken' (no_such_module:Thing) failed to load: "
                   "ModuleNotFoundError"),
        ("slowpoke_mod:NotAController", "is not a subclass of harl_aim.control.Controller"),
        ("slowpoke_mod:Nope", "module 'slowpoke_mod' has no 'Nope'"),
        ("no_such_module:Thing", "cannot import 'no_such_module'"),
        ("not a name:X", "unknown method 'not a name:X'"),
    ]:
        bad = _cli(tmp_path, f"harl-aim evaluate --method '{method}' --out bad", env)
        lines = bad.stderr.strip().splitlines()
        assert bad.returncode == 2 and len(lines) == 1 and says in lines[0], bad.stderr
        assert not (tmp_path / "bad").exists()
