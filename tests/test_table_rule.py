"""examples/table_rule.py: HARL's decision process driven by the table's clash signal alone."""

from pathlib import Path

import numpy as np
import pytest

from harl_aim.control.base import make_controller
from harl_aim.errors import UsageError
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

    def checked(process, batch, which="stop"):
        assert which == "stop"
        actions = rule(process, batch, which)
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


def test_the_rolling_rule_keeps_a_clashing_cav_able_to_stop_before_its_line(tmp_path):
    """Under `roll`, HARL's upper agents always get their lowest action (0, so that each step
    is the lower agent's), a CAV that does not clash the highest, and one that clashes the
    speed change towards the highest speed from which it can stop 1 m before its line at
    2 m/s^2 one decision on (never faster, unless it already brakes as hard as it may); most
    keep rolling, braking less than that. Past its line a clashing CAV does the same towards
    the next conflict point it has not reached while it can still stop before it at its
    strongest braking (2.75 m/s^2 at 0.2 s), and otherwise goes on (the highest action)."""
    from harl_aim.rl.process import ROLL_MARGIN_M, HierarchicalProcess

    # a fixed policy file, for its table: under the paper's right of way (the shipped policy's
    # table gives way to HVs) the CAVs inside the junction clash in these 120 s
    controller = make_controller("harl", str(ROOT / "candidates/harl-imitate/policy.pt"))
    run = RunConfig(method="harl", duration=120.0, warmup=0.0, seed=1)
    scenario = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.2), tmp_path / "scenario",
                              end_time=run.end_time, seed=1, step_length=run.step_length)
    seen = {"upper": 0, "go": 0, "roll": 0, "brake": 0, "inside": 0}

    def roll(batch):
        process = controller.process
        actions = HierarchicalProcess.table_rule(process, batch, "roll")
        spec = AGENTS[batch.agent]
        if batch.agent in (1, 3):
            assert np.all(actions == spec.low)
            seen["upper"] += len(actions)
            return actions
        snap = process.snap
        row = {int(v): r for r, v in enumerate(snap.index)}
        ahead = process._tables.to_next_point(snap.movement, snap.dist_to_stop)
        for vehicle, action in zip(batch.vehicles, actions):
            r = row[int(vehicle)]
            d, v, dt = snap.dist_to_stop[r], snap.speed[r], process.period
            stop_at = d if d > 0 else ahead[r]
            inside_can_stop = v ** 2 <= 2 * 2.75 * max(stop_at - v * dt, 0.0)
            if not process.table.clash[r] or (d <= 0 and not inside_can_stop):
                assert action == pytest.approx(spec.high)
                seen["go"] += 1
                continue
            held = process.upper_action[vehicle] / 4
            can_stop = np.sqrt(2 * 2.0 * max(stop_at - ROLL_MARGIN_M - v * dt, 0.0))
            assert v + held + action <= can_stop + 1e-5 or action == pytest.approx(spec.low)
            seen["brake" if action == pytest.approx(spec.low) else "roll"] += 1
            seen["inside"] += d <= 0
        return actions

    controller.policy.act = roll
    run_scenario(scenario, controller, run)
    assert min(seen.values()) > 0 and seen["roll"] > seen["brake"], seen
    with pytest.raises(UsageError, match="stop, roll"):
        controller.process.table_rule(next(iter(controller.process.batches().values())), "halt")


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


@pytest.mark.parametrize("start, rule", [("table-rule", "stop"), ("uniform", "stop"),
                                         ("table-rule", "roll")])
def test_the_start_actions_follow_the_rule_with_noise_or_are_uniform(tmp_path, start, rule):
    """Before learning starts, `--start-actions table-rule` gives each CAV the rule's action
    (`--rule`'s) plus noise of a quarter of the range: on average within 0.3 of the range of
    it, where uniform actions lie half the range from it. The table settings of training reach
    the decisions."""
    cfg = TrainConfig(start_actions=start, rule=rule, warmup=10.0, episode_length=120.0, seed=3,
                      hv_right_of_way=int(rule == "roll"), turn_speeds=int(rule == "roll"))
    collector = Collector(cfg, ScenarioConfig(flow=900.0, hv_share=0.2), None,
                          folder=tmp_path)
    table = collector.decision.reservation
    assert table.hv_right_of_way == table.turn_speeds == int(rule == "roll")
    collector.start(1)
    act, gaps, clashes = collector._act, [], set()

    def watched(batch, explore):
        process = collector._process
        target = process.table_rule(batch, rule)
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
