"""examples/table_rule.py: HARL's decision process driven by the table's clash signal alone."""

from pathlib import Path

import numpy as np
import pytest

from harl_aim.control.base import make_controller
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.rl.collect import Collector
from harl_aim.rl.config import TrainConfig
from harl_aim.rl.hierarchy import AGENTS
from harl_aim.rl.process import learned_method
from harl_aim.scenario import ScenarioConfig, build_scenario

pytestmark = pytest.mark.sumo
ROOT = Path(__file__).resolve().parent.parent


def test_the_rule_brakes_every_clashing_cav_as_hard_as_its_agent_can_and_speeds_up_the_rest(
        tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    name = "examples.table_rule:TableRule"
    controller = make_controller(name)
    seen = {True: 0, False: 0}
    process_class = learned_method("harl")
    rule = process_class.table_rule

    def checked(process, batch):
        actions = rule(process, batch)
        assert process is controller.process
        row = {int(v): r for r, v in enumerate(process.snap.index)}
        for vehicle, action in zip(batch.vehicles, actions):
            clash = bool(process.table.clash[row[int(vehicle)]])
            spec = AGENTS[batch.agent]
            assert action == pytest.approx(spec.low if clash else spec.high)
            seen[clash] += 1
        return actions

    monkeypatch.setattr(process_class, "table_rule", checked)
    run = RunConfig(method=name, duration=60.0, warmup=0.0, seed=1)
    scenario = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.2), tmp_path / "scenario",
                              end_time=run.end_time, seed=1, step_length=run.step_length)
    run_scenario(scenario, controller, run)
    assert seen[True] > 0 and seen[False] > 0, seen  # both branches were taken


def test_table_probe_refuses_a_missing_policy_and_bad_times_in_one_line(tmp_path):
    import subprocess
    import sys

    probe = [sys.executable, str(ROOT / "scripts" / "table_probe.py")]
    policy = tmp_path / "policy.pt"
    for args, says in (([str(policy)], "is not a policy file"),
                       ([str(ROOT / "src/harl_aim/policies/harl/policy.pt"), "--until", "100"],
                        "--until > 300 s")):
        proc = subprocess.run(probe + args, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and says in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("start", ["table-rule", "uniform"])
def test_the_start_actions_follow_the_rule_with_noise_or_are_uniform(tmp_path, start):
    """Before learning starts, `--start-actions table-rule` gives each CAV the rule's action
    plus noise of a quarter of the range: on average within 0.3 of the range of it, where
    uniform actions lie half the range from it."""
    cfg = TrainConfig(start_actions=start, warmup=10.0, episode_length=120.0, seed=3)
    collector = Collector(cfg, ScenarioConfig(flow=900.0, hv_share=0.2), None,
                          folder=tmp_path)
    collector.start(1)
    act, gaps, clashes = collector._act, [], set()

    def watched(batch, explore):
        process = collector._process
        target = process.table_rule(batch)
        actions = act(batch, explore)
        low, high = process.action_bounds(batch.agent)
        gaps.extend(np.abs(actions - target) / (high - low))
        clashes.update(target == low)
        return actions

    collector._act = watched
    collector.collect(400, explore=True)
    collector.close()
    assert len(gaps) > 200 and clashes == {True, False}
    assert (np.mean(gaps) < 0.3) == (start == "table-rule"), np.mean(gaps)
