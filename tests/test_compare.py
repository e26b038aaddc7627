"""`harl-aim compare`: bad input, a small grid on Ray, restart, interruption, tables."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from harl_aim.report.stats import mean_ci

ROOT = Path(__file__).resolve().parents[1]


def compare(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harl_aim.cli", "compare", "--no-progress",
                           *args], capture_output=True, text=True, cwd=ROOT, timeout=600, **kw)


@pytest.mark.parametrize(("args", "says"), [
    (["--methods", "fixed-time,nope"], "unknown method 'nope'"),
    (["--methods", "fixed-time", "--flows", ","], "--flows needs at least one value"),
    (["--methods", "fixed-time", "--flows", "450,-3"], "--flows: each flow must be in (0, 3600]"),
    (["--methods", "fixed-time", "--seeds", "0"], "--seeds must be >= 1 (got 0)"),
    (["--methods", "fixed-time", "--address", "127.0.0.1:9"], "cannot reach a Ray cluster"),
    (["--methods", "fixed-time", "--checkpoint", "harl=x.pt"], "--checkpoint must be METHOD=PATH"),
    (["--methods", "harl", "--checkpoint", "harl=missing.pt"], "missing.pt does not exist"),
])
def test_bad_input_one_line_exit_2(tmp_path, args, says):
    proc = compare("--out", str(tmp_path / "out"), *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], proc.stderr
    assert not (tmp_path / "out").exists()


def test_mean_ci_against_hand_computation():
    mean, half = mean_ci([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert half == pytest.approx(4.303 * 1.0 / 3 ** 0.5)  # t(0.975, 2) x s / sqrt(n)
    assert mean_ci([5.0])[1] != mean_ci([5.0])[1]  # NaN: no interval from one seed


@pytest.mark.sumo
@pytest.mark.slow
def test_grid_runs_tables_and_restart(tmp_path):
    args = ["--methods", "fixed-time,lqf", "--flows", "300,600", "--seeds", "2",
            "--duration", "60", "--warmup", "30", "--out", str(tmp_path), "--workers", "2"]
    first = compare(*args)
    assert first.returncode == 0, first.stderr
    assert "8 runs: 0 already complete, 8 to run" in first.stdout
    for flow in ("300", "600"):
        md = (tmp_path / "tables" / f"flow{flow}.md").read_text()
        assert "| fixed-time |" in md and "| lqf |" in md and " ± " in md
        assert (tmp_path / "tables" / f"flow{flow}.tex").read_text().count(r"\\") >= 3
        rows = (tmp_path / "tables" / f"flow{flow}.csv").read_text().splitlines()
        assert len(rows) == 3 and rows[0].startswith("flow_veh_per_lane_h,method,seeds")
    metrics = tmp_path / "runs" / "lqf" / "flow300" / "seed2" / "metrics.json"
    assert json.loads(metrics.read_text())["method"] == "lqf"
    stamp = metrics.stat().st_mtime_ns
    again = compare(*args)
    assert again.returncode == 0 and "8 already complete, 0 to run" in again.stdout
    assert metrics.stat().st_mtime_ns == stamp
    # a run whose results were damaged is run again, and only that one
    metrics.write_text("{broken")
    third = compare(*args)
    assert "7 already complete, 1 to run" in third.stdout
    assert json.loads(metrics.read_text())["method"] == "lqf"
    # other controller settings: the runs of that controller only are run again, and say so
    fourth = compare(*args, "--set", "lqf.min_green=12")
    assert fourth.returncode == 0, fourth.stderr
    assert "8 runs: 4 already complete, 4 to run" in fourth.stdout
    config = json.loads((metrics.parent / "config.json").read_text())
    assert config["controller"]["lqf"]["min_green"] == 12.0
    # another net: every run is run again, on that net
    from harl_aim.scenario.examples import t_junction

    net = t_junction(tmp_path / "net")
    fifth = compare(*args, "--set", "lqf.min_green=12", "--net", str(net))
    assert fifth.returncode == 0, fifth.stderr
    assert "8 runs: 0 already complete, 8 to run" in fifth.stdout
    config = json.loads((metrics.parent / "config.json").read_text())
    assert config["net"] == str(net)
    from harl_aim.scenario.netfile import read_net

    assert len(read_net(metrics.parent / "scenario" / "intersection.net.xml").movements) == 6


def _as_from_a_terminal() -> None:
    # a suite run as a background job (`pytest &`, nohup) starts with SIGINT ignored, and a
    # child inherits that: it would never see the Ctrl-C (it ran on, exit 0, or past the timeout)
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _still_running(session: int) -> list[str]:
    """Live processes of the session the comparison was started in, at any depth."""
    ps = subprocess.run(["ps", "-eo", "sid=,pid=,stat=,args="], capture_output=True, text=True)
    return [line for line in ps.stdout.splitlines()
            if line.split()[0] == str(session) and not line.split()[2].startswith("Z")]


@pytest.mark.sumo
@pytest.mark.parametrize("when, sig", [("starting", signal.SIGINT), ("running", signal.SIGINT),
                                       ("running", signal.SIGTERM)])
def test_ctrl_c_leaves_no_half_written_results(tmp_path, when, sig):
    """Ctrl-C (SIGINT to the terminal's process group) or `kill PID` (SIGTERM to the command
    alone: Ray's own handler for it, which ended the process with a stack trace and left the
    scratch folders, is replaced by ours once Ray is up)."""
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "harl_aim.cli", "compare", "--no-progress", "--methods",
         "fixed-time", "--flows", "900", "--seeds", "2", "--duration", "3600",
         "--out", str(out), "--workers", "2"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True, preexec_fn=_as_from_a_terminal)
    try:
        assert "2 to run" in proc.stdout.readline()
        if when == "starting":
            time.sleep(2.0)  # Ray is being imported or started
        else:
            deadline = time.time() + 180  # until a run is simulating (slow when loaded)
            while not list(out.glob("runs/*/*/.*.tmp-*")):
                if proc.poll() is not None:
                    pytest.fail(f"ended before Ctrl-C:\n{proc.stderr.read()}")
                assert time.time() < deadline, "no run started in 180 s"
                time.sleep(0.5)
            time.sleep(2.0)
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)
        else:
            os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 128 + sig, err
        assert err.strip().splitlines() == [
            "harl-aim: interrupted; 0 of 2 runs are complete, the same command continues"], err
        assert _still_running(proc.pid) == []
        assert [p for p in out.rglob("*") if p.is_file()] == []
        assert not (out / "tables").exists()
    finally:
        for line in _still_running(proc.pid):  # what a failure left, so it does not run on
            with contextlib.suppress(ProcessLookupError):
                os.kill(int(line.split()[1]), signal.SIGKILL)


@pytest.mark.sumo
@pytest.mark.slow
def test_a_run_whose_worker_is_killed_runs_again_and_the_others_go_on(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "harl_aim.cli", "compare", "--no-progress", "--methods",
         "fixed-time", "--flows", "900", "--seeds", "2", "--duration", "900", "--warmup", "60",
         "--out", str(out), "--workers", "2"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    try:
        deadline = time.time() + 180
        while not (scratch := list(out.glob("runs/*/*/.seed1.tmp-*"))):
            assert proc.poll() is None and time.time() < deadline, proc.stderr.read()
            time.sleep(0.2)
        # the scratch folder is named after the worker's pid: SIGKILL that worker mid-run
        os.kill(int(scratch[0].name.rsplit("-", 1)[1]), signal.SIGKILL)
        stdout, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err
    assert "fixed-time flow=900 seed=1: its worker died" in stdout + err
    for seed in (1, 2):
        assert (out / "runs" / "fixed-time" / "flow900" / f"seed{seed}" / "metrics.json").is_file()
    assert not list(out.rglob(".*.tmp-*")) and not list(out.rglob("*.failed.log"))


def test_deadlocked_runs_are_listed_with_their_start(tmp_path, monkeypatch):
    from harl_aim.evaluate import RunConfig
    from harl_aim.experiments import grid, runner
    from harl_aim.scenario import ScenarioConfig

    specs = []
    for seed, locked in ((1, False), (2, True)):
        folder = tmp_path / f"seed{seed}"
        folder.mkdir()
        (folder / "metrics.json").write_text(json.dumps(
            {"deadlocked": int(locked), "deadlock_start_s": 1234.5 if locked else float("nan")}))
        specs.append(runner.RunSpec("reservation", 900.0, seed, RunConfig(), ScenarioConfig(),
                                    folder))
    monkeypatch.setattr(runner, "is_complete", lambda spec: True)
    assert grid.deadlocks(specs) == [("reservation flow=900 seed=2", 1234.5)]


BROKEN = '''
from harl_aim.control import Command, Controller


class WrongSignal(Controller):
    """Asks SUMO for a signal state of the wrong length: SUMO refuses it inside the run."""

    signalized = True

    def act(self, snap):
        return Command(signal="G") if snap.time > 5 else Command()
'''


@pytest.mark.sumo
def test_a_run_whose_sumo_fails_is_one_line_and_the_others_go_on(tmp_path):
    (tmp_path / "broken_ctl.py").write_text(BROKEN)
    proc = subprocess.run(
        [sys.executable, "-m", "harl_aim.cli", "compare", "--no-progress", "--methods",
         "broken_ctl:WrongSignal,fixed-time", "--flows", "450", "--seeds", "1", "--duration",
         "30", "--warmup", "10", "--workers", "1", "--out", "out"],
        cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1
    failed = [line for line in proc.stderr.splitlines() if line.startswith("failed:")]
    assert len(failed) == 1 and "broken_ctl:WrongSignal flow=450 seed=1" in failed[0]
    log = tmp_path / "out/runs/broken_ctl.WrongSignal/flow450/seed1.failed.log"
    assert log.is_file() and "Traceback" in log.read_text()
    assert not (tmp_path / "out/runs/broken_ctl.WrongSignal/flow450/seed1").exists()
    assert "| fixed-time |" in proc.stdout  # the other run went on, and its table is there
    assert not list((tmp_path / "out").rglob(".*.tmp-*"))


def _kept_run(folder, config):
    """A complete run's files in `folder`, recorded with `config`; its summary."""
    import dataclasses

    from harl_aim.evaluate import RESULT_FILES
    from harl_aim.metrics.aggregate import Summary

    summary = {f.name: 1 for f in dataclasses.fields(Summary)}
    for name in RESULT_FILES:
        (folder / name).write_text("")
    (folder / "config.json").write_text(json.dumps(config))
    (folder / "metrics.json").write_text(json.dumps(summary))
    return Summary(**summary)


def test_a_complete_run_is_known_by_its_policy_digest_not_its_path(tmp_path):
    """A clone elsewhere reuses a run of the same policy; a retrained policy runs again."""
    from harl_aim.evaluate import reusable

    config = {"run": {"method": "harl", "seed": 1}, "demand": "poisson",
              "policy": {"path": "/one/clone/policy.pt", "sha256": "ab12"}}
    kept = _kept_run(tmp_path, config)
    moved = {**config, "policy": {"path": "/another/clone/policy.pt", "sha256": "ab12"}}
    assert reusable(tmp_path, moved) == kept
    retrained = {**config, "policy": {"path": "/one/clone/policy.pt", "sha256": "cd34"}}
    assert reusable(tmp_path, retrained) is None
    assert reusable(tmp_path, {**config, "run": {"method": "harl", "seed": 2}}) is None


def test_a_learned_run_recorded_before_follow_lanes_is_reused_without_it_only(tmp_path):
    """A record of a learned run from before `DecisionConfig.follow_lanes` left following to
    SUMO: the same run as one with it off, not as one with it on."""
    from harl_aim.evaluate import reusable

    old = {"run": {"method": "harl", "seed": 1}, "demand": "poisson",
           "controller": {"decision": {"hold_rule": 0, "decision_period": 0.2}}}
    kept = _kept_run(tmp_path, old)

    def at(follow_lanes):
        return {**old, "controller": {"decision": {**old["controller"]["decision"],
                                                   "follow_lanes": follow_lanes}}}

    assert reusable(tmp_path, at(0)) == kept
    assert reusable(tmp_path, at(1)) is None


@pytest.mark.parametrize("part, added, other", [
    ("reservation", ("clearance", "order", "hv_right_of_way", "hv_gap", "turn_speeds",
                     "queues", "order_by", "standing_hvs", "hvs_give_way", "front_hvs",
                     "follow_own", "waiting_credit", "wait_inside",
                     "lane_queues", "hvs_wait_inside"),
     {"clearance": 2.3, "order": "entered", "hv_right_of_way": 1, "hv_gap": 2.0,
      "turn_speeds": 1, "queues": 1, "order_by": "time", "standing_hvs": 1,
      "hvs_give_way": 1, "front_hvs": 1, "follow_own": 1, "waiting_credit": 0.5,
      "wait_inside": 1, "lane_queues": 1, "hvs_wait_inside": 1}),
    ("observation", ("ego_conflict",), {"ego_conflict": "clash"}),
])
def test_a_run_recorded_before_a_setting_is_reused_at_its_default_only(tmp_path, part, added,
                                                                        other):
    """A record without a table setting (the clearance, the order, HVs' right of way, its gap,
    the turn speeds, and the others added since) or an observation setting (ego_conflict) was
    made at its default (no clearance, the paper's order and in-conflict flag, ...): it is the
    same run as one at the defaults, and not one at another value."""
    import dataclasses

    from harl_aim.evaluate import reusable
    from harl_aim.reservation.table import ReservationConfig
    from harl_aim.rl.observations import ObservationConfig

    now = dataclasses.asdict({"reservation": ReservationConfig(),
                              "observation": ObservationConfig()}[part])
    old = {"run": {"method": "harl", "seed": 1}, "demand": "poisson",
           "controller": {"decision": {"hold_rule": 1,
                                       part: {k: v for k, v in now.items() if k not in added}}}}
    kept = _kept_run(tmp_path, old)

    def at(**changes):
        return {**old, "controller": {"decision": {"hold_rule": 1, part: {**now, **changes}}}}

    assert reusable(tmp_path, at()) == kept
    for key, value in other.items():
        assert reusable(tmp_path, at(**{key: value})) is None
