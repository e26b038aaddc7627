"""`harl-aim reproduce` and `harl-aim sweep` end to end on tiny settings: every method's row
beside the paper's, the figures, one page, and a rerun that only redraws."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--flows", "450", "--seeds", "1", "--duration", "10", "--warmup", "5", "--no-progress",
        "--workers", "2"]

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


def harl_aim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harl_aim.cli", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=900)


def test_reproduce_with_training_writes_every_table_and_figure(tmp_path):
    out = tmp_path / "rp"
    res = harl_aim("reproduce", "--train", "--epochs", "1", "--episode-length", "5",
                   "--hv-shares", "0.8", "--out", str(out), *TINY)
    assert res.returncode == 0, res.stderr
    table = (out / "hv0.8" / "tables" / "paper_flow450.md").read_text()
    rows = [line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| ")]
    assert rows[1:] == ["fixed-time", "lqf", "fcfs-vtl", "fcfs-vtl-platoon", "sac", "harl",
                        "harl-shield", "reservation", "sumo-priority"]
    assert "the paper's Table 4" in table and table in res.stdout
    plots = sorted(p.name for p in (out / "plots").glob("*.png"))
    assert plots == ["bars-hv0.8.png", "conflicts-harl-hv0.8-flow450.png",
                     "conflicts-reservation-hv0.8-flow450.png",
                     "time-space-harl-hv0.8-flow450.png",
                     "time-space-reservation-hv0.8-flow450.png", "training.png"]
    page = (out / "results.md").read_text()
    assert all(f"plots/{name}" in page for name in plots)
    who = (out / "hv0.8" / "tables" / "approaches_flow450.md").read_text()
    assert who.startswith("Who gets through: Flow 450 veh/lane/h, HV share 0.8") and who in page
    # trained here, harl-shield's own policy behind its shield, and their runs name that policy
    for method in ("harl", "harl-shield", "sac"):
        assert (out / "train" / f"{method}-hv0.8" / "policy.pt").is_file()
        config = (out / "hv0.8" / "runs" / method / "flow450" / "seed1" / "config.json")
        assert f"{method}-hv0.8" in config.read_text()
    again = harl_aim("reproduce", "--train", "--epochs", "1", "--episode-length", "5",
                     "--hv-shares", "0.8", "--out", str(out), *TINY)
    assert again.returncode == 0, again.stderr
    assert "9 runs: 9 already complete, 0 to run" in again.stdout
    from harl_aim.rl import checkpoint

    for name, shield in (("harl", 0), ("harl-shield", 1)):
        info = checkpoint.load(out / "train" / f"{name}-hv0.8" / "policy.pt", "harl")["info"]
        assert info["train"]["shield"] == shield


def test_sweep_over_hv_shares(tmp_path):
    out = tmp_path / "sw"
    res = harl_aim("sweep", "--hv-share", "0.2,0.8", "--flow", "450", "--methods", "fixed-time",
                   "--seeds", "1", "--duration", "10", "--warmup", "5", "--no-progress",
                   "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert (out / "sweep-flow450.png").read_bytes()[:4] == b"\x89PNG"
    for h in ("0.2", "0.8"):
        assert (out / "sweep" / f"hv{h}" / "flow450.md").is_file()
        assert f"HV share {h}:" in res.stdout


def test_reproduce_on_a_users_net_and_demand(tmp_path):
    """On a user's net the learned methods without a policy for it are left out, said in one
    line; the tables are ours alone (the paper's figures are for its junction), and the
    traced run and the titles name the net and the demand."""
    sys.path.insert(0, str(ROOT / "tests"))
    from conftest import own_net

    net = own_net("t-junction", tmp_path)
    demand = tmp_path / "d.csv"
    demand.write_text("from,to,flow\nW2C,C2E,500\nE2C,C2W,400\nS2C,C2E,200\n")
    out = tmp_path / "rp"
    res = harl_aim("reproduce", "--net", str(net), "--demand", str(demand), "--hv-shares",
                   "0.5", "--out", str(out), *[a for a in TINY if a not in ("--flows", "450")])
    assert res.returncode == 0, res.stderr
    assert f"left out on {net}: sac, harl, harl-shield" in res.stdout
    table = (out / "hv0.5" / "tables" / "demand.md").read_text()
    rows = [line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| ")]
    assert rows[1:] == ["fixed-time", "lqf", "fcfs-vtl", "fcfs-vtl-platoon", "reservation",
                        "sumo-priority"]
    assert not list((out / "hv0.5" / "tables").glob("paper_*"))
    page = (out / "results.md").read_text()
    assert "on net t-junction.net.xml, demand d.csv" in page and "none stand beside" in page
    assert sorted(p.name for p in (out / "plots").glob("*.png")) == [
        "bars-hv0.5.png", "conflicts-reservation-hv0.5-demand.png",
        "time-space-reservation-hv0.5-demand.png"]
    config = (out / "hv0.5" / "trace" / "reservation" / "config.json").read_text()
    assert "d.csv (sha256" in config
    bad = harl_aim("reproduce", "--demand", str(demand), "--flows", "450", "--out",
                   str(tmp_path / "bad"))
    assert bad.returncode == 2 and "--flows and --demand both set" in bad.stderr
