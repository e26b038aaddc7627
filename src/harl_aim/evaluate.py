"""One evaluation run: scenario files, SUMO, a controller, metrics, and the saved results."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from harl_aim.config import check_fields, param
from harl_aim.control import Controller, make_controller
from harl_aim.control.learned import policy_identity
from harl_aim.errors import UsageError
from harl_aim.io import atomic_write_json, atomic_write_text, holds_files, written_whole
from harl_aim.metrics import Recorder, Summary, summarize
from harl_aim.metrics.aggregate import summary_dict, vehicles_csv
from harl_aim.metrics.collisions import collision_rows, collisions_csv
from harl_aim.metrics.recorder import DEADLOCK_AFTER_S
from harl_aim.metrics.trace import Trace
from harl_aim.rl.process import DecisionConfig
from harl_aim.scenario import WINDOW_START_M, Scenario, ScenarioConfig, build_scenario
from harl_aim.scenario.config import VehicleSpec
from harl_aim.scenario.demand import read_demand_file
from harl_aim.sim.simulation import Simulation
from harl_aim.sim.snapshot import Snapshot


@dataclass(frozen=True)
class RunConfig:
    """How long and how one run is simulated and measured."""

    method: str = param("fixed-time", "controller name", allowed="a method listed below")
    duration: float = param(3600.0, "measured simulated time, after the warm-up", "s",
                            gt=0, le=86400)
    warmup: float = param(300.0, "simulated time before measuring starts", "s", ge=0, le=86400)
    step_length: float = param(0.1, "SUMO step length", "s", gt=0, le=1)
    seed: int = param(1, "seed of the demand and of SUMO", "", ge=0, lt=2**31)
    deadlock_after: float = param(DEADLOCK_AFTER_S, "a run is deadlocked after this long without "
                                  "any vehicle leaving the junction while some wait in the "
                                  "control zone", "s", gt=0, le=86400)
    window_start: float = param(WINDOW_START_M,
                                "start of the t_cross window before the stop line", "m", gt=0)

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def end_time(self) -> float:
        return self.warmup + self.duration


def demand_identity(demand_file: Path | None) -> str:
    """What config.json records of the demand: the file and a digest of its content, or the
    uniform Poisson arrivals of --flow and --turn-share."""
    if demand_file is None:
        return "poisson"
    digest = hashlib.sha256(Path(demand_file).read_bytes()).hexdigest()[:16]
    return f"{demand_file} (sha256 {digest})"


def run_scenario(scenario: Scenario, controller: Controller, run: RunConfig, *,
                 gui: bool = False, backend: str | None = None, read_fuel_everywhere: bool = False,
                 extra_options: dict[str, str] | None = None, trace: Trace | None = None,
                 watch: Callable[[Snapshot], None] | None = None) -> Recorder:
    """Simulate `scenario` to its end under `controller`; returns the per-vehicle records.
    A `trace` also keeps every vehicle's trajectory over its window; `watch` sees every
    step's snapshot (benchmarks sample the process there)."""
    rec = Recorder(len(scenario.demand), scenario.net.path_lengths, run.step_length,
                   run.window_start, run.deadlock_after)
    sim = Simulation(scenario, signalized=controller.signalized, gui=gui, backend=backend,
                     fuel_from=None if read_fuel_everywhere else run.window_start,
                     extra_options=extra_options)
    with sim:
        controller.reset(scenario, sim.signal_links)
        n_steps = round(run.end_time / run.step_length)
        for _ in range(n_steps):
            snap = control_step(sim, controller, rec)
            if trace is not None:
                trace.update(snap)
            if watch is not None:
                watch(snap)
    rec.set_time_loss(sim.trip_time_loss())
    return rec


def control_step(sim: Simulation, controller: Controller, rec: Recorder) -> Snapshot:
    """One step of a run: SUMO advances, the metrics record, the controller's command applies."""
    snap = sim.step()
    rec.update(snap)
    if snap.collisions:  # the controller's view of both vehicles, before it sees this step
        rec.describe_impacts([(controller.describe(c.collider, c.time),
                               controller.describe(c.victim, c.time)) for c in snap.collisions])
    sim.apply(controller.act(snap))
    return snap


RESULT_FILES = ("vehicles.csv", "collisions.csv", "config.json", "metrics.json")
"""What a complete run's folder holds (and trace.csv when it was traced)."""


POLICY_BLAS_BRANCH = "COMPATIBLE"
"""MKL's code path (`MKL_CBWR`) for the learned controllers' forward passes: SSE2 without its
approximate reciprocals, the one path whose sums come out the same on every x86 processor,
Intel's or AMD's. With the path MKL picks for each processor, a policy took other actions on
another CPU, so its runs were other runs (docs/design.md, "The same runs on any CPU")."""


def pin_blas_branch() -> None:
    """Have MKL take `POLICY_BLAS_BRANCH`, unless the user's MKL_CBWR says otherwise. MKL reads
    it at its first product, so this holds in a process that has run none yet: every
    `harl-aim` command and `compare` worker. Training is not pinned: it takes MKL's own,
    faster path."""
    os.environ.setdefault("MKL_CBWR", POLICY_BLAS_BRANCH)


def evaluate(run: RunConfig, scenario_cfg: ScenarioConfig, out: Path, *, gui: bool = False,
             net_file: Path | None = None, checkpoint: str | None = None,
             settings: dict[str, dict[str, str]] | None = None,
             trace: Trace | None = None, demand_file: Path | None = None,
             force: bool = False, log: Callable[[str], None] | None = None) -> Summary:
    """Evaluate one method once and write vehicles.csv, collisions.csv, metrics.json and
    config.json to `out`;
    `checkpoint` is the policy of a learned method (default: the shipped one), `settings` the
    controller's `--set` values, `demand_file` a user's flows per turn; with a `trace`, also
    trace.csv.

    The run is written into a scratch folder beside `out` and renamed into place when complete,
    so a failure or Ctrl-C leaves `out` as it was. An `out` that already holds the complete
    results of the same settings is kept and its summary returned (and `log` told so); one that
    holds anything else is refused unless `force`, which replaces it."""
    pin_blas_branch()
    # an unknown name, a bad setting or an unreadable policy fails before anything is written
    controller = make_controller(run.method, checkpoint, settings)
    if demand_file is not None:
        read_demand_file(demand_file)  # a bad file is one line before its digest is taken
    config = run_config(run, scenario_cfg, controller.settings(), net_file=net_file,
                        checkpoint=checkpoint, demand_file=demand_file)
    out = Path(out)
    if holds_files(out):
        summary = reusable(out, config, traced=trace is not None)
        if summary is not None and not force:
            if log is not None:
                log(f"{out} already holds the complete results of these settings: kept "
                    "(--force runs again)")
            return summary
        if not force:
            raise UsageError(f"--out {out} holds other results (not a complete run with these "
                             "settings); choose another folder, or add --force to replace them")
    with written_whole(out) as scratch:  # a failure or Ctrl-C leaves `out` as it was
        scenario = build_scenario(scenario_cfg, scratch / "scenario", end_time=run.end_time,
                                  seed=run.seed, step_length=run.step_length, net_file=net_file,
                                  demand_file=demand_file)
        rec = run_scenario(scenario, controller, run, gui=gui, trace=trace)
        if trace is not None:
            trace.write(scratch / "trace.csv")
        summary = summarize(rec, run.warmup, run.end_time)
        demand = scenario.demand
        atomic_write_text(scratch / "vehicles.csv", vehicles_csv(
            rec, demand.movement, demand.is_hv, demand.depart, run.warmup,
            [m.name for m in scenario.net.movements]))
        atomic_write_text(scratch / "collisions.csv",
                          collisions_csv(collision_rows(rec, scenario, run.method)))
        atomic_write_json(scratch / "config.json", config)
        atomic_write_json(scratch / "metrics.json", {"method": run.method,
                                                     **summary_dict(summary),
                                                     **controller.report()})
    return summary


def run_config(run: RunConfig, scenario_cfg: ScenarioConfig, controller_settings: dict, *,
               net_file: Path | None = None, checkpoint: str | None = None,
               demand_file: Path | None = None) -> dict:
    """What a run's config.json records: every setting its results depend on (the policy by
    its digest, the demand file by its content's). Two runs with the same record are the same
    run."""
    policy = policy_identity(run.method, checkpoint)
    return {"run": dataclasses.asdict(run), "scenario": dataclasses.asdict(scenario_cfg),
            "vehicles": dataclasses.asdict(VehicleSpec()),
            "net": str(net_file) if net_file else "generated",
            "demand": demand_identity(demand_file), "controller": controller_settings,
            **({"policy": policy} if policy else {})}


def _same_run(config: dict) -> dict:
    """What of a run's record must match for two runs to be the same: all of it but where its
    policy file lies (its digest says which policy it is, wherever the clone is)."""
    if "policy" not in config:
        return config
    return {**config, "policy": {k: v for k, v in config["policy"].items() if k != "path"}}


def _with_settings_added_since(record: dict) -> dict:
    """A run's record read with the value each setting added since it was made has when a run
    leaves it out: arrivals were Poisson before demand files, and a learned method's decisions,
    expected table and observations had each setting added since at its default (the
    behaviour from before it: following left to SUMO, no clearance, the paper's order, the
    paper's in-conflict flag), as policy files without one mean."""
    record = {"demand": "poisson", **record}
    decision = record.get("controller", {}).get("decision")
    if isinstance(decision, dict):
        defaults = dataclasses.asdict(DecisionConfig())
        decision = {**defaults, **decision}
        for part in ("reservation", "observation"):
            if isinstance(decision[part], dict):
                decision[part] = {**defaults[part], **decision[part]}
        record = {**record, "controller": {**record["controller"], "decision": decision}}
    return record


def reusable(out: Path, config: dict, traced: bool = False) -> Summary | None:
    """The summary of the complete run in `out` when it was made with exactly `config`
    (`run_config`'s record; and traced, if `traced`), else None."""
    try:
        stored = _with_settings_added_since(json.loads((out / "config.json").read_text()))
        given = _with_settings_added_since(json.loads(json.dumps(config)))
        if _same_run(stored) != _same_run(given):
            return None
        metrics = json.loads((out / "metrics.json").read_text())
        if not all((out / name).is_file() for name in RESULT_FILES) or \
                (traced and not (out / "trace.csv").is_file()):
            return None
        return Summary(**{f.name: metrics[f.name] for f in dataclasses.fields(Summary)})
    except (OSError, ValueError, KeyError, TypeError):
        return None
