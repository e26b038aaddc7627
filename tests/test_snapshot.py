"""Every snapshot field equals what SUMO itself reports, vehicle by vehicle.

The simulation layer reads only each vehicle's odometer and derives the rest; this test asks
SUMO for each value directly and compares."""

import numpy as np
import pytest

from harl_aim.scenario import WINDOW_START_M, ScenarioConfig, build_scenario
from harl_aim.scenario.demand import vehicle_id
from harl_aim.sim.simulation import Simulation

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("signalized", [False, True])
def test_snapshot_matches_sumo_getters(tmp_path, signalized):
    sc = build_scenario(ScenarioConfig(flow=1500.0, hv_share=0.5), tmp_path, end_time=150.0,
                        seed=7)
    checked = most_pending = 0
    with Simulation(sc, signalized=signalized) as sim:
        veh = sim._sumo.vehicle
        for step in range(1500):
            snap = sim.step()
            if step % 7:
                continue
            ids = [vehicle_id(k) for k in snap.index]
            assert sorted(ids) == sorted(veh.getIDList())
            assert snap.pending == len(sim._sumo.simulation.getPendingVehicles())
            most_pending = max(most_pending, snap.pending)
            if not ids:
                continue
            np.testing.assert_allclose(snap.xy, [veh.getPosition(v) for v in ids], atol=1e-6)
            np.testing.assert_allclose(snap.speed, [veh.getSpeed(v) for v in ids], atol=1e-6)
            heading_err = (snap.angle - [veh.getAngle(v) for v in ids] + 180) % 360 - 180
            assert np.abs(heading_err).max(initial=0) < 1e-6
            assert [sim.lanes.ids[c] for c in snap.lane] == [veh.getLaneID(v) for v in ids]
            read = ~np.isnan(snap.fuel_rate)
            fuel = [veh.getFuelConsumption(ids[j]) for j in np.flatnonzero(read)]
            np.testing.assert_allclose(snap.fuel_rate[read], fuel)
            assert np.all(read == ((snap.dist_to_stop <= WINDOW_START_M)
                                   & (snap.dist_to_stop > -sim.lanes.path_length[snap.movement])))
            checked += len(ids)
    assert checked > 2000
    assert most_pending > 0  # the backlog count was checked while there was one


def test_every_vehicle_takes_its_own_movements_link_where_a_lane_has_two_into_one_edge(
        tmp_path):
    """On the 5-arm net some entrance lanes have two links into the same exit edge. SUMO
    would choose one of them itself, by the traffic on the exit lanes, so a vehicle could drive
    another movement's path than its own and wait at that link's red light. The routes'
    arrival lane keeps each on its own (checked under `reservation`, whose virtual lights
    make the choice matter)."""
    from conftest import own_net
    from harl_aim.control import make_controller
    from harl_aim.evaluate import RunConfig, control_step
    from harl_aim.metrics import Recorder
    from harl_aim.scenario.netfile import read_net

    net_file = own_net("five-arms", tmp_path / "net")
    net = read_net(net_file)
    edges = [(m.from_lane, m.to_edge) for m in net.movements]
    assert len(set(edges)) < len(edges)  # the case this test is about is on the net
    run = RunConfig(method="reservation", duration=240.0, warmup=60.0, seed=2)
    sc = build_scenario(ScenarioConfig(flow=450.0, hv_share=0.5), tmp_path / "sc",
                        end_time=run.end_time, seed=run.seed, net_file=net_file)
    controller = make_controller(run.method)
    rec = Recorder(len(sc.demand), sc.net.path_lengths, run.step_length, run.window_start,
                   run.deadlock_after)
    inside = 0
    with Simulation(sc, signalized=True) as sim:
        controller.reset(sc, sim.signal_links)
        veh = sim._sumo.vehicle
        for step in range(round(run.end_time / run.step_length)):
            snap = control_step(sim, controller, rec)
            if step % 5 or not len(snap):
                continue
            # one exactly at its line (to 1e-9 m) is on either lane: SUMO's is the next one
            off = np.abs(snap.dist_to_stop) > 1e-9
            lanes = [veh.getLaneID(vehicle_id(k)) for k in snap.index[off]]
            assert [sim.lanes.ids[c] for c in snap.lane[off]] == lanes, snap.time
            inside += sum(lane.startswith(":") for lane in lanes)
    assert inside > 100


def test_a_run_leaves_nothing_in_the_temporary_directory(tmp_path, monkeypatch):
    """SUMO's tripinfo output goes to a scratch folder, read and removed when the run closes:
    whether anyone asks for the time losses or not, and when the run ends by an exception."""
    import tempfile

    sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.5), tmp_path / "sc",
                        end_time=60.0, seed=3)
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    with Simulation(sc) as sim:
        while sim.time < 59.0:
            sim.step()
        assert next(p.name for p in scratch.iterdir()).startswith("harl-aim-")
    assert list(scratch.iterdir()) == []
    losses = sim.trip_time_loss()  # read at the close, after the folder went
    assert losses and all(v >= 0.0 for v in losses.values())
    with pytest.raises(KeyError, match="stopped"), Simulation(sc) as sim:
        sim.step()
        raise KeyError("stopped")
    assert list(scratch.iterdir()) == []
