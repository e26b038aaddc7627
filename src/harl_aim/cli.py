"""`harl-aim`: one entry point with subcommands (bad input: one line on stderr, exit code 2).

The CLI parses flags and prints; the runs, grids and protocols are in `evaluate`,
`experiments` and `rl.trainer`. Ctrl-C during a grid: one line, exit code 130."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from harl_aim.config import add_arguments, flag_name, flag_spec, from_args, parse_settings
from harl_aim.errors import UsageError
from harl_aim.evaluate import RunConfig, evaluate
from harl_aim.rl.config import SACConfig, TrainConfig
from harl_aim.scenario import FLOW_LEVELS, ScenarioConfig, build_scenario

SCENARIO_FLAGS = ["flow", "hv_share", "turn_share", "approach_length", "exit_length",
                  "lane_width", "speed_limit"]
SWEEP_FLOW = 900.0
"""The flow of `sweep` without --flow (or --demand) [veh/lane/h]: the paper's medium one."""
DEFAULT_FLOWS = ",".join(f"{flow:g}" for flow in FLOW_LEVELS.values())
"""The paper's three demand levels [veh/lane/h]."""
TRAIN_FLOW = 900.0
"""The flow `reproduce --train` trains at by default [veh/lane/h]: the paper's medium one."""


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        # no prefixes: `--seed 77` must not be taken as `--seeds 77`
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # one line, not argparse's usage block
        raise UsageError(message)


OUT_RANGE = "a new or existing folder"
NET_RANGE = "a .net.xml file with one intersection"
PLUGIN_HELP = ("methods: {}; or a controller of your own as package.module:Class (imported "
               "from the current folder or the installed packages), or offered by a package "
               "under the entry-point group harl_aim.controllers")
NET_GEOMETRY = ("approach_length", "exit_length", "lane_width", "speed_limit")
"""Scenario flags that shape the generated junction: a user's net has its own."""


def _given_flags(ns: argparse.Namespace, names: tuple[str, ...]) -> str:
    """The flags among `names` that were given on the command line, as the user typed them."""
    return ", ".join(flag_name(name) for name in names
                     if getattr(ns, name, None) not in (None, ""))


def _check_net_flags(ns: argparse.Namespace) -> None:
    if flags := _given_flags(ns, NET_GEOMETRY):
        raise UsageError(f"{flags} shape(s) the generated junction and do(es) not apply with "
                         "--net, whose file gives its own geometry; with --net use --flow, "
                         "--hv-share and --turn-share")


def check_out(out: Path) -> None:
    """Refuse, before any work, an `--out` that is a file or a place that cannot be written;
    the check leaves nothing behind."""
    out = Path(out)
    if ":" in str(out.resolve()):  # SUMO reads host:port into a path with a colon
        raise UsageError(f"--out {out}: SUMO cannot write under a path with ':' in it; "
                         "choose another folder")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file; give a folder (new or existing)")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UsageError(f"--out {out}: {parent} is a file, not a folder")
    try:  # a real probe: permissions alone do not tell (root, read-only mounts, /proc)
        os.rmdir(tempfile.mkdtemp(prefix=".harl-aim-probe-", dir=parent))
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write in {parent} "
                         f"({exc.strerror or exc})") from None


def _add_demand(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--demand", type=Path, help="your own flows per turn instead of "
                        "--flow on every lane: a CSV with columns from,to,flow [veh/h] and "
                        "optionally hv_share, or a SUMO route file (.xml) whose flows keep "
                        "their own timing (docs/metrics.md, 'Demand files') "
                        + flag_spec("", "a .csv or .rou.xml file", "Poisson arrivals at --flow"))


def _check_demand_flags(ns: argparse.Namespace) -> None:
    if flags := _given_flags(ns, ("flow", "flows", "turn_share", "mix_flows", "train_flow")):
        raise UsageError(f"{flags} and --demand both set the arrivals; the demand file gives "
                         "each turn's flow (use --hv-share for the rows without hv_share)")


def _add_set(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", dest="set", action="append", default=[],
                        metavar="PREFIX.KEY=VALUE",
                        help="a controller setting (repeatable): aim.* for fcfs-vtl, "
                        "fcfs-vtl-platoon and reservation, fixed_time.*, lqf.*, shield.*; e.g. "
                        "--set aim.margin=0.4 (docs/design.md, 'Controller settings') "
                        + flag_spec("", "a setting of the method and its range", None))


def _add_grid_flags(parser: argparse.ArgumentParser, *, methods: str | None, flows: bool,
                    shares: str | None, net: bool = True) -> None:
    """The flags of a grid of runs, shared by compare, reproduce and sweep."""
    if net:
        parser.add_argument("--net", type=Path, help="your own single-intersection SUMO net "
                            "for every run " + flag_spec("", NET_RANGE, "the generated junction"))
    if methods is not None:
        parser.add_argument("--methods", required=not methods, default=methods or None,
                            help="comma-separated method names "
                            + flag_spec("", "the methods listed below", methods or None))
    if flows:  # default None, so that --demand can tell whether --flows was given
        parser.add_argument("--flows", help="comma-separated flows "
                            + flag_spec("veh/lane/h", "each in (0, 3600]", DEFAULT_FLOWS))
    if shares is not None:
        parser.add_argument("--hv-shares", "--hv-share", dest="hv_shares", default=shares,
                            help="comma-separated HV shares "
                            + flag_spec("", "each in [0, 1]", shares))
    parser.add_argument("--seeds", type=int, default=3,
                        help="seeds 1..N per method and flow " + flag_spec("", ">= 1", 3))
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="CPUs of the local Ray cluster "
                        + flag_spec("", ">= 1", f"all, {os.cpu_count() or 1} here"))
    parser.add_argument("--address", help="an existing Ray cluster to join "
                        + flag_spec("", "host:port of a Ray head", "a local cluster"))
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bars " + flag_spec("", "on/off", "off"))
    parser.add_argument("--checkpoint", action="append", default=[], metavar="METHOD=PATH",
                        help="policy of a learned method instead of the shipped one "
                        "(repeatable) " + flag_spec("", "METHOD=PATH of a policy file", "shipped"))
    add_arguments(parser, RunConfig, ["duration", "warmup", "step_length", "deadlock_after"])
    _add_set(parser)


def _parser() -> argparse.ArgumentParser:
    from harl_aim.control import known_methods
    from harl_aim.experiments.reproduce import REPRODUCED

    p = _Parser(prog="harl-aim", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sc = sub.add_parser("scenario", help="scenario files")
    sc_sub = sc.add_subparsers(dest="action", required=True, parser_class=_Parser)
    build = sc_sub.add_parser("build", help="write net, routes and a sumocfg sumo-gui can open")
    build.add_argument("--out", type=Path, required=True,
                       help="folder to write into " + flag_spec("", "a new or empty folder",
                                                                None))
    build.add_argument("--force", action="store_true", help="replace what --out holds "
                       + flag_spec("", "on/off", "off"))
    build.add_argument("--net", type=Path, help="your own single-intersection SUMO net "
                       + flag_spec("", NET_RANGE, "the generated junction"))
    _add_demand(build)
    add_arguments(build, ScenarioConfig, SCENARIO_FLAGS)
    add_arguments(build, RunConfig, ["duration", "warmup", "step_length", "seed"])

    ev = sub.add_parser("evaluate", help="run one method on the scenario and print its metrics")
    ev.add_argument("--out", type=Path, required=True,
                    help="folder for results; one that holds the complete results of the same "
                    "settings is kept " + flag_spec("", OUT_RANGE, None))
    ev.add_argument("--force", action="store_true", help="replace what --out holds, other "
                    "results or the same " + flag_spec("", "on/off", "off"))
    ev.add_argument("--net", type=Path, help="your own single-intersection SUMO net "
                    + flag_spec("", NET_RANGE, "the generated junction"))
    _add_demand(ev)
    ev.add_argument("--gui", action="store_true", help="watch the run in sumo-gui (TraCI) "
                    + flag_spec("", "on/off (needs a display)", "off"))
    ev.add_argument("--checkpoint", "--policy", dest="checkpoint",
                    help="policy of a learned method (harl, sac, harl-shield), or for rllib the "
                    "folder RLlib's algo.save() wrote "
                    + flag_spec("", "a best.pt, policy.pt or checkpoints/last.pt of "
                                "`harl-aim train`, or an RLlib checkpoint folder",
                                "the shipped policy"))
    add_arguments(ev, RunConfig, ["method", "duration", "warmup", "step_length", "seed",
                                  "window_start", "deadlock_after"])
    add_arguments(ev, ScenarioConfig, SCENARIO_FLAGS)
    _add_set(ev)
    ev.epilog = PLUGIN_HELP.format(", ".join(known_methods()))

    cp = sub.add_parser("compare", help="every method x flow x seed on Ray, one table per flow")
    cp.add_argument("--out", type=Path, required=True,
                    help="folder for runs and tables " + flag_spec("", OUT_RANGE, None))
    _add_grid_flags(cp, methods="", flows=True, shares=None)
    _add_demand(cp)
    add_arguments(cp, ScenarioConfig, [f for f in SCENARIO_FLAGS if f != "flow"])
    cp.epilog = PLUGIN_HELP.format(", ".join(known_methods()))

    tr = sub.add_parser("train", help="train a learned method (harl or sac) on SUMO episodes")
    tr.add_argument("--out", type=Path, required=True,
                    help="folder for checkpoints and logs " + flag_spec("", OUT_RANGE, None))
    tr.add_argument("--resume", action="store_true",
                    help="continue from OUT/checkpoints/last.pt (same flags, more --epochs ok) "
                    + flag_spec("", "on/off", "off"))
    tr.add_argument("--no-progress", action="store_true",
                    help="one line per epoch, no bar " + flag_spec("", "on/off", "off"))
    tr.add_argument("--workers", type=int, default=0,
                    help="simulation workers on Ray, each on a CPU of its own, while this "
                    "process learns; 0: the episodes run in this process, deterministic "
                    + flag_spec("", "[0, 256]", 0))
    tr.add_argument("--address", help="an existing Ray cluster for the workers "
                    + flag_spec("", "host:port of a Ray head", "a local cluster"))
    tr.add_argument("--net", type=Path, help="your own single-intersection SUMO net to train "
                    "on (its policy then runs on that net only) "
                    + flag_spec("", NET_RANGE, "the generated junction"))
    _add_demand(tr)
    tr.add_argument("--device", default="cpu",
                    help="where the networks learn (a GPU needs a CUDA build of torch) "
                    + flag_spec("", "cpu, cuda, cuda:N", "cpu"))
    add_arguments(tr, TrainConfig, [f.name for f in dataclasses.fields(TrainConfig)])
    add_arguments(tr, SACConfig, [f.name for f in dataclasses.fields(SACConfig)])
    add_arguments(tr, ScenarioConfig, SCENARIO_FLAGS)

    rp = sub.add_parser("reproduce", help="the paper's Tables 4-6 and figures: every method x "
                        "flow x seed on Ray, ours beside the paper's")
    rp.add_argument("--out", type=Path, required=True,
                    help="folder for runs, tables and plots " + flag_spec("", OUT_RANGE, None))
    mode = rp.add_mutually_exclusive_group()
    mode.add_argument("--pretrained", action="store_true",
                      help="evaluate the shipped harl and sac policies "
                      + flag_spec("", "on/off", "on unless --train"))
    mode.add_argument("--train", action="store_true", help="train harl and sac first "
                      "(OUT/train/METHOD, resumable), then evaluate those policies "
                      + flag_spec("", "on/off", "off"))
    _add_grid_flags(rp, methods=None, flows=True, shares="0.8,0.2")
    _add_demand(rp)
    rp.add_argument("--train-flow", type=float,
                    help="flow the policies are trained at with --train "
                    + flag_spec("veh/lane/h", "(0, 3600]", f"{TRAIN_FLOW:g}"))
    add_arguments(rp, TrainConfig, ["epochs", "episode_length"])
    rp.epilog = "methods: " + ", ".join(REPRODUCED) + "; HV share 0.8 is the paper's literal " \
        "reading, 0.2 the other (a CAV share of 0.8)"

    sw = sub.add_parser("sweep", help="methods against the share of HVs at one flow, and a plot")
    sw.add_argument("--out", type=Path, required=True,
                    help="folder for runs, tables and plot " + flag_spec("", OUT_RANGE, None))
    sw.add_argument("--flow", type=float, help="arrival rate on each incoming lane "
                    + flag_spec("veh/lane/h", "(0, 3600]", f"{SWEEP_FLOW:g}"))
    _add_grid_flags(sw, methods=",".join(REPRODUCED), flows=False, shares="0,0.2,0.5,0.8,1")
    _add_demand(sw)

    co = sub.add_parser("collisions", help="what collided in runs of evaluate or compare: "
                        "counts by pair type, movement pair, conflict point, place")
    co.add_argument("runs", type=Path, nargs="+",
                    help="run folders (with collisions.csv), e.g. OUT/runs/METHOD/flowF/seedS")

    pt = sub.add_parser("plot-training", help="training curves of `harl-aim train` folders")
    pt.add_argument("runs", type=Path, nargs="+", help="folders written by `harl-aim train`")
    pt.add_argument("--out", type=Path, required=True,
                    help="image file " + flag_spec("", "a .png, .pdf or .svg path", None))
    return p


def _list(text: str, kind: type, flag: str) -> tuple:
    items = [x.strip() for x in text.split(",") if x.strip()]
    if not items:
        raise UsageError(f"{flag} needs at least one value (got {text!r})")
    try:
        return tuple(kind(x) for x in items)
    except ValueError:
        raise UsageError(f"{flag} must be a comma-separated list of {kind.__name__} "
                         f"(got {text!r})") from None


def _checkpoints(items: list[str]) -> dict[str, str]:
    checkpoints = {}
    for item in items:
        method, sep, path = item.partition("=")
        if not sep or not method or not path:
            raise UsageError(f"--checkpoint must be METHOD=PATH (got {item!r})")
        checkpoints[method] = path
    return checkpoints


def _grid(ns: argparse.Namespace, methods: tuple[str, ...], flows: tuple[float, ...],
          hv_shares: tuple[float, ...] | None, scenario: ScenarioConfig | None = None):
    from harl_aim.experiments.grid import GridConfig

    return GridConfig(methods=methods, flows=flows, seeds=ns.seeds, hv_shares=hv_shares,
                      run=from_args(RunConfig, ns), scenario=scenario or ScenarioConfig(),
                      checkpoints=_checkpoints(ns.checkpoint), settings=parse_settings(ns.set),
                      workers=ns.workers, address=ns.address, progress=not ns.no_progress,
                      net=getattr(ns, "net", None), demand=getattr(ns, "demand", None))


def _log(text: str, err: bool = False) -> None:
    print(text, file=sys.stderr if err else sys.stdout, flush=True)


_EXIT_CODE = {"code": 130}
"""How an interrupted command exits: 130 after Ctrl-C (SIGINT), 143 after SIGTERM."""


def _terminated(signum: int, frame: Any) -> None:
    """SIGTERM (`kill`, a job scheduler, a container stopping) goes the way of Ctrl-C: raised as
    KeyboardInterrupt wherever the program is, so that the same except and finally blocks
    remove the scratch folders (a training's episodes, a grid's runs). A second one while they
    run is ignored, as the runner ignores a second Ctrl-C."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _EXIT_CODE["code"] = 128 + signum
    raise KeyboardInterrupt


def _interrupted(exc: Exception | str) -> None:
    """Ctrl-C or SIGTERM: one line, exit 130 or 143, at once. What was complete is kept
    (atomic writes) and the scratch is gone: the except and finally blocks on the way here have
    run. No exit handlers and no interpreter shutdown: Ray's would wait on a cluster the runner
    has killed. (A fresh clone's suite once saw a `train` that had printed this line end by
    SIGINT, -2, instead of 130; not reproduced in 7 more runs of that test. Exiting here leaves
    no shutdown for it.)"""
    if _EXIT_CODE["code"] != 130 and exc == "interrupted":
        exc = "terminated"
    print(f"harl-aim: {exc}", file=sys.stderr, flush=True)
    sys.stdout.flush()
    os._exit(_EXIT_CODE["code"])


def _cmd_scenario_build(ns: argparse.Namespace) -> None:
    from harl_aim.io import holds_files, written_whole

    run = from_args(RunConfig, ns)
    cfg = from_args(ScenarioConfig, ns)
    out = Path(ns.out)
    if holds_files(out) and not ns.force:
        raise UsageError(f"--out {out} is not empty; choose another folder, or add --force to "
                         "replace what it holds")
    with written_whole(out) as scratch:  # never half a scenario
        sc = build_scenario(cfg, scratch, end_time=run.end_time, seed=run.seed,
                            step_length=run.step_length, net_file=ns.net, demand_file=ns.demand)

    def there(path: Path) -> Path:
        return out / Path(path).relative_to(scratch)

    print(f"net:       {there(sc.net.path)}\nroutes:    {out / 'routes.rou.xml'} "
          f"({len(sc.demand)} vehicles)\nsumocfg:   {there(sc.sumocfg)}  (sumo-gui -c "
          f"{there(sc.sumocfg)})\nsignalized: {there(sc.sumocfg_signalized)}\n"
          f"movements: {len(sc.net.movements)}, conflict points: {sc.conflicts.count}")
    for m in sc.net.movements:  # the indices vehicles.csv and the tables use
        print(f"  movement {m.index:2d}: {m.name}")
    turns = dict.fromkeys(f"{m.from_edge},{m.to_edge}" for m in sc.net.movements)
    print(f"turns (from,to of a --demand file): {' '.join(turns)}")


def _cmd_evaluate(ns: argparse.Namespace) -> None:
    from harl_aim.control import check_settings
    from harl_aim.report.table import markdown_table

    run = from_args(RunConfig, ns)
    cfg = from_args(ScenarioConfig, ns)
    settings = parse_settings(ns.set)
    check_settings(settings, [run.method])
    if ns.gui:
        from harl_aim.sim.simulation import check_gui

        check_gui()
    started = time.perf_counter()
    summary = evaluate(run, cfg, ns.out, gui=ns.gui, net_file=ns.net, checkpoint=ns.checkpoint,
                       settings=settings, demand_file=ns.demand, force=ns.force, log=_log)
    arrivals = f"demand {ns.demand}" if ns.demand else f"{cfg.flow:g} veh/lane/h"
    print(f"{run.method} at {arrivals}, HV share {cfg.hv_share:g}, "
          f"{run.duration:g} s measured after {run.warmup:g} s warm-up, seed {run.seed} "
          f"({time.perf_counter() - started:.1f} s wall)")
    print(markdown_table([(run.method, summary)]))
    own = {k: v for k, v in json.loads((ns.out / "metrics.json").read_text()).items()
           if k not in {f.name for f in dataclasses.fields(summary)} and k != "method"}
    if own:  # the controller's own figures (e.g. the shield's interventions)
        print(", ".join(f"{k}={v:.3g}" for k, v in own.items()))
    print(f"per-vehicle records: {ns.out / 'vehicles.csv'}\ncollisions: "
          f"{ns.out / 'collisions.csv'} (`harl-aim collisions {ns.out}`)\n"
          f"metrics: {ns.out / 'metrics.json'}")


def _cmd_compare(ns: argparse.Namespace) -> int:
    from harl_aim.experiments.grid import Interrupted, compare

    flows = _list(ns.flows, float, "--flows") if ns.flows else \
        (ScenarioConfig().flow,) if ns.demand else tuple(FLOW_LEVELS.values())
    grid = _grid(ns, _list(ns.methods, str, "--methods"), flows, None,
                 from_args(ScenarioConfig, ns))
    try:
        rc, tables = compare(grid, ns.out, _log)
    except Interrupted as exc:
        _interrupted(exc)
    for path in tables:
        print("\n" + path.read_text(), end="")
    print(f"\ntables (md, csv, tex) in {ns.out / 'tables'}; per-run logs in {ns.out / 'runs'}")
    return rc


def _cmd_reproduce(ns: argparse.Namespace) -> int:
    from harl_aim.control import learned_methods
    from harl_aim.experiments.grid import Interrupted
    from harl_aim.experiments.reproduce import (
        REPRODUCED,
        reproduce,
        train_policies,
        without_shipped_policies,
    )

    train_cfg = from_args(TrainConfig, ns)  # checked even when only --train uses it
    train_flow = TRAIN_FLOW if ns.train_flow is None else ns.train_flow
    flows = (ScenarioConfig().flow,) if ns.demand else \
        _list(ns.flows or DEFAULT_FLOWS, float, "--flows")
    shares = _list(ns.hv_shares, float, "--hv-shares")

    # with --train the learned methods join once trained: the rest of the grid is checked now,
    # before hours of training; without, the shipped policies must be there before anything runs
    methods = tuple(m for m in REPRODUCED if not (ns.train and m in learned_methods()))
    if not 0 < train_flow <= 3600:
        raise UsageError(f"--train-flow must be in (0, 3600] veh/lane/h (got {train_flow:g})")
    grid = _grid(ns, methods, flows, shares)
    if not ns.train:
        grid = without_shipped_policies(grid, _log)
    try:
        policies = train_policies(grid, ns.out, train_cfg, train_flow, _log) \
            if ns.train else None
        done = reproduce(grid, ns.out, _log, policies)
    except Interrupted as exc:
        _interrupted(exc)
    for path in done.tables:
        print("\n" + path.read_text(), end="")
    print(f"\ntables (md, csv, tex): "
          f"{', '.join(str(o / 'tables') for o in grid.outs(ns.out))}\nplots:")
    for plot in sorted(done.plots):
        print(f"  {plot}")
    print(f"all in one page: {done.page}")
    return done.rc


def _cmd_sweep(ns: argparse.Namespace) -> int:
    from harl_aim.experiments.grid import Interrupted
    from harl_aim.experiments.sweep import sweep

    grid = _grid(ns, _list(ns.methods, str, "--methods"), (ns.flow or SWEEP_FLOW,),
                 _list(ns.hv_shares, float, "--hv-shares"))
    try:
        rc, tables, plot = sweep(grid, ns.out, _log)
    except Interrupted as exc:
        _interrupted(exc)
    for h, table in tables:
        print(f"\nHV share {h:g}:\n{table.read_text()}", end="")
    print(f"\nplot: {plot}")
    return rc


def _check_device(device: str) -> None:
    import torch

    kind, _, index = device.partition(":")
    if kind not in ("cpu", "cuda") or (index and (kind == "cpu" or not index.isdigit())):
        raise UsageError(f"--device must be cpu, cuda or cuda:N (got {device!r})")
    if kind == "cuda":
        if not torch.cuda.is_available():
            raise UsageError(f"--device {device}: torch finds no CUDA device here (this torch "
                             f"is {torch.__version__}); use --device cpu")
        if index and int(index) >= torch.cuda.device_count():
            raise UsageError(f"--device {device}: this machine has "
                             f"{torch.cuda.device_count()} CUDA device(s)")


def _cmd_train(ns: argparse.Namespace) -> None:
    from harl_aim.control.shield import training_shield
    from harl_aim.rl.trainer import epoch_figures, train

    cfg = from_args(TrainConfig, ns)
    if not 0 <= ns.workers <= 256:
        raise UsageError(f"--workers must be in [0, 256] (got {ns.workers})")
    if cfg.nets:
        if flags := _given_flags(ns, ("net", "demand", "address")):
            raise UsageError(f"--mix-nets and {flags} do not go together: the mix names every "
                             "net (default: the generated one), demands are per net, and the "
                             "workers read the nets from this machine's disk")
        from harl_aim.scenario.netfile import read_net

        for net in cfg.nets:
            if net is not None:
                read_net(net)  # a bad file is one line before any training
    if ns.address:
        if not ns.workers:
            raise UsageError("--address needs --workers N (N >= 1): the workers run there")
        from harl_aim.cluster import check_address

        check_address(ns.address)
    _check_device(ns.device)
    started = time.perf_counter()
    trainer = train(cfg, from_args(ScenarioConfig, ns), from_args(SACConfig, ns), ns.out,
                    resume=ns.resume, progress=not ns.no_progress, workers=ns.workers,
                    address=ns.address, device=ns.device, net_file=ns.net,
                    demand_file=ns.demand, shield=training_shield(cfg))
    best = trainer.best or {}
    print(f"{cfg.method}: {trainer.epoch} epochs ({trainer.decisions * trainer.period:.0f} s "
          f"simulated in all) in {time.perf_counter() - started:.0f} s wall this call")
    if best:
        seen = "in its evaluation" if cfg.eval_every else "in training"
        print(f"best epoch {best['epoch']}, {seen}: "
              f"{epoch_figures(best, 'eval/' if cfg.eval_every else 'sim/')} "
              f"-> {ns.out / 'best.pt'}")
    print(f"last policy: {ns.out / 'policy.pt'}; log: {ns.out / 'train.csv'}; "
          f"TensorBoard: {ns.out / 'tb'}")


def main(argv: list[str] | None = None) -> int:
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:  # an inherited SIG_IGN is honoured
        signal.signal(signal.SIGTERM, _terminated)
    try:
        ns = _parser().parse_args(argv)
        if getattr(ns, "out", None) is not None and ns.command != "plot-training":
            check_out(ns.out)
        if getattr(ns, "net", None) is not None:
            _check_net_flags(ns)
        if getattr(ns, "demand", None) is not None:
            _check_demand_flags(ns)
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
        elif ns.command == "collisions":
            from harl_aim.metrics.collisions import summary_text

            print(summary_text(ns.runs))
        elif ns.command == "plot-training":
            from harl_aim.report.plots import plot_training

            print(f"training curves: {plot_training(ns.runs, ns.out)}")
    except UsageError as exc:
        print(f"harl-aim: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _interrupted("interrupted")
    except BrokenPipeError:  # `harl-aim ... | head`: the reader left; no traceback for that
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
