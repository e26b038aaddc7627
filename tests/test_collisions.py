"""Collisions are really counted: the no-control fixture crashes, SUMO's own rules do not."""

import xml.etree.ElementTree as ET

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
