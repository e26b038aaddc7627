"""Fuel per window against SUMO's per-step output, and per trip against its tripinfo."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from harl_aim.control import make_controller
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.scenario.demand import vehicle_index

pytestmark = pytest.mark.sumo


def test_fuel_matches_sumo_outputs(tmp_path):
    import sumolib  # here, not at the top: the module is collected without SUMO too

    run = RunConfig(duration=120.0, warmup=0.0)
    sc = build_scenario(ScenarioConfig(flow=300.0), tmp_path, end_time=run.end_time, seed=2)
    emissions, tripinfo = tmp_path / "emissions.xml", tmp_path / "tripinfo.xml"
    rec = run_scenario(sc, make_controller("fixed-time"), run, read_fuel_everywhere=True,
                       extra_options={"emission-output": str(emissions),
                                      "tripinfo-output": str(tripinfo),
                                      "device.emissions.probability": "1"})

    # distance to the stop line from SUMO's own lane positions, computed here with sumolib
    net = sumolib.net.readNet(str(sc.net_signalized.path), withInternal=True)
    incoming, internal, outgoing = {}, {}, set()
    for m in sc.net_signalized.movements:
        incoming[m.from_lane] = net.getLane(m.from_lane).getLength()
        total = 0.0
        for lane in m.internal_lanes:
            internal[lane] = total
            total += net.getLane(lane).getLength()
        outgoing.add(m.to_lane)
    window_mg = np.zeros(len(sc.demand))
    trip_mg = np.zeros(len(sc.demand))
    max_rate = np.zeros(len(sc.demand))
    for step in ET.parse(emissions).getroot().iter("timestep"):
        for v in step.iter("vehicle"):
            k, fuel = vehicle_index(v.get("id")), float(v.get("fuel")) * run.step_length
            trip_mg[k] += fuel
            max_rate[k] = max(max_rate[k], float(v.get("fuel")))
            lane, pos = v.get("lane"), float(v.get("pos"))
            path = sum(net.getLane(la).getLength()
                       for la in sc.net_signalized.movements[sc.demand.movement[k]].internal_lanes)
            d = (incoming[lane] - pos if lane in incoming else
                 -(internal[lane] + pos) if lane in internal else -(path + pos))
            if -path < d <= run.window_start:
                window_mg[k] += fuel

    done = ~np.isnan(rec.t_exit) & ~np.isnan(rec.t_enter)
    assert done.sum() > 20
    # the emission file rounds to 0.01 mg/s
    np.testing.assert_allclose(rec.fuel_window_mg[done], window_mg[done], rtol=1e-4)
    assert rec.fuel_window_mg[done].min() > 0
    # by default fuel is read inside the window only: the window's figures do not change
    default = run_scenario(sc, make_controller("fixed-time"), run)
    np.testing.assert_array_equal(default.fuel_window_mg, rec.fuel_window_mg)

    # whole trip: tripinfo also counts the step in which the vehicle arrives, which no per-step
    # output shows (the vehicle is gone when the step ends); allow exactly that one step
    trips = list(ET.parse(tripinfo).getroot().iter("tripinfo"))
    assert len(trips) > 20
    for trip in trips:
        k = vehicle_index(trip.get("id"))
        fuel_abs = float(trip.find("emissions").get("fuel_abs"))
        assert rec.fuel_read_mg[k] == pytest.approx(trip_mg[k], rel=1e-4)
        assert abs(rec.fuel_read_mg[k] - fuel_abs) <= run.step_length * max_rate[k]
        assert rec.fuel_read_mg[k] <= fuel_abs + 0.01  # tripinfo rounds to 0.01 mg
