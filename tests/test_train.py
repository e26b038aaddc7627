"""The trainer: transitions paired per CAV, state that survives a checkpoint, `harl-aim train`
resumed after kill -9, and one-line errors for bad checkpoints."""

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from harl_aim.errors import UsageError
from harl_aim.rl.buffers import ReplayBuffer
from harl_aim.rl.collect import Transitions
from harl_aim.rl.config import SACConfig, TrainConfig
from harl_aim.rl.process import Outcome
from harl_aim.rl.sac import SAC
from harl_aim.scenario import ScenarioConfig

TINY = ["--flow", "900", "--hv-share", "0.5", "--episode-length", "15", "--warmup", "10",
        "--learning-starts", "5", "--batch-size", "16", "--hidden", "32", "--no-progress"]


def _outcome(vehicles, reward, done, truncated=False):
    v = np.array(vehicles)
    return Outcome(0, v, np.array(reward, float), np.array(done), truncated,
                   np.zeros(len(v), bool))


def test_transitions_pair_decisions_rewards_and_next_states():
    t = Transitions()
    obs = np.arange(6, dtype=np.float32).reshape(3, 2)
    t.decided(np.array([7, 8, 9]), obs, np.array([0.1, 0.2, 0.3]), np.array([7.0, 8.0, 9.0]))
    t.feedback(_outcome([7, 8, 9], [-1.0, 50.0, -300.0], [False, True, False]))
    # 8 finished its task: a transition at once, no bootstrap
    assert len(t.ready) == 1
    o, a, r, _nxt, d, g = t.ready[0]
    assert (a, r, d, g) == (pytest.approx(0.2), 50.0, 1.0, 8.0) and np.array_equal(o, obs[1])
    # 7 and 9 wait for their next decision, whose state is their next state; each keeps the
    # rule's action of its own state, not of the next
    nxt_obs = obs + 10
    t.decided(np.array([9, 7]), nxt_obs[:2], np.array([0.0, 0.0]), np.array([0.0, 0.0]))
    by_reward = {r: (o, nxt, d, g) for o, _, r, nxt, d, g in t.ready[1:]}
    assert set(by_reward) == {-1.0, -300.0}
    assert np.array_equal(by_reward[-300.0][0], obs[2]) and by_reward[-300.0][3] == 9.0
    assert np.array_equal(by_reward[-300.0][1], nxt_obs[0]) and by_reward[-300.0][2] == 0.0
    assert np.array_equal(by_reward[-1.0][1], nxt_obs[1]) and by_reward[-1.0][3] == 7.0
    # the end of the episode cuts 9's and 7's decisions: dropped, not made terminal
    t.feedback(_outcome([9, 7], [-1.0, -1.0], [False, False], truncated=True))
    rows = t.take()
    assert len(rows[2]) == 3 and not t.ready and t.take() is None
    memory = ReplayBuffer(10, 2, 1)
    memory.add(*rows)
    assert len(memory) == 3
    assert sorted(memory.terminations[:3].tolist()) == [0.0, 0.0, 1.0]
    assert sorted(memory.guides[:3, 0].tolist()) == [7.0, 8.0, 9.0]


def test_a_deadlocked_epoch_ranks_after_any_that_moved():
    """The best epoch is never one whose episode locked up, however few collisions and short
    a t_cross its few crossing vehicles had; an episode without the flag counts as locked."""
    from harl_aim.rl.trainer import epoch_rank

    moving = {"sim/deadlocked": 0, "sim/collisions_per_h": 12.0, "sim/t_cross_s": 13.9}
    locked = {"sim/deadlocked": 1, "sim/collisions_per_h": 0.0, "sim/t_cross_s": 5.5}
    calm = {**moving, "sim/collisions_per_h": 0.0}
    old = {k: v for k, v in calm.items() if k != "sim/deadlocked"}
    assert epoch_rank([moving]) < epoch_rank([locked])
    assert epoch_rank([calm]) < epoch_rank([moving])
    assert epoch_rank([old]) == epoch_rank([{**calm, "sim/deadlocked": 1}])
    assert epoch_rank([moving, locked]) == (0.5, 6.0, (13.9 + 5.5) / 2)
    nothing = {**locked, "sim/t_cross_s": float("nan")}
    assert epoch_rank([nothing])[2] == float("inf")


def test_a_training_mix_gives_each_episode_its_flow_and_hv_share_in_turn():
    cfg = TrainConfig(mix_flows="450,900,1200", mix_hv_shares="0.2,0.8")
    got = [(s.flow, s.hv_share) for s in
           (cfg.episode_scenario(ScenarioConfig(), k) for k in range(1, 8))]
    assert got == [(450, 0.2), (900, 0.2), (1200, 0.2), (450, 0.8), (900, 0.8), (1200, 0.8),
                   (450, 0.2)]
    assert TrainConfig().episode_scenario(ScenarioConfig(flow=700), 5).flow == 700
    with pytest.raises(UsageError, match="--mix-flows must hold values in"):
        TrainConfig(mix_flows="450,0")


def test_replay_memory_and_agent_state_round_trip(tmp_path):
    memory = ReplayBuffer(50, 3, 1, seed=3, obs_dtype=np.float16)
    rng = np.random.default_rng(0)
    for _ in range(4):
        n = 17
        memory.add(rng.uniform(-1, 1, (n, 3)), rng.uniform(-1, 1, (n, 1)), rng.normal(size=n),
                   rng.uniform(-1, 1, (n, 3)), np.zeros(n))
    agent = SAC(3, np.array([-1.0]), np.array([1.0]), SACConfig(batch_size=8, hidden=16))
    for _ in range(3):
        agent.update(memory.sample(8))
    path = tmp_path / "state.pt"
    torch.save({"agent": agent.state(), "memory": memory.state()}, path)
    data = torch.load(path, weights_only=True)
    memory2 = ReplayBuffer(50, 3, 1, seed=99, obs_dtype=np.float16)
    memory2.load_state(data["memory"])
    agent2 = SAC(3, np.array([-1.0]), np.array([1.0]), SACConfig(batch_size=8, hidden=16),
                 seed=5)
    agent2.load_state(data["agent"])
    assert len(memory2) == len(memory) == 50 and memory2.pos == memory.pos
    b1, b2 = memory.sample(8), memory2.sample(8)  # same stored data, same sampling state
    for x, y in zip(b1, b2):
        np.testing.assert_array_equal(x, y)
    obs = rng.uniform(-1, 1, (5, 3)).astype(np.float32)
    np.testing.assert_array_equal(agent.act(obs, deterministic=True),
                                  agent2.act(obs, deterministic=True))
    torch.manual_seed(1)  # the policy's noise comes from torch's global generator
    l1 = agent.update(b1)
    torch.manual_seed(1)
    l2 = agent2.update(b2)  # optimizer state came along too
    assert l1 == pytest.approx(l2, rel=1e-5)


def _train(out, *extra, **kwargs):
    return subprocess.run([sys.executable, "-m", "harl_aim.cli", "train", "--out", str(out),
                           *TINY, *extra], capture_output=True, text=True, **kwargs)


@pytest.mark.sumo
def test_train_on_a_users_net_and_its_policy_runs_there_only(tmp_path):
    from harl_aim.scenario.examples import t_junction

    net = t_junction(tmp_path / "net")
    out = tmp_path / "run"
    res = _train(out, "--epochs", "1", "--net", str(net), timeout=300)
    assert res.returncode == 0, res.stderr
    ev = [sys.executable, "-m", "harl_aim.cli", "evaluate", "--method", "harl", "--checkpoint",
          str(out / "policy.pt"), "--duration", "20", "--warmup", "10"]
    there = subprocess.run([*ev, "--net", str(net), "--out", str(tmp_path / "ev")],
                           capture_output=True, text=True, timeout=120)
    assert there.returncode == 0, there.stderr
    default = subprocess.run([*ev, "--out", str(tmp_path / "ev2")], capture_output=True,
                             text=True, timeout=120)
    assert default.returncode == 2 and "trained on another junction layout" in default.stderr
    assert len(default.stderr.strip().splitlines()) == 1


@pytest.mark.sumo
@pytest.mark.slow
def test_workers_on_ray_train_the_same_kind_of_policy(tmp_path):
    """`--workers 1`: the episodes run in a Ray worker while this process learns; the log, the
    policy and the number of updates per decision are those of the in-process trainer."""
    import tempfile

    logs = {}
    scratch = Path(tempfile.gettempdir())
    before = set(scratch.glob("harl-collect-*"))
    for workers in ("0", "1"):
        out = tmp_path / f"w{workers}"
        # batches of 4: the junction agents' memories hold one during epoch 2
        res = _train(out, "--epochs", "2", "--batch-size", "4", "--workers", workers,
                     "--mix-flows", "900,1200", timeout=300)
        assert res.returncode == 0, res.stderr
    # the worker's scratch folder went with it (before, every run left a harl-collect-*)
    assert set(scratch.glob("harl-collect-*")) <= before
    for workers in ("0", "1"):
        out = tmp_path / f"w{workers}"
        header, *rows = (out / "train.csv").read_text().splitlines()
        logs[workers] = [dict(zip(header.split(","), r.split(","))) for r in rows]
        data = torch.load(out / "policy.pt", weights_only=True)
        assert data["method"] == "harl" and set(data["actors"]) == {"1", "2", "3", "4"}
    for ours, theirs in zip(logs["0"], logs["1"]):
        assert ours["decisions"] == theirs["decisions"] and ours["sim_time_s"] == \
            theirs["sim_time_s"]
        # one worker draws the episodes the in-process trainer does, flows in turn
        assert ours["sim/flow"] == theirs["sim/flow"]
    assert [row["sim/flow"] for row in logs["1"]] == ["900.0", "1200.0"]
    # both learned in epoch 2, once every memory held a batch
    assert float(logs["0"][1]["time/updates_per_s"]) > 0
    assert float(logs["1"][1]["time/updates_per_s"]) > 0
    res = _train(tmp_path / "bad", "--workers", "-1")
    assert res.returncode == 2 and "--workers must be in [0, 256]" in res.stderr
    res = _train(tmp_path / "bad", "--device", "gpu")
    assert res.returncode == 2 and "--device must be cpu, cuda or cuda:N" in res.stderr
    if not torch.cuda.is_available():
        res = _train(tmp_path / "bad", "--device", "cuda")
        assert res.returncode == 2 and "no CUDA device" in res.stderr
    assert not (tmp_path / "bad").exists()


@pytest.mark.sumo
def test_evaluation_episodes_choose_the_best_and_leave_the_training_as_it_was(tmp_path):
    """`--eval-every 1`: after every epoch that learned, one episode per scenario of the mix with
    the mean actions, on demands of their own. Their figures are logged as eval/... and choose
    best.pt; the training itself is the run without evaluations, row for row and weight for
    weight."""
    from harl_aim.rl.collect import evaluation_seed

    logs, actors = {}, {}
    for name, extra in (("plain", []), ("evaluated", ["--eval-every", "1"])):
        out = tmp_path / name
        # batches of 4: the junction agents' memories hold one during epoch 2
        res = _train(out, "--epochs", "4", "--batch-size", "4", "--mix-flows", "900,1200",
                     *extra, timeout=300)
        assert res.returncode == 0, res.stderr
        header, *rows = (out / "train.csv").read_text().splitlines()
        logs[name] = [dict(zip(header.split(","), r.split(","))) for r in rows]
        actors[name] = torch.load(out / "policy.pt", weights_only=True)["actors"]
    assert all(r["eval/t_cross_s"] == "nan" for r in logs["plain"])
    evaluated = [r for r in logs["evaluated"] if r["eval/throughput_veh_h"] != "nan"]
    assert evaluated and "; evaluation: C=" in res.stdout
    assert logs["evaluated"][0]["eval/throughput_veh_h"] == "nan"  # nothing learned yet
    for ours, theirs in zip(logs["plain"], logs["evaluated"]):
        same = [k for k in ours if not k.startswith(("eval/", "time/")) and k != "wall_s"]
        assert [ours[k] for k in same] == [theirs[k] for k in same]
    for agent, weights in actors["plain"].items():
        for key, value in weights.items():
            assert torch.equal(value, actors["evaluated"][agent][key])

    def rank(row):
        t = float(row["eval/t_cross_s"])
        return (float(row["eval/deadlocked"]), float(row["eval/collisions_per_h"]),
                t if np.isfinite(t) else float("inf"))

    best = min(evaluated, key=rank)  # the first of equals, as the trainer keeps the first
    info = torch.load(tmp_path / "evaluated" / "best.pt", weights_only=True)["info"]
    assert info["epoch"] == int(best["epoch"])
    assert f"best epoch {best['epoch']}, in its evaluation: C=" in res.stdout
    # the evaluation's demands: the same in every evaluation, none a training episode's
    assert evaluation_seed(1, 1) == evaluation_seed(1, 1) != evaluation_seed(1, 2)
    assert not {evaluation_seed(1, n) for n in (1, 2)} & {1000 + e for e in range(1, 10**4)}
    res = _train(tmp_path / "bad", "--eval-every", "-1")
    assert res.returncode == 2 and "--eval-every must be" in res.stderr
    assert not (tmp_path / "bad").exists()


@pytest.mark.sumo
@pytest.mark.slow
def test_kill_9_then_resume_ends_with_all_epochs(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "harl_aim.cli", "train", "--out", str(out),
                             "--epochs", "8", *TINY], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 240
    log = out / "train.csv"
    while time.time() < deadline and not (log.is_file() and
                                          len(log.read_text().splitlines()) >= 2):
        assert proc.poll() is None, proc.stdout.read()
        time.sleep(0.2)
    # at once: an epoch of TINY takes well under a second, and the kill must land before the
    # last one
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = len(log.read_text().splitlines()) - 1
    assert 1 <= done_before < 8
    res = _train(out, "--epochs", "8", "--resume", timeout=300)
    assert res.returncode == 0, res.stderr
    rows = [line.split(",")[0] for line in log.read_text().splitlines()[1:]]
    assert rows == [str(e) for e in range(1, 9)]
    assert "8 epochs" in res.stdout
    for name in ("best.pt", "policy.pt", "checkpoints/last.pt"):
        assert (out / name).is_file()
    assert not list(out.rglob("*.tmp"))
    # the resumed run's policy evaluates like any method
    ev = subprocess.run([sys.executable, "-m", "harl_aim.cli", "evaluate", "--method", "harl",
                         "--checkpoint", str(out / "best.pt"), "--flow", "900", "--hv-share",
                         "0.5", "--duration", "20", "--warmup", "10", "--out",
                         str(tmp_path / "ev")], capture_output=True, text=True, timeout=120)
    assert ev.returncode == 0, ev.stderr
    assert "| harl |" in ev.stdout


@pytest.mark.sumo
@pytest.mark.slow
def test_bad_checkpoints_and_resumes_fail_in_one_line(tmp_path):
    out = tmp_path / "run"
    res = _train(out, "--epochs", "1", "--episode-length", "2", timeout=120)
    assert res.returncode == 0, res.stderr
    last = out / "checkpoints" / "last.pt"

    def fails(res, says):
        assert res.returncode == 2, res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and says in lines[0], res.stderr

    fails(_train(out, "--epochs", "2", "--episode-length", "2"), "already holds a training run")
    fails(_train(out, "--epochs", "2", "--episode-length", "2", "--resume", "--lr", "0.01"),
          "other settings (sac.lr)")
    fails(_train(tmp_path / "none", "--resume"), "no checkpoint")
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])
    fails(_train(out, "--epochs", "2", "--episode-length", "2", "--resume"), "corrupt")
    ev = [sys.executable, "-m", "harl_aim.cli", "evaluate", "--duration", "5",
          "--out", str(tmp_path / "ev")]
    bad = tmp_path / "bad.pt"
    bad.write_text("not a checkpoint")
    fails(subprocess.run([*ev, "--method", "harl", "--checkpoint", str(bad)],
                         capture_output=True, text=True), "corrupt")
    torch.save({"format": 1, "method": "harl"}, bad)
    fails(subprocess.run([*ev, "--method", "harl", "--checkpoint", str(bad)],
                         capture_output=True, text=True), "scripts/upgrade_policy.py")
    torch.save({"format": 2, "method": "harl"}, bad)
    fails(subprocess.run([*ev, "--method", "sac", "--checkpoint", str(bad)],
                         capture_output=True, text=True), "not 'sac'")
    fails(subprocess.run([*ev, "--method", "harl", "--checkpoint", str(bad)],
                         capture_output=True, text=True), "no usable actor")
    fails(subprocess.run([*ev, "--method", "lqf", "--checkpoint", str(out / "policy.pt")],
                         capture_output=True, text=True), "driven by a policy only")
    assert not (tmp_path / "ev").exists()


@pytest.mark.sumo
def test_policy_carries_its_settings_and_refuses_other_scenarios(tmp_path):
    """A policy trained with --control-zone 100 and --decision-period 0.2 evaluates at 100 m
    and every 0.2 s (its config.json says so, no CAV beyond 100 m is driven, and a decision
    comes every 2 SUMO steps); a scenario it was not trained for is one line, exit 2."""
    import json

    from harl_aim.control import make_controller
    from harl_aim.scenario import ScenarioConfig, build_scenario

    out = tmp_path / "run"
    res = _train(out, "--method", "sac", "--epochs", "1", "--episode-length", "2",
                 "--control-zone", "100", "--decision-period", "0.2", timeout=120)
    assert res.returncode == 0, res.stderr
    policy = out / "policy.pt"
    ev = [sys.executable, "-m", "harl_aim.cli", "evaluate", "--method", "sac", "--checkpoint",
          str(policy), "--flow", "900", "--hv-share", "0.5", "--duration", "20", "--warmup",
          "10"]
    done = subprocess.run([*ev, "--out", str(tmp_path / "ev")], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    config = json.loads((tmp_path / "ev" / "config.json").read_text())
    assert config["controller"]["decision"]["control_zone"] == 100.0
    assert config["controller"]["decision"]["decision_period"] == 0.2

    sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.5), tmp_path / "sc",
                        end_time=40.0, seed=2)
    controller = make_controller("sac", str(policy))
    controller.reset(sc, None)
    assert controller.process.config.control_zone == 100.0
    assert controller.process.steps_per_decision == 2
    from harl_aim.evaluate import RunConfig, run_scenario

    driven_from = []
    act = controller.policy.act
    controller.policy.act = lambda batch: (driven_from.extend(
        controller.process.snap.dist_to_stop[controller.process.rows].tolist()), act(batch))[1]
    run_scenario(sc, controller, RunConfig(method="sac", duration=30.0, warmup=10.0))
    assert driven_from and max(driven_from) <= 100.0 < 150.0

    for args, says in ((["--lane-width", "3.5"], "was trained on another junction layout"),
                       (["--step-length", "0.25"], "trained with SUMO steps of 0.1 s")):
        bad = subprocess.run([*ev, *args, "--out", str(tmp_path / "bad")], capture_output=True,
                             text=True, timeout=120)
        assert bad.returncode == 2, bad.stderr
        lines = bad.stderr.strip().splitlines()
        assert len(lines) == 1 and says in lines[0], bad.stderr
        assert not (tmp_path / "bad").exists()


def _interrupt_train(out, *args, wait_for, sig=signal.SIGINT, env=None):
    """Start `train --out out ARGS`, press Ctrl-C (or send `sig`) once `wait_for()` holds;
    code, stderr."""
    proc = subprocess.Popen([sys.executable, "-m", "harl_aim.cli", "train", "--out", str(out),
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, preexec_fn=lambda: (signal.signal(signal.SIGINT,
                                                                       signal.SIG_DFL),
                                                         signal.signal(signal.SIGTERM,
                                                                       signal.SIG_DFL)))
    deadline = time.time() + 240
    while time.time() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            if wait_for():
                break
        except OSError:  # a file being rewritten
            pass
        time.sleep(0.1)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


@pytest.mark.sumo
@pytest.mark.slow
def test_ctrl_c_during_train_is_one_line_130_and_keeps_the_saved_epochs(tmp_path):
    out = tmp_path / "run"
    cfg = ["--flow", "900", "--hv-share", "0.5", "--episode-length", "60", "--warmup", "10",
           "--learning-starts", "5", "--batch-size", "16", "--hidden", "32", "--no-progress"]
    # a fresh training stopped in its first epoch leaves no folder
    code, err = _interrupt_train(out, "--epochs", "3", *cfg,
                                 wait_for=lambda: (out / "scenario").is_dir())
    assert code == 130 and err.strip().splitlines() == ["harl-aim: interrupted"], err
    assert not out.exists()
    # one saved epoch, then a resumed run stopped inside the next: the saved files stay
    first = subprocess.run([sys.executable, "-m", "harl_aim.cli", "train", "--out", str(out),
                            "--epochs", "1", *cfg], capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    saved = {name: (out / name).read_bytes()
             for name in ("best.pt", "policy.pt", "checkpoints/last.pt", "train.csv")}
    routes = out / "scenario" / "routes.rou.xml"
    before = routes.stat().st_mtime_ns
    # Ctrl-C as soon as the next epoch has written its scenario: inside that epoch
    code, err = _interrupt_train(out, "--epochs", "3", "--resume", *cfg,
                                 wait_for=lambda: routes.stat().st_mtime_ns != before)
    assert code == 130 and err.strip().splitlines()[-1] == "harl-aim: interrupted", err
    assert {name: (out / name).read_bytes() for name in saved} == saved
    assert not list(out.rglob("*.tmp"))


@pytest.mark.sumo
def test_sigterm_during_train_cleans_up_as_ctrl_c_does_and_exits_143(tmp_path):
    """`kill PID` (a scheduler, a container stopping) raised no exception: the training died
    where it was and left its evaluation episodes' scratch folder in the temporary directory."""
    out, scratch = tmp_path / "run", tmp_path / "tmp"
    scratch.mkdir()
    cfg = ["--flow", "900", "--hv-share", "0.5", "--episode-length", "60", "--warmup", "10",
           "--learning-starts", "5", "--batch-size", "16", "--hidden", "32", "--no-progress",
           "--eval-every", "1"]
    code, err = _interrupt_train(out, "--epochs", "50", *cfg, sig=signal.SIGTERM,
                                 env={**os.environ, "TMPDIR": str(scratch)},
                                 wait_for=lambda: any(scratch.glob("harl-eval-*")))
    assert code == 143 and err.strip().splitlines()[-1] == "harl-aim: terminated", err
    assert not list(out.rglob("*.tmp"))
    assert not list(scratch.glob("harl-*"))  # (torch keeps a cache of its own there)


@pytest.mark.sumo
def test_one_local_policy_trains_on_two_nets_and_runs_on_a_third(tmp_path):
    """--observation local with --mix-nets: the episodes alternate between the nets, and the
    policy runs on a net it never saw; the flat view refuses a mix in one line."""
    import csv

    from harl_aim.scenario.examples import five_arms, t_junction

    t_net, five = t_junction(tmp_path / "t"), five_arms(tmp_path / "five")
    out = tmp_path / "run"
    res = _train(out, "--epochs", "2", "--observation", "local", "--mix-nets",
                 f"default,{t_net}", timeout=600)
    assert res.returncode == 0, res.stderr
    with open(out / "train.csv") as f:
        assert len(list(csv.DictReader(f))) == 2
    ev = subprocess.run([sys.executable, "-m", "harl_aim.cli", "evaluate", "--method", "harl",
                         "--checkpoint", str(out / "policy.pt"), "--net", str(five),
                         "--duration", "20", "--warmup", "10", "--out", str(tmp_path / "ev")],
                        capture_output=True, text=True, timeout=120)
    assert ev.returncode == 0, ev.stderr
    flat = _train(tmp_path / "flat", "--epochs", "1", "--mix-nets", f"default,{t_net}",
                  timeout=60)
    assert flat.returncode == 2 and "several nets need --observation local" in flat.stderr
    both = _train(tmp_path / "both", "--epochs", "1", "--observation", "local", "--mix-nets",
                  f"default,{t_net}", "--net", str(t_net), timeout=60)
    assert both.returncode == 2 and "--mix-nets and --net do not go together" in both.stderr
    assert not (tmp_path / "flat").exists() and not (tmp_path / "both").exists()


def test_a_mix_of_nets_gives_each_flow_every_net_in_turn():
    cfg = TrainConfig(mix_flows="450,900", mix_nets="default,a.net.xml", observation="local")
    base = ScenarioConfig()
    order = [(cfg.episode_net(k, None), cfg.episode_scenario(base, k).flow) for k in range(1, 6)]
    assert order == [(None, 450.0), (Path("a.net.xml"), 450.0), (None, 900.0),
                     (Path("a.net.xml"), 900.0), (None, 450.0)]


def test_without_evaluations_an_epoch_is_ranked_over_a_whole_round_of_flows_and_nets():
    """Two flows on two nets are a round of four episodes: the best epoch waits for four and
    ranks the last four, not the last two (one net's share of the flows)."""
    from harl_aim.rl.trainer import ranked_episodes

    cfg = TrainConfig(mix_flows="450,900", mix_nets="default,a.net.xml", observation="local")
    episodes = [{"sim/collisions_per_h": float(k)} for k in range(6)]
    assert cfg.round_size == 4
    assert ranked_episodes(cfg, episodes[:3], []) is None
    assert ranked_episodes(cfg, episodes, []) == episodes[-4:]
    timed = dataclasses.replace(cfg, eval_every=2)
    assert ranked_episodes(timed, episodes, []) is None  # an epoch without its evaluation
    assert ranked_episodes(timed, episodes, episodes[:1]) == episodes[:1]


def test_the_give_way_flags_reach_the_decisions_and_their_policy_file(tmp_path):
    """The training settings behind `--hvs-give-way 1 --front-hvs 1 --follow-own 1
    --waiting-credit 0.5 --wait-inside 1 --lane-queues 1 --hvs-wait-inside 1` (with
    `--hv-right-of-way 1 --order-by time`) set the decisions' table, and the settings a policy
    file keeps read back the same; `front_hvs` without HVs' right of way, a waiting credit
    without the time order, and `hvs_wait_inside` without `hvs_give_way` are refused by their
    flags' names."""
    from harl_aim.config import FieldError
    from harl_aim.rl.collect import Collector
    from harl_aim.rl.process import DecisionConfig

    cfg = TrainConfig(hv_right_of_way=1, hvs_give_way=1, front_hvs=1, follow_own=1,
                      order_by="time", waiting_credit=0.5, wait_inside=1, lane_queues=1,
                      hvs_wait_inside=1, episode_length=20.0)
    decision = Collector(cfg, ScenarioConfig(flow=900.0, hv_share=0.2), None,
                         folder=tmp_path).decision
    table = decision.reservation
    assert (table.hvs_give_way, table.front_hvs, table.follow_own) == (1, 1, 1)
    assert (table.order_by, table.waiting_credit, table.wait_inside, table.lane_queues,
            table.hvs_wait_inside) == ("time", 0.5, 1, 1, 1)
    assert DecisionConfig.from_dict(dataclasses.asdict(decision)) == decision
    assert TrainConfig(hvs_give_way=1).hvs_give_way == 1
    with pytest.raises(FieldError, match=r"^--front-hvs needs --hv-right-of-way 1"):
        TrainConfig(front_hvs=1)
    with pytest.raises(FieldError, match=r"^--waiting-credit needs --order-by time"):
        TrainConfig(waiting_credit=0.5)
    with pytest.raises(FieldError, match=r"^--hvs-wait-inside needs --hvs-give-way 1"):
        TrainConfig(hvs_wait_inside=1)
