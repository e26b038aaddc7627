"""Collisions are really counted: the no-control fixture crashes, SUMO's own rules do not."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from harl_aim.control import make_controller
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.metrics import summarize
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.scenario.demand import vehicle_index

pytestmark = pytest.mark.sumo
RUN = RunConfig(duration=240.0, warmup=60.0)


def _run(tmp_path, method, hv_share, extra=None):
    sc = build_scenario(ScenarioConfig(flow=600.0, hv_share=hv_share), tmp_path,
                        end_time=RUN.end_time, seed=3)
    return run_scenario(sc, make_controller(method), RUN, extra_options=extra)


def test_no_control_collides_and_matches_sumos_collision_output(tmp_path):
    out = tmp_path / "collisions.xml"
    rec = _run(tmp_path, "no-control", hv_share=0.0, extra={"collision-output": str(out)})
    theirs = [(float(c.get("time")), vehicle_index(c.get("collider")),
               vehicle_index(c.get("victim")), c.get("type"))
              for c in ET.parse(out).getroot().iter("collision")]
    ours = [(c.time, c.collider, c.victim, c.kind) for c in rec.collisions]
    assert len(ours) > 5
    assert ours == theirs
    assert any(kind == "junction" for *_, kind in ours)
    # collided vehicles are removed and never counted as served
    summary = summarize(rec, RUN.warmup, RUN.end_time)
    assert summary.collisions == sum(t >= RUN.warmup for t, *_ in ours)
    assert summary.collisions_per_hour == pytest.approx(summary.collisions / (RUN.duration / 3600))
    collided = rec.collided.nonzero()[0]
    assert len(collided) >= 2 * len(ours) - 1  # a vehicle may be hit once only (removed)
    assert all(rec.arrive[collided] != rec.arrive[collided])  # NaN: never arrived


def test_every_vehicle_obeying_sumos_right_of_way_never_collides(tmp_path):
    rec = _run(tmp_path, "sumo-priority", hv_share=0.5)
    assert rec.collisions == []
    assert (rec.t_exit == rec.t_exit).sum() > 50  # traffic did flow through the junction


def test_collisions_csv_lists_sumos_events_one_for_one(tmp_path):
    """Every event of SUMO's own --collision-output is one row of collisions.csv, with the
    pair's movements and, where their paths cross or merge, the conflict point they met at."""
    import subprocess
    import sys

    from harl_aim.io import atomic_write_text
    from harl_aim.metrics.collisions import collision_rows, collisions_csv

    out = tmp_path / "sumo-collisions.xml"
    sc = build_scenario(ScenarioConfig(flow=600.0, hv_share=0.2), tmp_path / "sc",
                        end_time=RUN.end_time, seed=3)
    rec = run_scenario(sc, make_controller("no-control"), RUN,
                       extra_options={"collision-output": str(out)})
    rows = collision_rows(rec, sc, "no-control")
    theirs = [(f"{float(c.get('time')):.2f}", c.get("collider"), c.get("victim"), c.get("type"),
               c.get("lane")) for c in ET.parse(out).getroot().iter("collision")]
    assert len(theirs) >= 3
    assert [(r["time_s"], r["collider_id"], r["victim_id"], r["kind"], r["lane"])
            for r in rows] == theirs
    for r in rows:
        for side in ("collider", "victim"):
            k = vehicle_index(r[f"{side}_id"])
            assert int(r[f"{side}_movement"]) == sc.demand.movement[k]
            assert r[f"{side}_type"] == ("hv" if sc.demand.is_hv[k] else "cav")
            assert r[f"{side}_driven_by"] == ("sumo" if sc.demand.is_hv[k] else "no-control")
            assert r[f"{side}_controller_state"] == ""  # no-control decides nothing
            assert len(r[f"{side}_speed_last_3s_m_s"].split()) <= 30
        if r["where"] == "junction" and r["conflict_point"]:
            p = int(r["conflict_point"])
            pair = {int(r["collider_movement"]), int(r["victim_movement"])}
            assert set(sc.conflicts.movements[p].tolist()) == pair
            assert float(r["point_distance_m"]) < 15.0
    assert sum(r["where"] == "junction" and r["conflict_point"] != "" for r in rows) >= 2
    run_dir = tmp_path / "run"
    atomic_write_text(run_dir / "collisions.csv", collisions_csv(rows))
    printed = subprocess.run([sys.executable, "-m", "harl_aim.cli", "collisions", str(run_dir)],
                             capture_output=True, text=True, timeout=60)
    assert printed.returncode == 0, printed.stderr
    assert printed.stdout.startswith(f"{len(rows)} collision events in 1 run(s)")
    assert "by pair type:" in printed.stdout and "by conflict point:" in printed.stdout


@pytest.mark.sumo
def test_a_learned_controller_tells_the_table_state_of_its_cavs(run_controller):
    from harl_aim.metrics.collisions import cause

    _sc, ctrl, _rec, _entered = run_controller("harl", flow=900.0, hv_share=0.5,
                                               duration=60.0)
    snap = ctrl.process.snap
    cavs = snap.index[~snap.is_hv & np.isin(np.arange(len(snap.index)), ctrl.process.rows)]
    states = [ctrl.describe(int(k), snap.time) for k in cavs]
    assert states and all(s.startswith("learned: ") and " table " in s for s in states)
    assert ctrl.describe(int(snap.index[snap.is_hv][0]), snap.time) == ""  # HVs: not ours
    row = {"where": "junction", **{f"{side}_{key}": value for side in ("collider", "victim")
                                   for key, value in (("type", "cav"), ("speed_m_s", "5"),
                                                      ("controller_state", ""))}}
    row["collider_controller_state"] = "learned: junction, table HOLD (clash) at the decision"
    assert cause(row) == "learned CAV kept its slots by the HOLD rule while it clashed"


def test_motion_tells_speeding_up_steady_and_how_hard_a_vehicle_slowed():
    from harl_aim.metrics.collisions import motion

    def speeds(v):
        return " ".join(f"{x:.2f}" for x in v)

    ramp = np.arange(30) * 0.1
    assert motion(speeds(5 + 0.1 * ramp)) == "steady"
    assert motion(speeds(5 + 1.0 * ramp)) == "speeding up"
    assert motion(speeds(8 - 1.0 * ramp)) == "slowing, at most 1.2 m/s^2"
    # a second of 4 m/s^2 at the end of an otherwise steady run
    late = np.r_[np.full(20, 8.0), 8 - 0.4 * np.arange(1, 11)]
    assert motion(speeds(late)) == "slowing, harder than 1.2 m/s^2 in some half-second"
    assert motion(speeds([3.0, 3.1, 3.2])) is None
