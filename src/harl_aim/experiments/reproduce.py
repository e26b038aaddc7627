"""`harl-aim reproduce`: the paper's Tables 4-6 and figures. Every method of the paper (and our
reservation baseline) x flow x seed at each HV share, the paper's figures beside ours, bars,
training curves, and time-space and conflict-occupancy figures from traced runs; one page
(results.md) holds them all. With `train`, the learned methods are trained first.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from harl_aim.config import override
from harl_aim.control import learned_methods
from harl_aim.control.learned import shipped_name, shipped_policy, training_of
from harl_aim.control.shield import training_shield
from harl_aim.evaluate import evaluate
from harl_aim.experiments import runner
from harl_aim.experiments.grid import GridConfig, Log, complete_runs, run_grid
from harl_aim.io import atomic_write_text
from harl_aim.metrics.trace import Trace, read_trace
from harl_aim.report.approaches import write_approach_tables
from harl_aim.report.compare_tables import collect, over_seeds, write_tables
from harl_aim.report.paper import paper_metrics, write_paper_tables
from harl_aim.report.plots import (
    plot_bars,
    plot_conflict_occupancy,
    plot_time_space,
    plot_training,
)
from harl_aim.scenario.conflicts import compute_conflict_points
from harl_aim.scenario.netfile import read_net

REPRODUCED = ("fixed-time", "lqf", "fcfs-vtl", "fcfs-vtl-platoon", "sac", "harl", "harl-shield",
              "reservation", "sumo-priority")
"""The paper's six methods, in its tables' order, HARL's policy behind our safety layer, our
stronger reservation baseline, and the do-nothing reference: SUMO's priority junction with
nobody controlled, which a controller has to beat to earn its place."""
TRACED = ("harl", "reservation")
"""Methods whose trajectories are drawn: HARL and the strongest classical baseline."""
TRACE_WINDOW_S = 120.0
"""Traced simulated time after the warm-up [s]."""


@dataclass(frozen=True)
class Reproduction:
    rc: int
    """0, or 1 when a run failed."""
    tables: list[Path]
    """The paper's tables beside ours (Markdown), per HV share and flow."""
    plots: list[Path]
    page: Path
    """results.md: every table and figure on one page."""


def train_policies(grid: GridConfig, out: Path, train_cfg, train_flow: float,
                   log: Log) -> dict[float, dict[str, str]]:
    """Train every learned method at `train_flow` for each HV share (resumable, in
    out/train/METHOD-hv<share>); the policies to evaluate, per share."""
    from harl_aim.rl.config import SACConfig
    from harl_aim.rl.trainer import train, trained_policy

    policies: dict[float, dict[str, str]] = {}
    arrivals = f"demand {grid.demand}" if grid.demand else f"{train_flow:g} veh/lane/h"
    on = f" on {grid.net}" if grid.net else ""
    # one policy per shipped name: harl's, sac's, and harl-shield's own (trained behind the
    # shield); a controller driven by another's policy takes that one
    names = {shipped_name(m): m for m in sorted(learned_methods())}
    for h in grid.hv_shares:
        trained = {}
        for name, m in sorted(names.items()):
            folder = out / "train" / f"{name}-hv{h:g}"
            log(f"training {name}{on} at {arrivals}, HV share {h:g} -> {folder}")
            cfg = override(train_cfg, **training_of(m))
            train(cfg, override(grid.scenario, flow=train_flow, hv_share=h), SACConfig(),
                  folder, resume=(folder / "checkpoints" / "last.pt").exists(),
                  progress=grid.progress, net_file=grid.net, demand_file=grid.demand,
                  shield=training_shield(cfg))
            trained[name] = str(trained_policy(folder))
        policies[h] = {m: trained[shipped_name(m)] for m in learned_methods()}
    return policies


def reproduce(grid: GridConfig, out: Path, log: Log,
              policies: dict[float, dict[str, str]] | None = None) -> Reproduction:
    """Run the grid (one sub-grid per HV share, with that share's trained `policies` if given:
    their methods join the grid's), then write the tables, the figures and results.md."""
    shares = grid.hv_shares
    own = grid.net is not None or grid.demand is not None
    grids = {}
    for h in shares:
        trained = (policies or {}).get(h, {})
        methods = tuple(m for m in REPRODUCED if m in grid.methods or m in trained) + \
            tuple(m for m in grid.methods if m not in REPRODUCED)
        grids[h] = dataclasses.replace(grid, methods=methods, hv_shares=(h,),
                                       checkpoints={**grid.checkpoints, **trained})
    specs = {h: g.specs(out) for h, g in grids.items()}
    rc = run_grid(grid, [s for h in shares for s in specs[h]], grid.outs(out), log)
    where = scenario_words(grid)
    page = ["# Reproduction of the paper's Tables 4-6" + (f" on {where}" if own else ""), "",
            f"`harl-aim reproduce {'--train' if policies else '--pretrained'}`: "
            f"{len(grids[shares[0]].methods)} methods x "
            f"{'one demand file' if grid.demand else f'{len(grid.flows)} flows'} x "
            f"{grid.seeds} seeds, "
            f"{grid.run.duration:g} s measured after {grid.run.warmup:g} s warm-up, for each "
            f"HV share in {', '.join(f'{h:g}' for h in shares)}.", ""]
    if own:
        page += ["The paper's figures are for its own junction and Poisson demand, so none "
                 "stand beside these.", ""]
    tables, plots = [], []
    for h, share_out in zip(shares, grid.outs(out)):
        runs = complete_runs(specs[h])
        results = collect(runs)
        ours = write_tables(share_out / "tables", results, grid.seeds, grid.demand)
        page.append(f"## HV share {h:g}\n")
        for path in ours if own else write_paper_tables(share_out / "tables", results,
                                                        grid.seeds, h):
            tables.append(path)
            page.append(path.read_text())
        page += [path.read_text() for path in write_approach_tables(
            share_out / "tables", runs, grid.seeds, h, grid.demand)]
        marks = "" if own else "; black marks: the paper's Tables 4-6"
        bars = plot_bars(results, out / "plots" / f"bars-hv{h:g}.png",
                         f"{where}, HV share {h:g}, {over_seeds(grid.seeds)}{marks}",
                         paper=None if own else paper_metrics())
        plots.append(bars)
        page.append(f"![C, t_cross and F per method and flow](plots/{bars.name})\n")
        for path in trace_plots(grids[h], out, share_out):
            plots.append(path)
            page.append(f"![{path.stem}](plots/{path.name})\n")
    # training curves: of the runs just trained, or the logs shipped beside the policies
    runs = [Path(p).parent for by in (policies or {}).values() for p in by.values()] or \
        list(dict.fromkeys(p.parent for m in learned_methods() if m in grid.methods
                           and (p := shipped_policy(shipped_name(m))).is_file()
                           and (p.parent / "train.csv").is_file()))
    if runs:
        curves = plot_training(runs, out / "plots" / "training.png")
        plots.append(curves)
        page.append(f"## Training\n\n![training curves](plots/{curves.name})\n")
    atomic_write_text(out / "results.md", "\n".join(page))
    return Reproduction(rc, tables, plots, out / "results.md")


def scenario_words(grid: GridConfig) -> str:
    """The junction and the demand of a grid, in a few words for titles."""
    net = f"net {grid.net.name}" if grid.net else "the paper's junction"
    return f"{net}, demand {grid.demand.name}" if grid.demand else net


def without_shipped_policies(grid: GridConfig, log: Log) -> GridConfig:
    """A grid on a user's net leaves out the learned methods that would run a shipped policy:
    those know the default net's layout only."""
    if grid.net is None:
        return grid
    left = [m for m in grid.methods if m in learned_methods()
            and m not in grid.checkpoints]
    if left:
        log(f"left out on {grid.net}: {', '.join(left)} (the shipped policies know the default "
            "net only; --train trains them on yours, --checkpoint METHOD=PATH gives yours)")
    return dataclasses.replace(grid, methods=tuple(m for m in grid.methods if m not in left))


def trace_plots(grid: GridConfig, out: Path, share_out: Path) -> list[Path]:
    """One traced run per TRACED method at the grid's middle flow, seed 1, and its two
    figures, drawn from the run's saved trace, net and vehicle settings."""
    (h,) = grid.hv_shares
    flow = sorted(grid.flows)[len(grid.flows) // 2]
    figures = []
    for method in (m for m in TRACED if m in grid.methods):
        folder = share_out / "trace" / method
        run = override(grid.run, method=method, seed=1, duration=TRACE_WINDOW_S)
        scenario_cfg = override(grid.scenario, flow=flow, hv_share=h)
        spec = runner.RunSpec(method, flow, 1, run, scenario_cfg, folder,
                              grid.checkpoints.get(method), grid.settings, grid.net,
                              grid.demand)
        if not (runner.is_complete(spec) and (folder / "trace.csv").is_file()):
            evaluate(run, scenario_cfg, folder, checkpoint=spec.checkpoint,
                     settings=grid.settings, trace=Trace(run.warmup, run.end_time), force=True,
                     net_file=grid.net, demand_file=grid.demand)
        net = read_net(folder / "scenario" / "intersection.net.xml")
        vehicle_length = json.loads((folder / "config.json").read_text())["vehicles"]["length"]
        trace = read_trace(folder / "trace.csv")
        arrivals = f"demand {grid.demand.name}" if grid.demand else f"{flow:g} veh/lane/h"
        label = f"{method}, {arrivals}, HV share {h:g}, seed 1"
        stem = f"{method}-hv{h:g}-{'demand' if grid.demand else f'flow{flow:g}'}"
        figures.append(plot_time_space(trace, net, out / "plots" / f"time-space-{stem}.png",
                                       f"time-space diagram, one approach: {label}"))
        figures.append(plot_conflict_occupancy(
            trace, compute_conflict_points(net), vehicle_length,
            out / "plots" / f"conflicts-{stem}.png", f"conflict-point occupancy: {label}",
            net=net))
    return figures
