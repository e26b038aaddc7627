"""`harl-aim compare`: every (method, flow, seed) as its own SUMO run, in parallel on Ray, then
one table per flow. Restartable: a run whose folder holds complete, matching results is kept.

Each run is written into a scratch folder and renamed into place when complete, so an
interrupted comparison leaves finished runs and nothing half-written.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import socket
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from harl_aim.control.learned import policy_identity
from harl_aim.errors import UsageError
from harl_aim.evaluate import RunConfig, evaluate
from harl_aim.io import atomic_write_text
from harl_aim.metrics.aggregate import Summary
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

    @property
    def label(self) -> str:
        return f"{self.method} flow={self.flow:g} seed={self.seed}"


def run_folder(out: Path, method: str, flow: float, seed: int) -> Path:
    return out / "runs" / method / f"flow{flow:g}" / f"seed{seed}"


def is_complete(spec: RunSpec) -> bool:
    """The folder holds metrics of every field, for exactly the requested settings."""
    try:
        metrics = json.loads((spec.folder / "metrics.json").read_text())
        config = json.loads((spec.folder / "config.json").read_text())
    except (OSError, ValueError):
        return False
    fields = {f.name for f in dataclasses.fields(Summary)}
    return (fields <= set(metrics) and metrics.get("method") == spec.method
            and config.get("run") == dataclasses.asdict(spec.run)
            and config.get("scenario") == dataclasses.asdict(spec.scenario)
            and config.get("policy") == policy_identity(spec.method, spec.checkpoint)
            and (spec.folder / "vehicles.csv").is_file())


def execute(spec: RunSpec) -> dict:
    """Run one spec into a scratch folder, then move it into place; never raises."""
    scratch = spec.folder.with_name(f".{spec.folder.name}.tmp-{os.getpid()}")
    shutil.rmtree(scratch, ignore_errors=True)
    started = time.perf_counter()
    try:
        summary = evaluate(spec.run, spec.scenario, scratch, checkpoint=spec.checkpoint)
        wall = time.perf_counter() - started
        atomic_write_text(scratch / "run.log", f"{spec.label}\nfinished in {wall:.1f} s wall\n"
                          f"{json.dumps(dataclasses.asdict(summary), indent=2)}\n")
        if spec.folder.exists():
            shutil.rmtree(spec.folder)
        os.replace(scratch, spec.folder)
        return {"label": spec.label, "ok": True, "wall_s": wall}
    except Exception:  # a failed run is reported and logged, the others go on
        spec.folder.parent.mkdir(parents=True, exist_ok=True)
        log = spec.folder.parent / f"{spec.folder.name}.failed.log"
        atomic_write_text(log, f"{spec.label}\n{traceback.format_exc()}")
        shutil.rmtree(scratch, ignore_errors=True)
        return {"label": spec.label, "ok": False, "log": str(log)}


def remove_scratch(out: Path) -> None:
    """Delete scratch folders of runs that never finished (interrupted or killed)."""
    for scratch in (out / "runs").glob("*/*/.*.tmp-*"):
        shutil.rmtree(scratch, ignore_errors=True)


def check_address(address: str) -> None:
    """Fail fast, in one line, when a Ray head is not reachable at host:port."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise UsageError(f"--address must be host:port of a Ray head (got {address!r})")
    try:
        with socket.create_connection((host, int(port)), timeout=3.0):
            pass
    except OSError as exc:
        raise UsageError(f"cannot reach a Ray cluster at {address} ({exc.strerror or exc})")\
            from None


def run_all(specs: list[RunSpec], workers: int, address: str | None,
            progress: bool = True) -> list[dict]:
    """Run the specs on Ray (a local cluster of `workers` CPUs unless `address` is given)."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import logging

    import ray
    from tqdm import tqdm

    if address:
        ray.init(address=address, logging_level=logging.ERROR, log_to_driver=False)
    else:
        ray.init(num_cpus=workers, include_dashboard=False, logging_level=logging.ERROR,
                 log_to_driver=False)
    # one process per run: libsumo holds one simulation per process; a worker killed (Ctrl-C
    # reaches the whole process group) fails its run instead of starting it again
    remote = ray.remote(num_cpus=1, max_calls=1, max_retries=0)(execute)
    results = []
    pending = [remote.remote(spec) for spec in specs]
    try:
        with tqdm(total=len(specs), desc="runs", unit="run", disable=not progress) as bar:
            while pending:
                # with a timeout, so that Python sees Ctrl-C between waits: a wait without one
                # blocks in Ray's C++ core, where the signal is never turned into an exception
                done, pending = ray.wait(pending, num_returns=1, timeout=0.5)
                if not done:
                    continue
                result = ray.get(done[0])
                results.append(result)
                bar.set_postfix_str(result["label"] + ("" if result["ok"] else " FAILED"))
                bar.update()
    except KeyboardInterrupt:
        # Ctrl-C reached Ray's own processes too (the whole process group): cancelling or
        # shutting down through a dying cluster can block for minutes, so neither is waited for
        threading.Thread(target=ray.shutdown, daemon=True).start()
        raise
    ray.shutdown()
    return results
