"""Observations of the four agents: shapes, one ego equals its batch row, value ranges."""

import numpy as np
import pytest

from harl_aim.reservation import ReservationBuilder
from harl_aim.rl.observations import ObservationBuilder
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.scenario.examples import t_junction
from harl_aim.sim.simulation import Simulation

pytestmark = pytest.mark.sumo


def _snapshot(sc, steps=600):
    with Simulation(sc) as sim:
        for _ in range(steps):
            snap = sim.step()
    return snap


def _observe(sc, snap):
    table = ReservationBuilder(sc.conflicts).build(snap.movement, snap.dist_to_stop,
                                                   snap.speed, sc.vehicles.length)
    egos = np.flatnonzero(~snap.is_hv)
    return ObservationBuilder(sc), table, egos


@pytest.mark.parametrize("net", ["default", "t-junction"])
def test_shapes_follow_the_net(tmp_path, net):
    net_file = None if net == "default" else t_junction(tmp_path / "net")
    sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.0), tmp_path / "sc",
                        end_time=60.0, seed=3, net_file=net_file)
    n_c = len(sc.net.movements)
    assert n_c == (16 if net == "default" else 6)
    snap = _snapshot(sc)
    builder, table, egos = _observe(sc, snap)
    obs = builder.observe(snap, table, egos)
    e = len(egos)
    assert e > 5
    assert obs.x.shape == (e, n_c, 6) and obs.G.shape == (e, n_c, 9, 6)
    assert obs.R.shape == obs.R_fine.shape == (e, 15, 15, 3)
    a1 = np.zeros(e)
    assert obs.flat(1).shape == (e, n_c * 6 + n_c * 54)
    assert obs.flat(2, a1).shape == (e, n_c * 60 + 1)
    assert obs.flat(3).shape == (e, n_c * 6 + 675)
    assert obs.flat(4, a1).shape == (e, n_c * 6 + 676)
    # x is one-hot over connections
    assert np.all((np.abs(obs.x).sum(axis=2) > 0).sum(axis=1) <= 1)


def test_one_ego_alone_equals_its_row_in_the_batch_and_ranges(tmp_path):
    sc = build_scenario(ScenarioConfig(flow=1200.0, hv_share=0.3), tmp_path, end_time=80.0,
                        seed=5)
    snap = _snapshot(sc, 700)
    builder, table, egos = _observe(sc, snap)
    batch = builder.observe(snap, table, egos)
    for j in (0, len(egos) // 2, len(egos) - 1):
        alone = builder.observe(snap, table, egos[j:j + 1])
        for name in ("x", "G", "R", "R_fine"):
            np.testing.assert_array_equal(getattr(alone, name)[0], getattr(batch, name)[j])
    assert batch.G[..., 2].max() > 0 and batch.R.max() > 0  # something was seen
    for arr in (batch.x, batch.G):
        assert np.all((arr[..., :2] >= -1) & (arr[..., :2] <= 1))
        assert np.all((arr[..., 2] >= 0) & (arr[..., 2] <= 1))
        assert np.all((arr[..., 3] >= 0) & (arr[..., 3] < 1))
        assert set(np.unique(arr[..., 4:])) <= {0.0, 1.0}
    for grid in (batch.R, batch.R_fine):
        assert grid.min() >= 0 and grid.max() <= 1
    # the ego never appears in its own G
    own = batch.G[np.arange(len(egos)), snap.movement[egos]]
    ego_feats = builder.features(snap, table.in_conflict)[egos]
    assert not np.any(np.all(own[:, :, :5] == ego_feats[:, None, :5], axis=2)
                      & (np.abs(own).sum(axis=2) > 0))


def test_the_local_view_is_the_same_on_every_junction_and_sees_the_nearest_first(tmp_path):
    from harl_aim.rl.observations import ObservationConfig
    from harl_aim.rl.process import DecisionConfig, learned_method

    cfg = ObservationConfig(layout="local", neighbours=12)
    dims = {}
    for net in ("default", "t-junction"):
        net_file = None if net == "default" else t_junction(tmp_path / "net")
        sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.3), tmp_path / net,
                            end_time=60.0, seed=3, net_file=net_file)
        dims[net] = learned_method("harl")(sc, DecisionConfig(observation=cfg)).obs_dims()
        snap = _snapshot(sc)
        _, table, egos = _observe(sc, snap)
        obs = ObservationBuilder(sc, cfg).observe(snap, table, egos)
        e = len(egos)
        assert obs.x.shape == (e, 7) and obs.G.shape == (e, 12, 10) and e > 3
        present = obs.G[..., 0] > 0
        assert present.any()
        # nearest first: the offsets' norm grows along G, and absent rows are all zero
        reach = np.hypot(obs.G[..., 1], obs.G[..., 2])
        assert np.all(present[:, :-1] | ~present[:, 1:])  # the present rows come first
        assert np.all((np.diff(reach, axis=1) >= -1e-6) | ~present[:, 1:])
        assert not obs.G[~present].any()
        assert np.all(np.abs(obs.G) <= 1) and np.all(np.abs(obs.x) <= 1)
        # the first neighbour of ego 0 is the vehicle nearest to it
        d = np.hypot(*(snap.xy - snap.xy[egos[0]]).T)
        d[egos[0]] = np.inf
        assert np.isclose(reach[0, 0] * cfg.neighbour_range, d.min(), atol=1e-3)
    assert dims["default"] == dims["t-junction"]


@pytest.mark.parametrize("layout", ["flat", "local"])
def test_ego_conflict_clash_shows_the_ego_whether_it_must_give_way(tmp_path, layout):
    from harl_aim.rl.observations import ObservationConfig

    sc = build_scenario(ScenarioConfig(flow=1200.0, hv_share=0.3), tmp_path, end_time=120.0,
                        seed=3)
    snap = _snapshot(sc, 200)
    _, table, egos = _observe(sc, snap)
    clash, either = table.clash[egos], table.in_conflict[egos]
    assert (either & ~clash).any() and clash.any()  # both kinds of ego are there
    views = {flag: ObservationBuilder(sc, ObservationConfig(layout=layout, ego_conflict=flag))
             .observe(snap, table, egos) for flag in ("either", "clash")}
    if layout == "flat":
        rows = np.arange(len(egos)), snap.movement[egos]
        own = {flag: v.x[rows][:, 5] for flag, v in views.items()}
    else:
        own = {flag: v.x[:, 4] for flag, v in views.items()}
    assert np.array_equal(own["either"], either) and np.array_equal(own["clash"], clash)
    # everything else is the same: the neighbours' flags are "in the set Lc" either way
    for name in ("G", "R", "R_fine"):
        np.testing.assert_array_equal(getattr(views["either"], name),
                                      getattr(views["clash"], name))
    x = {flag: v.x.copy() for flag, v in views.items()}
    for flag in x:
        if layout == "flat":
            x[flag][rows[0], rows[1], 5] = 0
        else:
            x[flag][:, 4] = 0
    np.testing.assert_array_equal(x["either"], x["clash"])


def test_stopping_inputs_are_the_distance_to_where_the_ego_must_stop_and_its_speed_margin(
        tmp_path):
    """With `stopping`, the local x gains two inputs and keeps its seven: the distance to the
    line (past it, to the next conflict point not reached) over 300 m, and how much slower
    than the speed from which 2 m/s^2 stops it 1 m before that point, a period on, it drives,
    over 15 m/s; both 1 once no point is ahead. The flat view refuses them in one line."""
    from harl_aim.config import FieldError
    from harl_aim.reservation import ReservationConfig
    from harl_aim.rl.observations import ObservationConfig
    from harl_aim.rl.process import DecisionConfig, HierarchicalProcess

    sc = build_scenario(ScenarioConfig(flow=1200.0, hv_share=0.3), tmp_path, end_time=120.0,
                        seed=3)
    snap = _snapshot(sc, 400)
    x = {}
    for stopping in (0, 1):
        process = HierarchicalProcess(sc, DecisionConfig(
            observation=ObservationConfig(layout="local", stopping=stopping),
            reservation=ReservationConfig(clearance=2.3), decision_period=0.2))
        process.begin(snap)
        x[stopping] = process.obs.x
    rows = process.rows
    assert x[0].shape == (len(rows), 7) and x[1].shape == (len(rows), 9)
    np.testing.assert_array_equal(x[1][:, :7], x[0])
    d, v = snap.dist_to_stop[rows], snap.speed[rows]
    ahead = process._tables.to_next_point(snap.movement[rows], d)
    stop_at = np.where(d > 0, d, ahead)
    none = ~np.isfinite(stop_at)
    assert (d > 0).any() and (d <= 0).any()  # before the line and inside the junction
    margin = (np.sqrt(2 * 2.0 * np.maximum(stop_at - 1.0 - 0.2 * v, 0)) - v) / 15.0
    np.testing.assert_allclose(x[1][~none, 7], np.minimum(stop_at[~none] / 300.0, 1), atol=1e-6)
    np.testing.assert_allclose(x[1][~none, 8], np.clip(margin[~none], -1, 1), atol=1e-6)
    assert np.all(x[1][none, 7:] == 1.0)
    past_the_last = ObservationBuilder(sc, ObservationConfig(layout="local", stopping=1))
    assert np.array_equal(past_the_last._stopping(np.array([9.0]), np.array([np.inf]),
                                                  np.array([0.0])), [[1.0, 1.0]])
    assert (x[1][~none, 8] < 0).any() and (x[1][~none, 8] > 0).any()
    with pytest.raises(FieldError, match="needs layout local"):
        ObservationConfig(stopping=1)
