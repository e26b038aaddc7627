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
