"""`harl-aim`: one entry point with subcommands. Bad input: one line on stderr, exit code 2."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

from harl_aim.config import add_arguments, from_args, override
from harl_aim.errors import UsageError
from harl_aim.evaluate import RunConfig, evaluate
from harl_aim.io import atomic_write_text
from harl_aim.rl.config import SACConfig, TrainConfig
from harl_aim.scenario import ScenarioConfig, build_scenario

REPRODUCED = ["fixed-time", "lqf", "fcfs-vtl", "fcfs-vtl-platoon", "sac", "harl", "reservation"]
"""The paper's six methods, in its tables' order, and our stronger reservation baseline."""
SCENARIO_FLAGS = ["flow", "hv_share", "turn_share", "approach_length", "exit_length",
                  "lane_width", "speed_limit"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not argparse's usage block
        raise UsageError(message)


def _parser() -> argparse.ArgumentParser:
    from harl_aim.control import CONTROLLERS

    p = _Parser(prog="harl-aim", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sc = sub.add_parser("scenario", help="scenario files")
    sc_sub = sc.add_subparsers(dest="action", required=True, parser_class=_Parser)
    build = sc_sub.add_parser("build", help="write net, routes and a sumocfg sumo-gui can open")
    build.add_argument("--out", type=Path, required=True, help="folder to write into")
    build.add_argument("--net", type=Path, help="your own single-intersection SUMO net")
    add_arguments(build, ScenarioConfig, SCENARIO_FLAGS)
    add_arguments(build, RunConfig, ["duration", "warmup", "step_length", "seed"])

    ev = sub.add_parser("evaluate", help="run one method on the scenario and print its metrics")
    ev.add_argument("--out", type=Path, required=True, help="folder for results")
    ev.add_argument("--net", type=Path, help="your own single-intersection SUMO net")
    ev.add_argument("--gui", action="store_true", help="watch the run in sumo-gui (TraCI)")
    ev.add_argument("--checkpoint", help="policy of a learned method (harl, sac): a best.pt, "
                    "policy.pt or checkpoints/last.pt of `harl-aim train` (default: shipped)")
    add_arguments(ev, RunConfig, ["method", "duration", "warmup", "step_length", "seed",
                                  "window_start"])
    add_arguments(ev, ScenarioConfig, SCENARIO_FLAGS)
    ev.epilog = "methods: " + ", ".join(sorted(CONTROLLERS))

    cp = sub.add_parser("compare", help="every method x flow x seed on Ray, one table per flow")
    cp.add_argument("--methods", required=True, help="comma-separated method names")
    cp.add_argument("--flows", default="450,900,1200", help="comma-separated flows [veh/lane/h]")
    cp.add_argument("--seeds", type=int, default=3, help="seeds 1..N per method and flow")
    cp.add_argument("--out", type=Path, required=True, help="folder for runs and tables")
    cp.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="CPUs of the local Ray cluster (default: all)")
    cp.add_argument("--address", help="host:port of an existing Ray cluster to join")
    cp.add_argument("--no-progress", action="store_true", help="no progress bar")
    cp.add_argument("--checkpoint", action="append", default=[], metavar="METHOD=PATH",
                    help="policy of a learned method instead of the shipped one (repeatable)")
    add_arguments(cp, RunConfig, ["duration", "warmup", "step_length"])
    add_arguments(cp, ScenarioConfig, [f for f in SCENARIO_FLAGS if f != "flow"])
    cp.epilog = "methods: " + ", ".join(sorted(CONTROLLERS))

    tr = sub.add_parser("train", help="train a learned method (harl or sac) on SUMO episodes")
    tr.add_argument("--out", type=Path, required=True, help="folder for checkpoints and logs")
    tr.add_argument("--resume", action="store_true",
                    help="continue from OUT/checkpoints/last.pt (same flags, more --epochs ok)")
    tr.add_argument("--no-progress", action="store_true", help="one line per epoch, no bar")
    add_arguments(tr, TrainConfig, [f.name for f in dataclasses.fields(TrainConfig)])
    add_arguments(tr, SACConfig, [f.name for f in dataclasses.fields(SACConfig)])
    add_arguments(tr, ScenarioConfig, SCENARIO_FLAGS)

    rp = sub.add_parser("reproduce", help="the paper's Tables 4-6 and figures: every method x "
                        "flow x seed on Ray, ours beside the paper's")
    rp.add_argument("--out", type=Path, required=True, help="folder for runs, tables and plots")
    mode = rp.add_mutually_exclusive_group()
    mode.add_argument("--pretrained", action="store_true",
                      help="evaluate the shipped harl and sac policies (the default)")
    mode.add_argument("--train", action="store_true", help="train harl and sac first "
                      "(OUT/train/METHOD, resumable), then evaluate those policies")
    rp.add_argument("--flows", default="450,900,1200", help="comma-separated flows [veh/lane/h]")
    rp.add_argument("--seeds", type=int, default=3, help="seeds 1..N per method and flow")
    rp.add_argument("--hv-shares", default="0.8,0.2", help="HV shares to run: the paper's "
                    "literal 0.8 and the other reading, a CAV share of 0.8")
    rp.add_argument("--train-flow", type=float, default=900.0,
                    help="flow the policies are trained at with --train [veh/lane/h]")
    rp.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="CPUs of the local Ray cluster (default: all)")
    rp.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_arguments(rp, RunConfig, ["duration", "warmup", "step_length"])
    add_arguments(rp, TrainConfig, ["epochs", "episode_length"])

    sw = sub.add_parser("sweep", help="methods against the share of HVs at one flow, and a plot")
    sw.add_argument("--out", type=Path, required=True, help="folder for runs, tables and plot")
    sw.add_argument("--hv-share", dest="hv_shares", default="0,0.2,0.5,0.8,1",
                    help="comma-separated HV shares")
    sw.add_argument("--flow", type=float, default=900.0, help="[veh/lane/h]")
    sw.add_argument("--methods", default=",".join(REPRODUCED), help="comma-separated methods")
    sw.add_argument("--seeds", type=int, default=3, help="seeds 1..N per method and share")
    sw.add_argument("--checkpoint", action="append", default=[], metavar="METHOD=PATH",
                    help="policy of a learned method instead of the shipped one (repeatable)")
    sw.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="CPUs of the local Ray cluster (default: all)")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_arguments(sw, RunConfig, ["duration", "warmup", "step_length"])

    pt = sub.add_parser("plot-training", help="training curves of `harl-aim train` folders")
    pt.add_argument("runs", type=Path, nargs="+", help="folders written by `harl-aim train`")
    pt.add_argument("--out", type=Path, required=True, help="image file (.png, .pdf, .svg)")
    return p


def _cmd_scenario_build(ns: argparse.Namespace) -> None:
    run = from_args(RunConfig, ns)
    cfg = from_args(ScenarioConfig, ns)
    sc = build_scenario(cfg, ns.out, end_time=run.end_time, seed=run.seed,
                        step_length=run.step_length, net_file=ns.net)
    print(f"net:       {sc.net.path}\nroutes:    {sc.folder / 'routes.rou.xml'} "
          f"({len(sc.demand)} vehicles)\nsumocfg:   {sc.sumocfg}  (sumo-gui -c {sc.sumocfg})\n"
          f"signalized: {sc.sumocfg_signalized}\nmovements: {len(sc.net.movements)}, "
          f"conflict points: {sc.conflicts.count}")


def _cmd_evaluate(ns: argparse.Namespace) -> None:
    from harl_aim.report.table import markdown_table

    run = from_args(RunConfig, ns)
    cfg = from_args(ScenarioConfig, ns)
    started = time.perf_counter()
    summary = evaluate(run, cfg, ns.out, gui=ns.gui, net_file=ns.net, checkpoint=ns.checkpoint)
    print(f"{run.method} at {cfg.flow:g} veh/lane/h, HV share {cfg.hv_share:g}, "
          f"{run.duration:g} s measured after {run.warmup:g} s warm-up, seed {run.seed} "
          f"({time.perf_counter() - started:.1f} s wall)")
    print(markdown_table([(run.method, summary)]))
    print(f"per-vehicle records: {ns.out / 'vehicles.csv'}\nmetrics: {ns.out / 'metrics.json'}")


def _list(text: str, kind: type, flag: str) -> list:
    items = [x.strip() for x in text.split(",") if x.strip()]
    if not items:
        raise UsageError(f"{flag} needs at least one value (got {text!r})")
    try:
        return [kind(x) for x in items]
    except ValueError:
        raise UsageError(f"{flag} must be a comma-separated list of {kind.__name__} "
                         f"(got {text!r})") from None


def _checkpoints(items: list[str], methods: list[str]) -> dict[str, str]:
    """--checkpoint METHOD=PATH items; each policy is loaded now, so a bad one fails at once."""
    from harl_aim.control import check_method, make_controller

    checkpoints = {}
    for item in items:
        method, sep, path = item.partition("=")
        if not sep or not path or method not in methods:
            raise UsageError(f"--checkpoint must be METHOD=PATH with METHOD one of --methods "
                             f"(got {item!r})")
        checkpoints[method] = path
    for m in methods:
        check_method(m)
        make_controller(m, checkpoints.get(m))  # a missing or unreadable policy fails now
    return checkpoints


def _check_grid_flags(ns: argparse.Namespace) -> list[float]:
    from harl_aim import compare

    flows = _list(ns.flows, float, "--flows")
    if ns.seeds < 1:
        raise UsageError(f"--seeds must be >= 1 (got {ns.seeds})")
    if ns.workers < 1:
        raise UsageError(f"--workers must be >= 1 (got {ns.workers})")
    if getattr(ns, "address", None):
        compare.check_address(ns.address)
    return flows


def _specs(methods: list[str], flows: list[float], seeds: int, base_run: RunConfig,
           base_scenario: ScenarioConfig, out: Path, checkpoints: dict[str, str]) -> list:
    from harl_aim import compare

    specs = []
    for flow in flows:
        try:
            scenario = override(base_scenario, flow=flow)  # range-checked like --flow
        except UsageError as exc:
            raise UsageError(str(exc).replace("--flow ", "--flows: each flow ", 1)) from None
        for method in methods:
            for seed in range(1, seeds + 1):
                specs.append(compare.RunSpec(
                    method, flow, seed, override(base_run, method=method, seed=seed), scenario,
                    compare.run_folder(out, method, flow, seed), checkpoints.get(method)))
    return specs


def _run_specs(specs: list, outs: list[Path], ns: argparse.Namespace) -> int | None:
    """Run the incomplete specs on Ray; 130 when interrupted, 1 when a run failed, else None."""
    from harl_aim import compare

    for out in outs:
        compare.remove_scratch(out)
    todo = [s for s in specs if not compare.is_complete(s)]
    address = getattr(ns, "address", None)
    print(f"{len(specs)} runs: {len(specs) - len(todo)} already complete, {len(todo)} to run "
          f"on {'Ray at ' + address if address else f'{ns.workers} local worker(s)'}",
          flush=True)
    started = time.perf_counter()
    try:
        results = compare.run_all(todo, ns.workers, address, progress=not ns.no_progress) \
            if todo else []
    except KeyboardInterrupt:
        for out in outs:
            compare.remove_scratch(out)
        done = sum(compare.is_complete(s) for s in specs)
        print(f"harl-aim: interrupted; {done} of {len(specs)} runs are complete, "
              "the same command continues", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(130)  # no exit handlers: Ray's would wait on the cluster the signal is ending
    failed = [r for r in results if not r["ok"]]
    for r in failed:
        print(f"failed: {r['label']} (see {r['log']})", file=sys.stderr)
    print(f"{len(results)} runs in {time.perf_counter() - started:.0f} s wall", flush=True)
    return 1 if failed else None


def _cmd_compare(ns: argparse.Namespace) -> int:
    from harl_aim import compare
    from harl_aim.report.compare_tables import collect, write_tables

    methods = _list(ns.methods, str, "--methods")
    checkpoints = _checkpoints(ns.checkpoint, methods)
    flows = _check_grid_flags(ns)
    specs = _specs(methods, flows, ns.seeds, from_args(RunConfig, ns),
                   from_args(ScenarioConfig, ns), ns.out, checkpoints)
    rc = _run_specs(specs, [ns.out], ns)
    if rc == 130:
        return rc
    complete = [(s.method, s.flow, s.seed, s.folder) for s in specs if compare.is_complete(s)]
    tables = write_tables(ns.out / "tables", collect(complete), ns.seeds)
    for path in tables:
        print("\n" + path.read_text(), end="")
    print(f"\ntables (md, csv, tex) in {ns.out / 'tables'}; per-run logs in {ns.out / 'runs'}")
    return rc or 0


def _shares(text: str, flag: str) -> list[float]:
    shares = _list(text, float, flag)
    for h in shares:
        if not 0.0 <= h <= 1.0:
            raise UsageError(f"{flag}: each share must be in [0, 1] (got {h:g})")
    return shares


def _cmd_reproduce(ns: argparse.Namespace) -> int:
    from harl_aim import compare
    from harl_aim.control import learned_methods
    from harl_aim.control.learned import shipped_policy
    from harl_aim.report.compare_tables import collect, write_tables
    from harl_aim.report.paper import write_paper_tables
    from harl_aim.report.plots import plot_bars, plot_training
    from harl_aim.rl.hierarchical import train, trained_policy

    flows = _check_grid_flags(ns)
    shares = _shares(ns.hv_shares, "--hv-shares")
    base_run = from_args(RunConfig, ns)
    cfg = from_args(TrainConfig, ns)
    if not ns.train:  # the shipped policies must be there before anything runs
        _checkpoints([], REPRODUCED)
    train_runs: dict[float, dict[str, Path]] = {}
    if ns.train:
        for h in shares:
            for method in learned_methods():
                folder = ns.out / "train" / f"{method}-hv{h:g}"
                print(f"training {method} at {ns.train_flow:g} veh/lane/h, HV share {h:g} "
                      f"-> {folder}", flush=True)
                train(override(cfg, method=method),
                      ScenarioConfig(flow=ns.train_flow, hv_share=h), SACConfig(), folder,
                      resume=(folder / "checkpoints" / "last.pt").exists(),
                      progress=not ns.no_progress)
                train_runs.setdefault(h, {})[method] = folder
    specs, outs = [], []
    checkpoints_of: dict[float, dict[str, str]] = {}
    for h in shares:
        checkpoints_of[h] = checkpoints = {m: str(trained_policy(folder))
                                           for m, folder in train_runs.get(h, {}).items()}
        _checkpoints([f"{m}={p}" for m, p in checkpoints.items()], REPRODUCED)
        outs.append(ns.out / f"hv{h:g}")
        specs += _specs(REPRODUCED, flows, ns.seeds, base_run, ScenarioConfig(hv_share=h),
                        outs[-1], checkpoints)
    rc = _run_specs(specs, outs, ns)
    if rc == 130:
        return rc
    pages = ["# Reproduction of the paper's Tables 4-6", "",
             f"`harl-aim reproduce {'--train' if ns.train else '--pretrained'}`: "
             f"{len(REPRODUCED)} methods x {len(flows)} flows x {ns.seeds} seeds, "
             f"{base_run.duration:g} s measured after {base_run.warmup:g} s warm-up, for each "
             f"HV share in {', '.join(f'{h:g}' for h in shares)}.", ""]
    for h, out in zip(shares, outs):
        mine = [s for s in specs if s.scenario.hv_share == h and compare.is_complete(s)]
        results = collect([(s.method, s.flow, s.seed, s.folder) for s in mine])
        write_tables(out / "tables", results, ns.seeds)
        pages.append(f"## HV share {h:g}\n")
        for path in write_paper_tables(out / "tables", results, ns.seeds, h):
            pages.append(path.read_text())
            print("\n" + path.read_text(), end="")
        bars = plot_bars(results, ns.out / "plots" / f"bars-hv{h:g}.png",
                         f"HV share {h:g}: mean and 95 % CI over {ns.seeds} seeds")
        pages.append(f"![C, t_cross and F per method and flow](plots/{bars.name})\n")
        for path in _trace_plots(ns.out, base_run, h, flows, checkpoints_of.get(h, {})):
            pages.append(f"![{path.stem}](plots/{path.name})\n")
    # training curves: of the runs just trained, or the logs shipped beside the policies
    runs = [p for by in train_runs.values() for p in by.values()] or \
        [p.parent for m in learned_methods() if (p := shipped_policy(m)).is_file()
         and (p.parent / "train.csv").is_file()]
    if runs:
        curves = plot_training(runs, ns.out / "plots" / "training.png")
        pages.append(f"## Training\n\n![training curves](plots/{curves.name})\n")
    atomic_write_text(ns.out / "results.md", "\n".join(pages))
    print(f"\ntables (md, csv, tex): {', '.join(str(o / 'tables') for o in outs)}\nplots:")
    for plot in sorted((ns.out / "plots").glob("*.png")):
        print(f"  {plot}")
    print(f"all in one page: {ns.out / 'results.md'}")
    return rc or 0


TRACED = ("harl", "reservation")
"""Methods whose trajectories `reproduce` draws: HARL and the strongest classical baseline."""
TRACE_WINDOW = 120.0
"""Traced simulated time after the warm-up [s]."""


def _trace_plots(out: Path, base_run: RunConfig, hv_share: float, flows: list[float],
                 checkpoints: dict[str, str]) -> list[Path]:
    """One traced run per TRACED method at the middle flow, seed 1, and its two figures."""
    from harl_aim import compare
    from harl_aim.metrics.trace import Trace, read_trace
    from harl_aim.report.plots import plot_conflict_occupancy, plot_time_space
    from harl_aim.scenario import build_scenario

    flow = sorted(flows)[len(flows) // 2]
    figures = []
    for method in TRACED:
        folder = out / f"hv{hv_share:g}" / "trace" / method
        run = override(base_run, method=method, seed=1, duration=TRACE_WINDOW)
        scenario_cfg = ScenarioConfig(flow=flow, hv_share=hv_share)
        spec = compare.RunSpec(method, flow, 1, run, scenario_cfg, folder, checkpoints.get(method))
        if not (compare.is_complete(spec) and (folder / "trace.csv").is_file()):
            evaluate(run, scenario_cfg, folder, checkpoint=checkpoints.get(method),
                     trace=Trace(run.warmup, run.end_time))
        scenario = build_scenario(scenario_cfg, folder / "scenario", end_time=run.end_time,
                                  seed=1, step_length=run.step_length)
        trace = read_trace(folder / "trace.csv")
        label = f"{method}, {flow:g} veh/lane/h, HV share {hv_share:g}, seed 1"
        stem = f"{method}-hv{hv_share:g}-flow{flow:g}"
        figures.append(plot_time_space(trace, scenario.net,
                                       out / "plots" / f"time-space-{stem}.png",
                                       f"time-space diagram, one approach: {label}"))
        figures.append(plot_conflict_occupancy(
            trace, scenario.conflicts, scenario.vehicles.length,
            out / "plots" / f"conflicts-{stem}.png", f"conflict-point occupancy: {label}"))
    return figures


def _cmd_sweep(ns: argparse.Namespace) -> int:
    from harl_aim import compare
    from harl_aim.report.compare_tables import collect, write_tables
    from harl_aim.report.plots import plot_sweep

    methods = _list(ns.methods, str, "--methods")
    ns.flows = f"{ns.flow:g}"
    _check_grid_flags(ns)
    shares = _shares(ns.hv_shares, "--hv-share")
    checkpoints = _checkpoints(ns.checkpoint, methods)
    base_run = from_args(RunConfig, ns)
    specs, outs = [], []
    for h in shares:
        outs.append(ns.out / f"hv{h:g}")
        specs += _specs(methods, [ns.flow], ns.seeds, base_run, ScenarioConfig(hv_share=h),
                        outs[-1], checkpoints)
    rc = _run_specs(specs, outs, ns)
    if rc == 130:
        return rc
    by_share = {}
    for h in shares:
        done = [(s.method, s.flow, s.seed, s.folder) for s in specs
                if s.scenario.hv_share == h and compare.is_complete(s)]
        results = collect(done)
        # tables of the sweep's own runs, apart from those a reproduction keeps in out/tables
        (table,) = write_tables(ns.out / "sweep" / f"hv{h:g}", results, ns.seeds)
        by_share[h] = results.get(ns.flow, {})
        print(f"\nHV share {h:g}:\n{table.read_text()}", end="")
    plot = plot_sweep(by_share, ns.flow, ns.out / f"sweep-flow{ns.flow:g}.png")
    print(f"\nplot: {plot}")
    return rc or 0


def _cmd_train(ns: argparse.Namespace) -> None:
    from harl_aim.rl.hierarchical import train

    cfg = from_args(TrainConfig, ns)
    started = time.perf_counter()
    trainer = train(cfg, from_args(ScenarioConfig, ns), from_args(SACConfig, ns), ns.out,
                    resume=ns.resume, progress=not ns.no_progress)
    best = trainer.best or {}
    print(f"{cfg.method}: {trainer.epoch} epochs ({trainer.decisions * 0.5:.0f} s simulated "
          f"in all) in {time.perf_counter() - started:.0f} s wall this call")
    if best:
        print(f"best epoch {best['epoch']}: C={best['sim/collisions_per_h']:.1f}/h "
              f"t_cross={best['sim/t_cross_s']:.2f} s -> {ns.out / 'best.pt'}")
    print(f"last policy: {ns.out / 'policy.pt'}; log: {ns.out / 'train.csv'}; "
          f"TensorBoard: {ns.out / 'tb'}")


def main(argv: list[str] | None = None) -> int:
    try:
        ns = _parser().parse_args(argv)
        if ns.command == "scenario":
            _cmd_scenario_build(ns)
        elif ns.command == "evaluate":
            _cmd_evaluate(ns)
        elif ns.command == "compare":
            return _cmd_compare(ns)
        elif ns.command == "train":
            _cmd_train(ns)
        elif ns.command == "reproduce":
            return _cmd_reproduce(ns)
        elif ns.command == "sweep":
            return _cmd_sweep(ns)
        elif ns.command == "plot-training":
            from harl_aim.report.plots import plot_training

            print(f"training curves: {plot_training(ns.runs, ns.out)}")
    except UsageError as exc:
        print(f"harl-aim: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
