"""The runner of a grid: every (method, flow, seed) as its own SUMO run, in parallel on Ray.
Restartable: a run whose folder holds complete, matching results is kept.

Each run is written into a scratch folder and renamed into place when complete, so an
interrupted comparison leaves finished runs and nothing half-written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import shutil
import signal
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from harl_aim.cluster import init_ray
from harl_aim.control import make_controller
from harl_aim.evaluate import RunConfig, evaluate, reusable, run_config
from harl_aim.io import atomic_write_text, leftovers
from harl_aim.scenario import ScenarioConfig


@dataclass(frozen=True)
class RunSpec:
    method: str
    flow: float
    seed: int
    run: RunConfig
    scenario: ScenarioConfig
    folder: Path
    checkpoint: str | None = None
    """Policy of a learned method (None: the shipped one; baselines have none)."""
    settings: dict[str, dict[str, str]] = dataclasses.field(default_factory=dict)
    """The controllers' `--set` values ({prefix: {key: text}})."""
    net: Path | None = None
    """A user's net (None: the generated junction)."""
    demand: Path | None = None
    """A user's demand file (None: Poisson arrivals at `flow` on every lane)."""

    @property
    def label(self) -> str:
        arrivals = f"demand={self.demand.name}" if self.demand else f"flow={self.flow:g}"
        return f"{self.method} {arrivals} seed={self.seed}"


def run_folder(out: Path, method: str, flow: float, seed: int, demand: bool = False) -> Path:
    """A run's folder: by flow, or `demand/` for the runs of a demand file. A plug-in's
    `package.module:Class` is `package.module.Class` there, since SUMO cannot write under a
    path with ':' in it."""
    return (out / "runs" / method.replace(":", ".") / ("demand" if demand else f"flow{flow:g}")
            / f"seed{seed}")


def is_complete(spec: RunSpec) -> bool:
    """The folder holds the complete results of exactly the requested settings (`evaluate`'s
    own test for keeping a folder)."""
    config = run_config(spec.run, spec.scenario, controller_settings(
        spec.method, spec.checkpoint, json.dumps(spec.settings, sort_keys=True)),
        net_file=spec.net, checkpoint=spec.checkpoint, demand_file=spec.demand)
    return reusable(spec.folder, config) is not None


@functools.cache
def controller_settings(method: str, checkpoint: str | None, settings: str) -> dict:
    """What a run's config.json records of its controller's settings (`settings`: the `--set`
    values as JSON, so the call can be cached)."""
    return make_controller(method, checkpoint, json.loads(settings)).settings()


def execute(spec: RunSpec) -> dict:
    """Run one spec; `evaluate` writes it into a scratch folder beside its folder and renames
    it into place when complete (replacing an incomplete or outdated one). Never raises."""
    started = time.perf_counter()
    try:
        summary = evaluate(spec.run, spec.scenario, spec.folder, checkpoint=spec.checkpoint,
                           settings=spec.settings, net_file=spec.net, demand_file=spec.demand,
                           force=True)
        wall = time.perf_counter() - started
        atomic_write_text(spec.folder / "run.log", f"{spec.label}\nfinished in {wall:.1f} s "
                          f"wall\n{json.dumps(dataclasses.asdict(summary), indent=2)}\n")
        return {"label": spec.label, "ok": True, "wall_s": wall}
    except Exception:  # a failed run is reported and logged, the others go on
        return _failed(spec, traceback.format_exc())


RUN_ATTEMPTS = 2
"""Starts of a run whose worker dies before it is reported as failed."""


def _clear_scratch(spec: RunSpec) -> None:
    """The scratch folders a dead worker left for this run."""
    for scratch in leftovers(spec.folder.parent, spec.folder.name):
        shutil.rmtree(scratch, ignore_errors=True)


def _failed(spec: RunSpec, why: str) -> dict:
    """A failed run's report and its log beside its folder, as `execute` writes them."""
    spec.folder.parent.mkdir(parents=True, exist_ok=True)
    log = spec.folder.parent / f"{spec.folder.name}.failed.log"
    atomic_write_text(log, f"{spec.label}\n{why.rstrip()}\n")
    return {"label": spec.label, "ok": False, "log": str(log)}


def remove_scratch(out: Path) -> None:
    """Delete scratch folders of runs that never finished (interrupted or killed)."""
    for parent in (out / "runs").glob("*/*"):
        for scratch in leftovers(parent):
            shutil.rmtree(scratch, ignore_errors=True)


def run_all(specs: list[RunSpec], workers: int, address: str | None,
            progress: bool = True) -> list[dict]:
    """Run the specs on Ray (a local cluster of `workers` CPUs unless `address` is given).

    A run whose worker process dies (killed, out of memory) is run once more, and if it dies
    again it is reported as failed, with its own log, while the others go on. On Ctrl-C, stops
    every run before raising KeyboardInterrupt, so that nothing writes into the output folder
    once the caller has removed the scratch folders.
    """
    from tqdm import tqdm

    results: list[dict] = []
    pending: list = []
    try:
        ray = init_ray(workers, address)
        # one process per run: libsumo holds one simulation per process; a run whose worker dies
        # fails instead of starting again
        remote = ray.remote(num_cpus=1, max_calls=1, max_retries=0)(execute)
        tries: dict = {}
        """ref -> (spec, how many times it was started)"""

        def submit(spec: RunSpec, attempt: int):
            ref = remote.remote(spec)
            tries[ref] = (spec, attempt)
            return ref

        pending = [submit(spec, 1) for spec in specs]
        with tqdm(total=len(specs), desc="runs", unit="run", disable=not progress) as bar:
            while pending:
                # with a timeout, so that Python sees Ctrl-C between waits: a wait without one
                # blocks in Ray's C++ core, where the signal is never turned into an exception
                done, pending = ray.wait(pending, num_returns=1, timeout=0.5)
                if not done:
                    continue
                try:
                    result = ray.get(done[0])
                except ray.exceptions.RayError as exc:  # the worker died: nothing was returned
                    spec, attempt = tries[done[0]]
                    _clear_scratch(spec)
                    reason = str(exc).strip().splitlines()[0][:160]
                    if attempt < RUN_ATTEMPTS:
                        bar.write(f"{spec.label}: its worker died ({reason}); running it again")
                        pending.append(submit(spec, attempt + 1))
                        continue
                    result = _failed(spec, f"its worker died {attempt} times; last: {reason}")
                results.append(result)
                bar.set_postfix_str(result["label"] + ("" if result["ok"] else " FAILED"))
                bar.update()
    except KeyboardInterrupt:
        # a second Ctrl-C must not cut the clean-up short and leave runs going
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if address and pending:
            _cancel(ray, pending)
        _kill_started_processes()
        raise
    ray.shutdown()
    return results


def _cancel(ray, pending: list) -> None:
    """Stop our runs on a cluster that outlives us, and give the cancellations time to land."""
    try:
        for ref in pending:
            ray.cancel(ref, force=True)
        ray.wait(pending, num_returns=len(pending), timeout=10.0)
    except Exception:  # the cluster itself going away must not hide the Ctrl-C
        pass


def _kill_started_processes() -> None:
    """SIGKILL every process this one started, at any depth, and wait until they are gone.

    Locally that is the whole Ray cluster: GCS and raylet (Ray blocks SIGINT in them, so Ctrl-C
    does not stop them) and the raylet's children, which Ray does not tie to us: its agents
    outlive us by a minute, its workers go on simulating and writing for seconds.
    """
    import psutil  # from Ray, which ships it (thirdparty_files) and is imported by now

    me = psutil.Process()
    found: dict[int, psutil.Process] = {}
    # stopped first, all of them: a stopped process starts no others, and the children of one
    # killed early would pass to init, out of reach of children()
    while new := [p for p in me.children(recursive=True) if p.pid not in found]:
        for proc in new:
            found[proc.pid] = proc
            with contextlib.suppress(psutil.Error):
                proc.suspend()
    for proc in found.values():
        with contextlib.suppress(psutil.Error):
            proc.kill()
    psutil.wait_procs(list(found.values()), timeout=10.0)
