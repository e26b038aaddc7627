"""The `harl-aim` command in a subprocess: output, saved files, determinism, bad input."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def harl_aim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harl_aim.cli", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=600)


@pytest.mark.parametrize(("args", "says"), [
    (["--flow", "-5"], "--flow must be in (0, 3600] veh/lane/h (got -5)"),
    (["--hv-share", "1.5"], "--hv-share must be in [0, 1] (got 1.5)"),
    (["--duration", "0"], "--duration must be in (0, 86400] s (got 0)"),
    (["--method", "nope"], "unknown method 'nope'; known:"),
    (["--net", "does/not/exist.net.xml"], "net file not found: does/not/exist.net.xml"),
    (["--net", "pyproject.toml"], "is not valid XML"),
    (["--net", "src"], "net file src is a folder; give the .net.xml file in it"),
    (["--flow", "lots"], "argument --flow: invalid float value: 'lots'"),
    (["--net", "pyproject.toml", "--lane-width", "3"],
     "--lane-width shape(s) the generated junction and do(es) not apply with --net"),
    (["--demand", "d.csv", "--flow", "900"], "--flow and --demand both set the arrivals"),
    (["--demand", "no/such.csv"], "demand file not found: no/such.csv"),
])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, args, says):
    out = tmp_path / "out"
    proc = harl_aim("evaluate", "--out", str(out), *args)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("harl-aim: ") and says in lines[0]
    assert not out.exists()


@pytest.mark.parametrize(("args", "says"), [
    (["reproduce", "--hv-shares", "0.8,2"], "--hv-shares: each share must be in [0, 1] (got 2)"),
    (["reproduce", "--pretrained", "--train"], "not allowed with argument"),
    (["reproduce", "--seeds", "0"], "--seeds must be >= 1 (got 0)"),
    (["reproduce", "--epochs", "0"], "--epochs must be in [1, 100000] (got 0)"),
    (["sweep", "--hv-share", "0,x"], "--hv-shares must be a comma-separated list of float"),
    (["compare", "--methods", "lqf", "--set", "aim.margin=1"], "none of lqf has settings"),
    (["compare", "--methods", "lqf", "--set", "lqf.min_green=0"],
     "--set lqf.min_green must be > 0 s (got 0)"),
    (["sweep", "--methods", "harl", "--checkpoint", "harl=nope.pt"], "nope.pt does not exist"),
    (["train", "--method", "ppo"], "--method must be one of harl, sac (got 'ppo')"),
    (["train", "--batch-size", "0"], "--batch-size must be >= 1 (got 0)"),
    (["train", "--observation", "round"], "--observation must be one of flat, local"),
    (["train", "--arrival", "soon"], "--arrival must be one of speed, window"),
    (["train", "--mix-nets", "default,a.net.xml"], "several nets need --observation local"),
    (["train", "--decision-period", "0"], "--decision-period must be in (0, 2] s (got 0)"),
    (["train", "--decision-period", "0.25"],
     "the decisions come every 0.25 s, which needs a SUMO step that divides it"),
    (["reproduce", "--train-flow", "0"], "--train-flow must be in (0, 3600]"),
    (["plot-training", "nowhere"], "nowhere/train.csv does not exist"),
    (["compare", "--methods", "reservation", "--net", "missing.net.xml"],
     "net file not found: missing.net.xml"),
    (["sweep", "--methods", "reservation", "--net", "missing.net.xml"],
     "net file not found: missing.net.xml"),
])
def test_other_commands_bad_input_one_line_exit_2(tmp_path, args, says):
    out = tmp_path / "out"
    proc = harl_aim(args[0], "--out", str(out), *args[1:])
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("harl-aim: ") and says in lines[0], lines
    assert not out.exists()


@pytest.mark.parametrize("command", ["evaluate", "compare --methods lqf", "train",
                                     "scenario build"])
def test_out_that_is_a_file_or_cannot_be_written_is_one_line_exit_2(tmp_path, command):
    a_file = tmp_path / "results.txt"
    a_file.write_text("kept\n")
    for out, says in ((a_file, "is a file; give a folder"),
                      (a_file / "sub", "results.txt is a file, not a folder"),
                      (Path("/proc/harl-aim-test"), "cannot write in /proc")):
        proc = harl_aim(*command.split(), "--out", str(out))
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and says in lines[0], lines
    assert a_file.read_text() == "kept\n" and sorted(tmp_path.iterdir()) == [a_file]


def test_gui_without_a_display_is_one_line_exit_2_within_seconds(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    started = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "harl_aim.cli", "evaluate", "--gui",
                           "--method", "fixed-time", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=60)
    assert time.monotonic() - started < 10
    assert proc.returncode == 2 and "--gui needs a display" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def _options(parser, path=()):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, (*path, name))
        elif action.option_strings and action.dest != "help":
            yield " ".join(path), action


def test_every_flag_says_its_unit_range_and_default():
    import re

    from harl_aim.cli import _parser

    spec = re.compile(r"\((unit [^;]+|no unit); range [^;]+; default [^)]*\)")
    options = list(_options(_parser()))
    assert len(options) > 100
    bad = [f"{cmd} {a.option_strings[0]}: {a.help!r}" for cmd, a in options
           if not (a.help and spec.search(a.help))]
    assert not bad, "\n".join(bad)
    # and argparse shows them: --help renders without errors, with a range from the bounds
    proc = harl_aim("evaluate", "--help")
    assert proc.returncode == 0 and "(unit veh/lane/h; range (0, 3600]; default 450.0)" in \
        " ".join(proc.stdout.split())


def test_flags_are_not_taken_by_their_prefix(tmp_path):
    # `--seed` is not `--seeds`: a mistyped flag is refused, not silently widened
    proc = harl_aim("compare", "--methods", "lqf", "--seed", "77", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "unrecognized arguments: --seed 77" in proc.stderr


def test_result_files_are_readable_by_others(tmp_path):
    from harl_aim.io import atomic_write_text

    atomic_write_text(tmp_path / "a.txt", "x")
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o666 & ~_umask()


def _umask():
    import os

    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.sumo
@pytest.mark.slow  # two evaluate runs in subprocesses: 13 s on an idle 2-core VM, longer under load
def test_evaluate_prints_metrics_writes_files_and_repeats_exactly(tmp_path):
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name
        proc = harl_aim("evaluate", "--method", "fixed-time", "--flow", "450",
                        "--duration", "900", "--seed", "1", "--out", str(out))
        assert proc.returncode == 0, proc.stderr
        for column in ("C [1/h]", "t_cross [s]", "std_t [s]", "F [ml/veh]", "throughput",
                       "time loss", "backlog"):
            assert column in proc.stdout
        assert (out / "vehicles.csv").read_text().count("\n") > 500
        runs.append((out / "metrics.json").read_text())
    assert runs[0] == runs[1]
    metrics = json.loads(runs[0])
    assert metrics["collisions_per_hour"] == 0.0
    assert 0 < metrics["t_cross_mean"] < 200 and metrics["vehicles_measured"] > 300


@pytest.mark.sumo
def test_scenario_build_and_evaluate_on_a_users_net(tmp_path):
    proc = harl_aim("scenario", "build", "--out", str(tmp_path / "sc"), "--duration", "60")
    assert proc.returncode == 0, proc.stderr
    assert "movements: 16, conflict points: 44" in proc.stdout
    assert "movement  0: " in proc.stdout and " straight" in proc.stdout and " left" in proc.stdout
    turns = proc.stdout.split("turns (from,to of a --demand file): ")[1].split()
    assert len(turns) == 12 and "W2C,C2E" in turns  # 4 approaches x 3 turns
    net = tmp_path / "sc" / "intersection.net.xml"
    assert (tmp_path / "sc" / "scenario.sumocfg").exists()
    proc = harl_aim("evaluate", "--method", "sumo-priority", "--net", str(net), "--duration",
                    "60", "--warmup", "30", "--out", str(tmp_path / "ev"))
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "ev" / "metrics.json").read_text())["vehicles_measured"] > 0


@pytest.mark.sumo
def test_evaluate_with_a_demand_file(tmp_path):
    demand = tmp_path / "demand.csv"
    demand.write_text("from,to,flow\nW2C,C2E,1200\nN2C,C2W,300\n")
    out = tmp_path / "ev"
    proc = harl_aim("evaluate", "--method", "reservation", "--demand", str(demand),
                    "--duration", "120", "--warmup", "30", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert f"at demand {demand}" in proc.stdout
    config = json.loads((out / "config.json").read_text())
    assert config["demand"].startswith(f"{demand} (sha256 ")
    header, first = (out / "vehicles.csv").read_text().splitlines()[:2]
    assert header.split(",")[:3] == ["vehicle", "movement", "movement_name"]
    assert first.split(",")[2] in {"W2C_0->C2E_0 straight", "W2C_1->C2E_1 straight",
                                   "N2C_0->C2W_0 right"}
    rows = (out / "vehicles.csv").read_text().splitlines()
    assert len(rows) > 20


@pytest.mark.sumo
def test_set_changes_the_controller_and_config_json_records_it(tmp_path):
    base = ["evaluate", "--method", "reservation", "--flow", "700", "--hv-share", "0.5",
            "--duration", "90", "--warmup", "30"]
    runs = {}
    for name, extra in (("default", []), ("margin", ["--set", "aim.margin=0.4"])):
        proc = harl_aim(*base, "--out", str(tmp_path / name), *extra)
        assert proc.returncode == 0, proc.stderr
        runs[name] = ((tmp_path / name / "vehicles.csv").read_text(),
                      json.loads((tmp_path / name / "config.json").read_text())["controller"])
    assert runs["default"][1]["aim"]["margin"] == 0.1  # every setting, given or default
    assert runs["margin"][1]["aim"]["margin"] == 0.4
    assert runs["margin"][1]["aim"]["zone"] == runs["default"][1]["aim"]["zone"]
    assert runs["margin"][0] != runs["default"][0], "a wider margin changed the run"
    for bad, says in ((["--set", "aim.nope=1"], "--set aim.nope: unknown setting; known: aim."),
                      (["--set", "aim.margin=-1"], "--set aim.margin must be >= 0 s (got -1)"),
                      (["--set", "aim.margin=wide"], "--set aim.margin must be a number"),
                      (["--set", "fixed_time.cycle=60"], "none of reservation has settings")):
        proc = harl_aim(*base, "--out", str(tmp_path / "bad"), *bad)
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and says in lines[0], proc.stderr
        assert not (tmp_path / "bad").exists()


def _interrupt_evaluate(out: Path, *args: str) -> tuple[int, str]:
    """Start `evaluate --out out ARGS`, press Ctrl-C once it simulates; exit code, stderr."""
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "harl_aim.cli", "evaluate", "--out", str(out),
                             *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120  # the run writes into a scratch folder beside --out
    while time.time() < deadline and not list(
            out.parent.glob(f".{out.name}.tmp-*/scenario/scenario.sumocfg")):
        time.sleep(0.2)
    time.sleep(2.0)  # simulating by now
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


@pytest.mark.sumo
def test_ctrl_c_during_evaluate_is_one_line_130_and_leaves_no_folder(tmp_path):
    out = tmp_path / "run"
    code, err = _interrupt_evaluate(out, "--method", "reservation", "--duration", "3600")
    assert code == 130, err
    assert err.strip().splitlines() == ["harl-aim: interrupted"]
    assert not out.exists() and not list(tmp_path.iterdir())


@pytest.mark.sumo
def test_evaluate_keeps_the_same_results_refuses_others_and_force_replaces(tmp_path):
    out = tmp_path / "run"
    short = ["--duration", "30", "--warmup", "10"]
    first = harl_aim("evaluate", "--method", "fixed-time", "--out", str(out), *short)
    assert first.returncode == 0, first.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    again = harl_aim("evaluate", "--method", "fixed-time", "--out", str(out), *short)
    assert again.returncode == 0 and "already holds the complete results" in again.stdout
    other = harl_aim("evaluate", "--method", "lqf", "--out", str(out), *short)
    assert other.returncode == 2
    assert "holds other results" in other.stderr and "--force" in other.stderr
    # Ctrl-C during a --force run leaves the old results exactly as they were
    code, err = _interrupt_evaluate(out, "--method", "lqf", "--duration", "3600", "--force")
    assert code == 130, err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no scratch left
    forced = harl_aim("evaluate", "--method", "lqf", "--out", str(out), *short, "--force")
    assert forced.returncode == 0, forced.stderr
    assert json.loads((out / "metrics.json").read_text())["method"] == "lqf"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    # the moved folder still runs in SUMO: its configuration names its files relative to it
    sumocfg = (out / "scenario" / "scenario.sumocfg").read_text()
    assert str(tmp_path) not in sumocfg and "intersection.net.xml" in sumocfg


@pytest.mark.sumo
def test_scenario_build_writes_whole_and_refuses_a_folder_with_files(tmp_path):
    out = tmp_path / "sc"
    assert harl_aim("scenario", "build", "--out", str(out), "--duration", "30").returncode == 0
    routes = (out / "routes.rou.xml").read_bytes()
    again = harl_aim("scenario", "build", "--out", str(out), "--duration", "30", "--seed", "2")
    assert again.returncode == 2 and "is not empty" in again.stderr and "--force" in again.stderr
    assert (out / "routes.rou.xml").read_bytes() == routes
    (tmp_path / "bad.csv").write_text("from,to,flow\nW2C,C2W,100\n")  # not a turn of the net
    bad = harl_aim("scenario", "build", "--out", str(out), "--duration", "30", "--force",
                   "--demand", str(tmp_path / "bad.csv"))
    assert bad.returncode == 2 and "is not a turn of this net" in bad.stderr
    assert (out / "routes.rou.xml").read_bytes() == routes  # a failed build changes nothing
    forced = harl_aim("scenario", "build", "--out", str(out), "--duration", "30", "--seed", "2",
                      "--force")
    assert forced.returncode == 0, forced.stderr
    assert (out / "routes.rou.xml").read_bytes() != routes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "sc"]
