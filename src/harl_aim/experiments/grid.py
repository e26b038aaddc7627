"""A grid of evaluation runs (method x HV share x flow x seed) as typed, checked data; its runs
as `RunSpec`s in their folders, run on Ray, and the tables of `harl-aim compare`.

Everything a grid needs is checked when it is built (names, ranges, policies, settings, the Ray
address), so a bad grid fails in one line before any run starts.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from harl_aim.cluster import check_address
from harl_aim.config import FieldError, check_fields, override, param
from harl_aim.control import check_settings, make_controller
from harl_aim.errors import UsageError
from harl_aim.evaluate import RunConfig
from harl_aim.experiments import runner
from harl_aim.experiments.runner import RunSpec, run_folder
from harl_aim.report.compare_tables import collect, write_tables
from harl_aim.scenario import FLOW_LEVELS, ScenarioConfig
from harl_aim.scenario.demand import read_demand_file
from harl_aim.scenario.netfile import read_net

Log = Callable[..., None]
"""Where a protocol reports its progress, a line at a time: `log(text)`, and `log(text,
err=True)` for a failure (the CLI prints them to stdout and stderr)."""


class Interrupted(Exception):
    """Ctrl-C stopped the grid; the scratch folders are gone and finished runs are kept."""

    def __init__(self, complete: int, total: int) -> None:
        super().__init__(f"interrupted; {complete} of {total} runs are complete, the same "
                         "command continues")


@dataclass(frozen=True)
class GridConfig:
    """Every method x flow x seed (x HV share), each run with the same run settings."""

    methods: tuple[str, ...]
    flows: tuple[float, ...] = tuple(FLOW_LEVELS.values())
    """[veh/lane/h]; by default the paper's three levels."""
    seeds: int = param(3, "seeds 1..N of every method and flow", "", ge=1)
    hv_shares: tuple[float, ...] | None = None
    """HV shares, each in its own folder hv<share>/; None: the scenario's own, in the output
    folder itself."""
    run: RunConfig = dataclasses.field(default_factory=RunConfig)
    """Duration, warm-up and step of every run (method and seed are set per run)."""
    scenario: ScenarioConfig = dataclasses.field(default_factory=ScenarioConfig)
    """The scenario of every run (flow and HV share are set per run)."""
    checkpoints: dict[str, str] = dataclasses.field(default_factory=dict)
    """Policy file per learned method (default: the shipped one)."""
    settings: dict[str, dict[str, str]] = dataclasses.field(default_factory=dict)
    """The controllers' `--set` values ({prefix: {key: text}})."""
    workers: int = param(os.cpu_count() or 1, "CPUs of the local Ray cluster", "", ge=1)
    address: str | None = None
    """host:port of a Ray cluster to join instead of starting one."""
    progress: bool = True
    net: Path | None = None
    """A user's single-intersection net for every run (None: the generated junction)."""
    demand: Path | None = None
    """A user's demand file for every run instead of Poisson arrivals at each flow; the grid
    then has one entry in `flows`, which sets no arrivals."""

    def __post_init__(self) -> None:
        check_fields(self)
        if self.net is not None:
            read_net(self.net)  # a bad file fails in one line before any run starts
        if self.demand is not None:
            read_demand_file(self.demand)
            if len(self.flows) != 1:
                raise UsageError("a grid with a demand file has no flows to vary: the file "
                                 "gives each turn's flow")
        if not self.methods or not self.flows:
            raise UsageError("a grid needs at least one method and one flow")
        for flow in self.flows:
            try:
                override(self.scenario, flow=flow)
            except FieldError as exc:
                raise UsageError(f"--flows: each flow {exc.problem}") from None
        for h in self.hv_shares or ():
            if not 0.0 <= h <= 1.0:
                raise UsageError(f"--hv-shares: each share must be in [0, 1] (got {h:g})")
        for method in self.checkpoints:
            if method not in self.methods:
                raise UsageError(f"--checkpoint must be METHOD=PATH with METHOD one of the "
                                 f"methods (got {method!r})")
        check_settings(self.settings, list(self.methods))
        for m in self.methods:  # a missing or unreadable policy fails now
            make_controller(m, self.checkpoints.get(m), self.settings)
        if self.address:
            check_address(self.address)

    def outs(self, out: Path) -> list[Path]:
        """The folder of each HV share's runs."""
        return [out] if self.hv_shares is None else [out / f"hv{h:g}" for h in self.hv_shares]

    def specs(self, out: Path) -> list[RunSpec]:
        """Every run of the grid, in its folder under `out`."""
        shares = [None] if self.hv_shares is None else list(self.hv_shares)
        specs = []
        for h, folder in zip(shares, self.outs(out)):
            base = self.scenario if h is None else override(self.scenario, hv_share=h)
            for flow in self.flows:
                scenario = override(base, flow=flow)
                for method in self.methods:
                    for seed in range(1, self.seeds + 1):
                        specs.append(RunSpec(
                            method, flow, seed, override(self.run, method=method, seed=seed),
                            scenario, run_folder(folder, method, flow, seed,
                                                 self.demand is not None),
                            self.checkpoints.get(method), self.settings, self.net,
                            self.demand))
        return specs


def complete_runs(specs: list[RunSpec]) -> list[tuple[str, float, int, Path]]:
    """(method, flow, seed, folder) of the specs whose results are complete."""
    return [(s.method, s.flow, s.seed, s.folder) for s in specs if runner.is_complete(s)]


def run_grid(grid: GridConfig, specs: list[RunSpec], outs: list[Path], log: Log) -> int:
    """Run the specs that are not complete yet; 1 when a run failed, else 0. On Ctrl-C the
    scratch folders are removed and `Interrupted` is raised."""
    for out in outs:
        runner.remove_scratch(out)
    todo = [s for s in specs if not runner.is_complete(s)]
    where = f"Ray at {grid.address}" if grid.address else f"{grid.workers} local worker(s)"
    log(f"{len(specs)} runs: {len(specs) - len(todo)} already complete, {len(todo)} to run "
        f"on {where}")
    started = time.perf_counter()
    try:
        results = runner.run_all(todo, grid.workers, grid.address, progress=grid.progress) \
            if todo else []
    except KeyboardInterrupt:
        for out in outs:
            runner.remove_scratch(out)
        raise Interrupted(len(complete_runs(specs)), len(specs)) from None
    failed = [r for r in results if not r["ok"]]
    for r in failed:
        log(f"failed: {r['label']} (see {r['log']})", err=True)
    log(f"{len(results)} runs in {time.perf_counter() - started:.0f} s wall")
    for label, start in deadlocks(specs):
        log(f"deadlocked: {label}, from {start:.1f} s")
    return 1 if failed else 0


def deadlocks(specs: list[RunSpec]) -> list[tuple[str, float]]:
    """(label, time the deadlock began [s]) of every complete run that deadlocked."""
    out = []
    for spec in specs:
        if runner.is_complete(spec):
            metrics = json.loads((spec.folder / "metrics.json").read_text())
            if metrics["deadlocked"]:
                out.append((spec.label, float(metrics["deadlock_start_s"])))
    return out


def compare(grid: GridConfig, out: Path, log: Log) -> tuple[int, list[Path]]:
    """`harl-aim compare`: the grid's runs, then one table per flow (md, csv, tex) in
    out/tables; the exit code and the Markdown tables."""
    specs = grid.specs(out)
    rc = run_grid(grid, specs, grid.outs(out), log)
    return rc, write_tables(out / "tables", collect(complete_runs(specs)), grid.seeds,
                            grid.demand)
