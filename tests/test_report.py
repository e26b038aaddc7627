"""Reports drawn from saved records: the paper's tables beside ours, conflict-point occupancy
from a trace, and the figures (written atomically, readable PNGs)."""

import numpy as np
import pytest

from harl_aim.report import paper
from harl_aim.report.compare_tables import write_tables
from harl_aim.report.plots import conflict_occupancy, plot_bars, plot_sweep, plot_training
from harl_aim.rl.trainer import history_csv
from harl_aim.scenario import ScenarioConfig, build_scenario

PNG = b"\x89PNG\r\n\x1a\n"


def _metrics(c, t, deadlocked=0):
    return {"collisions_per_hour": c, "t_cross_mean": t, "t_cross_std": 1.0,
            "fuel_ml_per_vehicle": 10.0, "throughput_veh_per_hour": 3000.0,
            "time_loss_mean": 5.0, "backlog": 0, "deadlocked": deadlocked}


def test_paper_tables_put_the_papers_figures_beside_ours(tmp_path):
    results = {1200.0: {"harl": [_metrics(0, 9.0), _metrics(6, 11.0, deadlocked=1)],
                        "reservation": [_metrics(0, 70.0)] * 2}}
    (md,) = paper.write_paper_tables(tmp_path, results, 2, 0.8)
    text = md.read_text()
    assert "the paper's Table 6" in text and "HV share 0.8" in text
    harl = next(line for line in text.splitlines() if line.startswith("| harl |"))
    # paper C 11 beside ours 3.0, whose t interval (3.0 ± 38.1) is cut at 0 since C >= 0;
    # paper t_cross 8.69 beside ours 10.00 (9 and 11 s: ± 12.71, cut at 0 too)
    cells = [c.strip() for c in harl.strip("|").split("|")]
    assert cells[1] == "11.0" and cells[2] == "3.0 (0 to 41.1)"
    assert cells[3] == "8.69" and cells[4] == "10.00 (0 to 22.71)"
    assert "70.00 ± 0.00" in text  # an interval above 0 keeps its ± form
    reservation = next(line for line in text.splitlines() if line.startswith("| reservation"))
    assert reservation.split("|")[2].strip() == "-"  # not in the paper
    assert cells[-1] == "1" and reservation.strip("|").split("|")[-1].strip() == "0"  # runs
    csv_text = (tmp_path / "paper_flow1200.csv").read_text().splitlines()
    assert csv_text[1].startswith("1200,0.8,harl,2,11,8.69,7.28,16.23,3,")
    assert r"\begin{tabular}" in (tmp_path / "paper_flow1200.tex").read_text()


def test_a_shielded_methods_interventions_stand_under_its_tables(tmp_path):
    shielded = [{**_metrics(0, 20.0), "shield_interventions_per_cav": v,
                 "shield_overridden_s_per_cav": 100.0 + v} for v in (8.0, 10.0, 12.0)]
    results = {900.0: {"harl-shield": shielded, "lqf": [_metrics(0, 30.0)] * 3}}
    (ours,) = write_tables(tmp_path, results, 3)
    (beside,) = paper.write_paper_tables(tmp_path, results, 3, 0.8)
    for text in (ours.read_text(), beside.read_text()):
        notes = [line for line in text.splitlines() if line.startswith("`")]
        # 8, 10 and 12: mean 10.0, t(2) 4.303 x 2 / sqrt(3) = 4.97, written to one decimal
        assert notes == ["`harl-shield`: shield interventions 10.0 ± 5.0 per CAV; speed "
                         "overridden 110.0 ± 5.0 s per CAV."]
    (alone,) = write_tables(tmp_path / "plain", {900.0: {"lqf": [_metrics(0, 30.0)]}}, 1)
    assert alone.read_text().rstrip().splitlines()[-1].startswith("| lqf |")


@pytest.mark.sumo
def test_conflict_occupancy_counts_vehicle_bodies_on_points(tmp_path):
    sc = build_scenario(ScenarioConfig(), tmp_path, end_time=10.0, seed=1)
    cp = sc.conflicts
    p = 0
    m1, m2 = cp.movements[p]
    s1, s2 = cp.distance[m1, p], cp.distance[m2, p]
    length = 5.0
    # columns: time, vehicle, movement, dist_to_stop, speed, is_hv
    trace = np.array([
        [0.0, 1, m1, -(s1 + 1.0), 5, 0],     # front 1 m past the point: covers it
        [0.0, 2, m2, -(s2 - 0.5), 5, 0],     # front 0.5 m before it: does not
        [0.1, 1, m1, -(s1 + 4.9), 5, 0],     # rear 0.1 m before the point: still covers
        [0.1, 2, m2, -(s2 + 0.2), 5, 0],     # front past it: two vehicles on the point
        [0.2, 1, m1, -(s1 + 5.1), 5, 0],     # rear past the point: free of 1
        [0.2, 2, m2, -(s2 + 1.0), 5, 1],
    ])
    times, count = conflict_occupancy(trace, cp, length)
    assert times.tolist() == [0.0, 0.1, 0.2]
    assert count[p].tolist() == [1, 2, 1]
    # nobody covers a point their movements do not pass
    others = np.flatnonzero(~np.isin(np.arange(cp.count), np.flatnonzero(
        ~np.isnan(cp.distance[m1]) | ~np.isnan(cp.distance[m2]))))
    assert not count[others].any()


@pytest.mark.parametrize("draw", ["training", "bars", "sweep"])
def test_figures_are_written_as_png(tmp_path, draw):
    out = tmp_path / f"{draw}.png"
    if draw == "training":
        rows = [{"epoch": e, "sim_time_s": 600.0 * e, "sim/collisions_per_h": 6.0 / e,
                 "sim/t_cross_s": 10.0 + e, "train/agent0/episode_reward": -100.0 + e}
                for e in (1, 2, 3)]
        run = tmp_path / "run"
        run.mkdir()
        (run / "train.csv").write_text(history_csv("sac", rows))
        plot_training([run], out)
    elif draw == "bars":
        plot_bars({450.0: {"a": [_metrics(0, 5)] * 3, "b": [_metrics(2, 9)]}}, out, "t")
    else:
        plot_sweep({0.2: {"a": [_metrics(0, 5)] * 2}, 0.8: {"a": [_metrics(1, 7)] * 2}}, 900.0,
                   out)
    assert out.read_bytes()[:8] == PNG
    assert not list(tmp_path.glob(".*.tmp"))


def test_bars_say_what_they_show(monkeypatch, tmp_path):
    """Every panel titled and labelled, 0 at the bottom of each axis (also when every C is 0),
    error bars only with two seeds or more and never below 0, the paper's marks, a legend."""
    from harl_aim.report import plots

    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, out: figures.append(fig) or out)
    results = {450.0: {"a": [_metrics(0, 5), _metrics(0, 6), _metrics(0, 30)],
                       "b": [_metrics(0, 9)]}}
    plot_bars(results, tmp_path / "b.png", "what, where, which runs",
              paper={450.0: {"a": {"t_cross_mean": 7.0}}})
    (fig,) = figures
    assert fig._suptitle.get_text() == "what, where, which runs"
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["a", "b", "paper"]
    c, t_cross, fuel = fig.axes
    for ax in (c, t_cross, fuel):
        assert ax.get_title() and ax.get_xlabel() == "flow [veh/lane/h]" and ax.get_ylabel()
        assert ax.get_ylim()[0] == 0
    assert c.get_ylim() == (0, 1.0)  # all C are 0: an axis from 0 to 1, not around 0
    # one errorbar (method a: 3 seeds), none for b (1 seed); its lower end is cut at 0
    from matplotlib.collections import LineCollection, PathCollection

    (errors,) = [coll for coll in t_cross.collections if isinstance(coll, LineCollection)]
    ((_, low), (_, high)), = errors.get_segments()
    assert low == 0.0 and high > 13.67  # mean 13.67 s, the t interval reaches below 0
    (marks,) = [coll for coll in t_cross.collections if isinstance(coll, PathCollection)]
    np.testing.assert_allclose(marks.get_offsets(), [[-0.2, 7.0]])  # the paper's 7.0 s


@pytest.mark.sumo
def test_time_space_and_occupancy_figures_name_their_lanes_and_points(monkeypatch, tmp_path):
    from harl_aim.report import plots

    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, out: figures.append(fig) or out)
    sc = build_scenario(ScenarioConfig(), tmp_path, end_time=10.0, seed=1)
    first = sc.net.movements[0]
    lanes = sorted({m.from_lane for m in sc.net.movements if m.from_edge == first.from_edge})
    trace = np.array([[t, 1, first.index, 20.0 - 5 * t, 5.0, 0] for t in range(5)], float)
    plots.plot_time_space(trace, sc.net, tmp_path / "ts.png", "a run")
    plots.plot_conflict_occupancy(trace, sc.conflicts, 5.0, tmp_path / "co.png", "a run",
                                  net=sc.net)
    time_space, occupancy = figures
    assert time_space._suptitle.get_text() == "a run"
    titles = [ax.get_title() for ax in time_space.axes]
    assert len(titles) == len(lanes) == 2  # one panel per lane of the approach, named
    assert all(f"lane {lane} (" in t for lane, t in zip(lanes, titles))
    where, when = occupancy.axes
    assert "conflict points" in where.get_title() and where.get_xlabel() == "x [m]"
    numbers = {t.get_text() for t in where.texts}
    assert numbers == {str(i) for i in range(sc.conflicts.count)}  # every point labelled
    assert "a run" in when.get_title() and "number on the map" in when.get_ylabel()


def test_a_collision_panel_with_the_papers_hundreds_goes_logarithmic_above_1(monkeypatch,
                                                                              tmp_path):
    """The paper's SAC has 688 collisions per hour: ours, at 0-10, must stay visible."""
    from harl_aim.report import plots

    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, out: figures.append(fig) or out)
    results = {900.0: {"sac": [_metrics(0, 5)], "harl": [_metrics(7, 9)]}}
    plot_bars(results, tmp_path / "b.png", "t",
              paper={900.0: {"sac": {"collisions_per_hour": 688.0}}})
    plot_bars(results, tmp_path / "c.png", "t")
    logged, linear = figures[0].axes[0], figures[1].axes[0]
    assert logged.get_yscale() == "symlog" and logged.get_ylim()[0] == 0
    assert logged.get_ylim()[1] > 688 and "log above 1" in logged.get_ylabel()
    assert linear.get_yscale() == "linear" and linear.get_ylim()[0] == 0


def test_training_curves_say_which_runs_and_what_each_axis_is(monkeypatch, tmp_path):
    from harl_aim.report import plots

    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, out: figures.append(fig) or out)
    rows = [{"epoch": e, "sim_time_s": 600.0 * e, "sim/collisions_per_h": 6.0 / e,
             "sim/t_cross_s": 10.0 + e, "train/agent0/episode_reward": -100.0 + e}
            for e in (1, 2)]
    run = tmp_path / "sac-900"
    run.mkdir()
    (run / "train.csv").write_text(history_csv("sac", rows))
    plot_training([run], tmp_path / "t.png")
    (fig,) = figures
    assert "sac-900" in fig._suptitle.get_text()
    for ax in fig.axes:
        assert ax.get_title() and ax.get_ylabel() and ax.get_xlabel() == "simulated hours trained"
