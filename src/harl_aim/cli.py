"""`harl-aim`: one entry point with subcommands. Bad input: one line on stderr, exit code 2."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from harl_aim.config import add_arguments, from_args
from harl_aim.errors import UsageError
from harl_aim.evaluate import RunConfig, evaluate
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
    add_arguments(ev, RunConfig, ["method", "duration", "warmup", "step_length", "seed",
                                  "window_start"])
    add_arguments(ev, ScenarioConfig, SCENARIO_FLAGS)
    ev.epilog = "methods: " + ", ".join(sorted(CONTROLLERS))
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
    summary = evaluate(run, cfg, ns.out, gui=ns.gui, net_file=ns.net)
    print(f"{run.method} at {cfg.flow:g} veh/lane/h, HV share {cfg.hv_share:g}, "
          f"{run.duration:g} s measured after {run.warmup:g} s warm-up, seed {run.seed} "
          f"({time.perf_counter() - started:.1f} s wall)")
    print(markdown_table([(run.method, summary)]))
    print(f"per-vehicle records: {ns.out / 'vehicles.csv'}\nmetrics: {ns.out / 'metrics.json'}")


def main(argv: list[str] | None = None) -> int:
    try:
        ns = _parser().parse_args(argv)
        if ns.command == "scenario":
            _cmd_scenario_build(ns)
        elif ns.command == "evaluate":
            _cmd_evaluate(ns)
    except UsageError as exc:
        print(f"harl-aim: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
