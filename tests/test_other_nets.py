"""The methods on nets other than the generated junction, built with netconvert as a user
would: the reservation methods on a T-junction and a 4-way junction with three incoming lanes
per approach, with many HVs and few: no collision, no deadlock, traffic crosses; and every
rule-based method for 10 minutes on nets built with netconvert's defaults."""

import pytest

from conftest import OWN_NETS, own_net
from harl_aim.control import make_controller
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.metrics import summarize
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.scenario.examples import four_way_three_lanes, t_junction

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


@pytest.fixture(scope="module", params=["t-junction", "four-way-3"])
def net(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(request.param)
    return t_junction(folder) if request.param == "t-junction" else four_way_three_lanes(folder)


@pytest.mark.parametrize("method", ["reservation", "fcfs-vtl", "fcfs-vtl-platoon"])
@pytest.mark.parametrize("hv_share", [0.2, 0.8])
def test_reservation_methods_cross_without_collisions(tmp_path, net, method, hv_share):
    run = RunConfig(method=method, duration=420.0, warmup=60.0, seed=3)
    sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=hv_share), tmp_path,
                        end_time=run.end_time, seed=run.seed, net_file=net)
    summary = summarize(run_scenario(sc, make_controller(method), run), run.warmup,
                        run.end_time)
    assert summary.collisions == 0
    assert summary.deadlocked == 0
    assert summary.vehicles_measured > 50


RULE_BASED = ("fixed-time", "lqf", "fcfs-vtl", "fcfs-vtl-platoon", "reservation",
              "sumo-priority")


RESERVING = ("fcfs-vtl", "fcfs-vtl-platoon", "reservation")


@pytest.mark.parametrize("net_name", OWN_NETS)
@pytest.mark.parametrize("method", RULE_BASED)
def test_every_rule_based_method_runs_on_nets_with_netconvert_defaults(
        tmp_path, net_name, method):
    """The 5-arm net has entrance lanes with two links into one exit edge (each vehicle must
    take its own movement's) and movements from one lane that part slowly (a CAV must not
    run into the other movement's vehicle ahead before they have parted)."""
    net = own_net(net_name, tmp_path / "net")
    run = RunConfig(method=method, duration=600.0, warmup=60.0, seed=2)
    sc = build_scenario(ScenarioConfig(flow=450.0, hv_share=0.5), tmp_path / "sc",
                        end_time=run.end_time, seed=run.seed, net_file=net)
    summary = summarize(run_scenario(sc, make_controller(method), run), run.warmup,
                        run.end_time)
    assert summary.vehicles_measured > 50 and not summary.deadlocked, summary
    if method in RESERVING:
        assert summary.collisions == 0, summary


def test_a_nets_own_traffic_light_is_the_signal_plan(tmp_path):
    """On a traffic_light net, fixed-time runs the net's program (phases and durations) and
    LQF chooses among its green phases; on a net without one, `phase_plan=net` is refused."""
    from harl_aim.errors import UsageError
    from harl_aim.scenario.netfile import read_net
    from harl_aim.sim.simulation import Simulation

    net = own_net("traffic-light", tmp_path / "net")
    program = read_net(net).program
    assert len(program) >= 2 and all(d > 0 for d, _ in program)
    sc = build_scenario(ScenarioConfig(flow=450.0, hv_share=0.5), tmp_path / "sc",
                        end_time=200.0, seed=1, net_file=net)
    assert sc.signal_program == program
    fixed, lqf = make_controller("fixed-time"), make_controller("lqf")
    sent, served = [], set()
    with Simulation(sc, signalized=True) as sim:
        fixed.reset(sc, sim.signal_links)
        lqf.reset(sc, sim.signal_links)
        for _ in range(1500):  # 150 s: more than a cycle of the program
            snap = sim.step()
            cmd = fixed.act(snap)
            if cmd.signal:
                sim.set_signal(cmd.signal)
                sent.append((round(snap.time, 1), cmd.signal))
            served |= {lqf.act(snap).signal} - {None}
    # each of the program's phases in its turn, for its own duration
    starts = [0.0]
    for d, _ in program:
        starts.append(starts[-1] + d)
    cycle = starts[-1]
    expected = [(round(max(t0 + k * cycle, 0.1), 1), state) for k in range(3)
                for t0, (_, state) in zip(starts, program) if t0 + k * cycle <= 150.0]
    assert sent == expected
    greens = [state for _, state in program if "y" not in state]
    assert [g for g, _, _ in lqf.states] == greens and greens[0] in served
    generated = build_scenario(ScenarioConfig(flow=450.0), tmp_path / "gen", end_time=10.0,
                               seed=1)
    with pytest.raises(UsageError, match="phase plan 'net' needs a net"):
        make_controller("fixed-time", settings={"fixed_time": {"phase_plan": "net"}}).reset(
            generated, None)
