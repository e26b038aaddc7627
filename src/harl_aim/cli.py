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
from harl_aim.rl.hierarchical import TrainConfig
from harl_aim.rl.sac import SACConfig
from harl_aim.scenario import ScenarioConfig, build_scenario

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


def _cmd_compare(ns: argparse.Namespace) -> int:
    from harl_aim import compare
    from harl_aim.control import check_method, make_controller
    from harl_aim.report.compare_tables import collect, write_tables

    methods = _list(ns.methods, str, "--methods")
    checkpoints = {}
    for item in ns.checkpoint:
        method, sep, path = item.partition("=")
        if not sep or not path or method not in methods:
            raise UsageError(f"--checkpoint must be METHOD=PATH with METHOD one of --methods "
                             f"(got {item!r})")
        checkpoints[method] = path
    for m in methods:
        check_method(m)
        make_controller(m, checkpoints.get(m))  # a missing or unreadable policy fails now
    flows = _list(ns.flows, float, "--flows")
    if ns.seeds < 1:
        raise UsageError(f"--seeds must be >= 1 (got {ns.seeds})")
    if ns.workers < 1:
        raise UsageError(f"--workers must be >= 1 (got {ns.workers})")
    if ns.address:
        compare.check_address(ns.address)
    base_run = from_args(RunConfig, ns)
    base_scenario = from_args(ScenarioConfig, ns)
    specs = []
    for flow in flows:
        try:
            scenario = override(base_scenario, flow=flow)  # range-checked like --flow
        except UsageError as exc:
            raise UsageError(str(exc).replace("--flow ", "--flows: each flow ", 1)) from None
        for method in methods:
            for seed in range(1, ns.seeds + 1):
                specs.append(compare.RunSpec(
                    method, flow, seed, override(base_run, method=method, seed=seed), scenario,
                    compare.run_folder(ns.out, method, flow, seed), checkpoints.get(method)))
    compare.remove_scratch(ns.out)
    todo = [s for s in specs if not compare.is_complete(s)]
    print(f"{len(specs)} runs: {len(specs) - len(todo)} already complete, {len(todo)} to run "
          f"on {'Ray at ' + ns.address if ns.address else f'{ns.workers} local worker(s)'}",
          flush=True)
    started = time.perf_counter()
    try:
        results = compare.run_all(todo, ns.workers, ns.address, progress=not ns.no_progress) \
            if todo else []
    except KeyboardInterrupt:
        compare.remove_scratch(ns.out)
        done = sum(compare.is_complete(s) for s in specs)
        print(f"harl-aim: interrupted; {done} of {len(specs)} runs are complete, "
              "the same command continues", file=sys.stderr)
        return 130
    failed = [r for r in results if not r["ok"]]
    for r in failed:
        print(f"failed: {r['label']} (see {r['log']})", file=sys.stderr)
    complete = [(s.method, s.flow, s.seed, s.folder) for s in specs if compare.is_complete(s)]
    tables = write_tables(ns.out / "tables", collect(complete), ns.seeds)
    for path in tables:
        print("\n" + path.read_text(), end="")
    print(f"\n{len(results)} runs in {time.perf_counter() - started:.0f} s wall; tables (md, csv, "
          f"tex) in {ns.out / 'tables'}; per-run logs in {ns.out / 'runs'}")
    return 1 if failed else 0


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
        elif ns.command == "plot-training":
            from harl_aim.report.plots import plot_training

            print(f"training curves: {plot_training(ns.runs, ns.out)}")
    except UsageError as exc:
        print(f"harl-aim: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
