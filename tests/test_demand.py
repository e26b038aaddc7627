"""Seeded Poisson demand: rates, shares, determinism, lane/movement consistency, and demand files
in every command."""

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harl_aim.scenario.demand import lane_choices, poisson_demand

pytestmark = pytest.mark.sumo  # every test draws on the netconvert-built default junction


def test_rate_and_shares(default_scenario):
    net = default_scenario.net
    d = poisson_demand(net, flow=900.0, hv_share=0.8, turn_share=0.25, end_time=36000.0, seed=4)
    per_lane_per_h = len(d) / 8 / 10.0
    assert abs(per_lane_per_h - 900.0) < 3 * np.sqrt(900.0 * 80) / 80  # 3 sigma of the count
    assert abs(d.is_hv.mean() - 0.8) < 0.01
    turning = np.array([net.movements[m].direction != "s" for m in d.movement])
    # every lane has one straight and one turning movement: a quarter of its vehicles turn
    assert abs(turning.mean() - 0.25) < 0.01
    gaps = np.diff(np.sort(d.depart[d.movement < 2]))  # lane S2C_0 only
    assert abs(gaps.mean() - 4.0) < 0.15  # 3600 / 900 s


def test_same_seed_same_demand_other_seed_other_demand(default_scenario):
    args = (default_scenario.net, 450.0, 0.8, 0.25, 600.0)
    a, b, c = poisson_demand(*args, seed=1), poisson_demand(*args, seed=1), \
        poisson_demand(*args, seed=2)
    assert np.array_equal(a.depart, b.depart) and np.array_equal(a.is_hv, b.is_hv)
    assert not np.array_equal(a.depart[:10], c.depart[:10])


@settings(max_examples=30, deadline=None)
@given(flow=st.floats(1.0, 3600.0), hv=st.floats(0.0, 1.0), turn=st.floats(0.0, 1.0),
       seed=st.integers(0, 2**31 - 1))
def test_demand_invariants(default_scenario, flow, hv, turn, seed):
    net = default_scenario.net
    d = poisson_demand(net, flow, hv, turn, end_time=120.0, seed=seed)
    assert np.all(np.diff(d.depart) >= 0) and np.all((d.depart >= 0) & (d.depart < 120.0))
    assert set(d.movement.tolist()) <= {m.index for m in net.movements}
    for lane, (movements, p) in lane_choices(net, turn).items():
        assert np.isclose(p.sum(), 1.0)
        assert all(net.movements[m].from_lane == lane for m in movements)


DEMAND_CSV = """from,to,flow,hv_share
W2C,C2E,900,
W2C,C2N,100,0.0
N2C,C2S,300,1.0
S2C,C2W,0,
"""


def test_a_demand_file_gives_each_turn_its_own_flow(default_scenario, tmp_path):
    from harl_aim.scenario.demand import file_demand, read_demand_file

    path = tmp_path / "demand.csv"
    path.write_text(DEMAND_CSV)
    net, hours = default_scenario.net, 20.0
    d = file_demand(net, read_demand_file(path), hv_share=0.5, end_time=hours * 3600, seed=3)
    turn: dict[tuple[str, str], list[int]] = {}
    for m in net.movements:
        turn.setdefault((m.from_edge, m.to_edge), []).append(m.index)
    on = {key: np.isin(d.movement, turn[key]) for key in turn}
    for key, flow in {("W2C", "C2E"): 900, ("W2C", "C2N"): 100, ("N2C", "C2S"): 300}.items():
        count = int(on[key].sum())
        assert abs(count - flow * hours) < 4 * np.sqrt(flow * hours), (key, count)
    # the turns not asked for, and the one at flow 0, get no vehicle
    assert on["W2C", "C2E"].sum() + on["W2C", "C2N"].sum() + on["N2C", "C2S"].sum() == len(d)
    # a turn of two lanes shares its arrivals between them
    lanes = [int((d.movement == m).sum()) for m in turn["W2C", "C2E"]]
    assert len(lanes) == 2 and abs(lanes[0] - lanes[1]) < 4 * np.sqrt(900 * hours)
    # hv_share per row, else the run's
    assert not d.is_hv[on["W2C", "C2N"]].any() and d.is_hv[on["N2C", "C2S"]].all()
    assert abs(d.is_hv[on["W2C", "C2E"]].mean() - 0.5) < 0.03
    assert np.all(np.diff(d.depart) >= 0)


@pytest.mark.parametrize(("text", "says"), [
    ("a,b\n1,2\n", "needs a header with columns from, to, flow"),
    ("from,to,flow\nW2C,C2E,lots\n", "line 2: flow and hv_share must be numbers"),
    ("from,to,flow\nW2C,C2E,-1\n", "line 2: flow must be in [0, 10000] veh/h"),
    ("from,to,flow\nW2C,C2E,1\nW2C,C2E,2\n", "line 3: the turn W2C -> C2E is given twice"),
    ("from,to,flow\nW2C,C2W,100\n", "turn W2C -> C2W is not a turn of this net"),
    ("from,to,flow\nW2C,C2E,0\n", "asks for no vehicles"),
])
def test_bad_demand_files_are_one_line(default_scenario, tmp_path, text, says):
    _refused_in_one_line(default_scenario, tmp_path / "demand.csv", text, says)


def _refused_in_one_line(scenario, path, text, says):
    from harl_aim.errors import UsageError
    from harl_aim.scenario.demand import file_demand, read_demand_file

    path.write_text(text)
    with pytest.raises(UsageError) as err:
        file_demand(scenario.net, read_demand_file(path), 0.5, 600.0, 1)
    assert says in str(err.value) and "\n" not in str(err.value)


DEMAND = "from,to,flow\nW2C,C2E,600\nE2C,C2W,300\nN2C,C2S,150\nW2C,C2N,100\n"


def _cli(cwd, *args):
    return subprocess.run([sys.executable, "-m", "harl_aim.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_compare_and_sweep_take_a_demand_file(tmp_path):
    """`compare` and `sweep` run a demand file in every run: folders and tables name it, a
    complete run is reused, and a changed file runs again."""
    (tmp_path / "d.csv").write_text(DEMAND)
    short = ["--seeds", "1", "--duration", "30", "--warmup", "20", "--workers", "1",
             "--no-progress"]
    first = _cli(tmp_path, "compare", "--methods", "reservation", "--demand", "d.csv",
                 "--out", "cmp", *short)
    assert first.returncode == 0, first.stderr
    assert "Demand d.csv, one seed (no interval)" in first.stdout
    run = tmp_path / "cmp/runs/reservation/demand/seed1"
    config = json.loads((run / "config.json").read_text())
    assert config["demand"].startswith("d.csv (sha256 ")
    assert (tmp_path / "cmp/tables/demand.csv").read_text().startswith("demand,method,")
    again = _cli(tmp_path, "compare", "--methods", "reservation", "--demand", "d.csv",
                 "--out", "cmp", *short)
    assert "1 runs: 1 already complete, 0 to run" in again.stdout
    (tmp_path / "d.csv").write_text(DEMAND.replace("600", "700"))
    changed = _cli(tmp_path, "compare", "--methods", "reservation", "--demand", "d.csv",
                   "--out", "cmp", *short)
    assert "1 runs: 0 already complete, 1 to run" in changed.stdout
    sweep = _cli(tmp_path, "sweep", "--methods", "reservation", "--demand", "d.csv",
                 "--hv-shares", "0,0.5", "--out", "sw", *short)
    assert sweep.returncode == 0, sweep.stderr
    assert (tmp_path / "sw/sweep/hv0.5/demand.md").read_text().startswith("Demand d.csv")
    assert (tmp_path / "sw/sweep-demand.png").is_file()
    for command, flag in (("compare", "--flows"), ("sweep", "--flow")):
        bad = _cli(tmp_path, command, "--methods", "reservation", "--demand", "d.csv", flag,
                   "450", "--out", "bad")
        assert bad.returncode == 2 and f"{flag} and --demand both set the arrivals" in bad.stderr


ROUTES = """<routes>
    <vType id="hv"/>
    <route id="we" edges="W2C C2E"/>
    <flow id="even" route="we" begin="0" end="600" vehsPerHour="720"/>
    <flow id="poisson" from="E2C" to="C2W" begin="100" end="20000" period="exp(0.1)"
          type="cav"/>
    <flow id="tries" begin="0" probability="0.05" type="hv"><route edges="N2C C2S"/></flow>
    <flow id="count" from="S2C" to="C2E" begin="50" end="650" number="30"/>
    <flow id="capped" from="N2C" to="C2E" begin="0" period="10" number="7"/>
    <vehicle id="solo" depart="12.5"><route edges="S2C C2N"/></vehicle>
    <trip id="t" depart="20" from="W2C" to="C2N"/>
</routes>
"""


def test_a_route_file_keeps_each_flows_own_timing(default_scenario, tmp_path):
    """SUMO's flows as SUMO times them: equal gaps for vehsPerHour, number and period, Poisson
    for period="exp(r)", one try a second for probability; types hv/cav fix the kind."""
    from harl_aim.scenario.demand import file_demand, read_demand_file

    path = tmp_path / "routes.rou.xml"
    path.write_text(ROUTES)
    net, end = default_scenario.net, 20_000.0
    d = file_demand(net, read_demand_file(path), hv_share=0.5, end_time=end, seed=2)
    turn: dict[tuple[str, str], np.ndarray] = {}
    for m in net.movements:
        turn.setdefault((m.from_edge, m.to_edge), []).append(m.index)

    def on(a, b):
        return np.isin(d.movement, turn[a, b])

    even = d.depart[on("W2C", "C2E")]
    np.testing.assert_allclose(even, np.arange(120) * 5.0)  # 720 veh/h from 0 until 600 s
    count = d.depart[on("S2C", "C2E")]
    np.testing.assert_allclose(count, 50.0 + np.arange(30) * 20.0)  # 30 over [50, 650)
    np.testing.assert_allclose(d.depart[on("N2C", "C2E")], np.arange(7) * 10.0)
    poisson = d.depart[on("E2C", "C2W")]
    n = 0.1 * (end - 100)
    assert abs(len(poisson) - n) < 4 * np.sqrt(n) and poisson.min() >= 100
    assert not d.is_hv[on("E2C", "C2W")].any()
    tries = d.depart[on("N2C", "C2S")]
    assert abs(len(tries) - 0.05 * end) < 4 * np.sqrt(0.05 * end)
    assert np.all(tries == np.round(tries)) and d.is_hv[on("N2C", "C2S")].all()
    assert d.depart[on("S2C", "C2N")].tolist() == [12.5]
    assert d.depart[on("W2C", "C2N")].tolist() == [20.0]
    untyped = on("W2C", "C2E") | on("S2C", "C2E")
    assert 0.3 < d.is_hv[untyped].mean() < 0.7  # drawn by --hv-share 0.5


def test_a_route_file_runs_as_is(tmp_path):
    (tmp_path / "r.rou.xml").write_text(ROUTES)
    run = _cli(tmp_path, "evaluate", "--method", "sumo-priority", "--demand", "r.rou.xml",
               "--duration", "60", "--warmup", "20", "--out", "out")
    assert run.returncode == 0, run.stderr
    assert "sumo-priority at demand r.rou.xml" in run.stdout
    assert json.loads((tmp_path / "out/metrics.json").read_text())["vehicles_measured"] > 10


@pytest.mark.parametrize(("text", "says"), [
    ("<routes><flow id='f'", "is not valid XML"),
    ("<net/>", "is not a SUMO route file (its root is <net>"),
    ("<routes><vType id='x'/></routes>", "has no <flow>, <vehicle> or <trip>"),
    ("<routes><trip id='t' from='W2C' to='C2E'/></routes>", "<trip id='t'>: needs depart"),
    ("<routes><trip id='t' depart='triggered' from='W2C' to='C2E'/></routes>",
     "depart must be a number of seconds"),
    ("<routes><flow id='f' from='W2C' to='C2E' period='2' probability='0.1'/></routes>",
     "needs exactly one of vehsPerHour, period, probability, number"),
    ("<routes><flow id='f' from='W2C' to='C2E' probability='2'/></routes>",
     "probability must be (0, 1]"),
    ("<routes><flow id='f' route='r' vehsPerHour='5'/></routes>", "route 'r' is not defined"),
    ("<routes><flow id='f' from='W2C' vehsPerHour='5'/></routes>", "needs a route of at least"),
    ("<routes><flow id='f' from='W2C' to='C2W' vehsPerHour='5'/></routes>",
     "turn W2C -> C2W is not a turn of this net"),
])
def test_bad_route_files_are_one_line(default_scenario, tmp_path, text, says):
    _refused_in_one_line(default_scenario, tmp_path / "bad.rou.xml", text, says)
