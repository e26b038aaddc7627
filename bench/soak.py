"""A long run under each method: 10 simulated hours at the paper's high flow (1200 veh/lane/h),
every vehicle through the whole stack (SUMO in-process, snapshots, metrics, the controller).
The process's resident memory is sampled at the end of every simulated hour; what counts is its
growth after the first hour, when every structure has reached its working size and only leaks
still grow. Each method runs in a process of its own (libsumo runs one simulation per
process), both at once.

    python bench/soak.py [--hours 10] [--methods reservation,harl]

Prints each method's RSS per hour and its growth, and on its last line the largest growth over
the methods, `rss_growth=<fraction>` (target: at most 0.05).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import tempfile
import time
from pathlib import Path

from harl_aim.scenario import FLOW_LEVELS

FLOW = FLOW_LEVELS["high"]
HV_SHARE = 0.5
SEED = 1
HOUR_S = 3600.0


def rss_mib() -> float:
    """Resident memory of this process now [MiB] (Linux's /proc)."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak(method: str, hours: float) -> dict:
    """Run `method` for `hours` simulated hours; RSS at the end of each hour."""
    from harl_aim.control import make_controller
    from harl_aim.evaluate import RunConfig, run_scenario
    from harl_aim.metrics import summarize
    from harl_aim.scenario import ScenarioConfig, build_scenario

    run = RunConfig(method=method, duration=hours * HOUR_S, warmup=0.0, seed=SEED)
    samples: list[float] = []

    def watch(snap) -> None:
        if snap.time >= (len(samples) + 1) * HOUR_S - 1e-6:
            samples.append(rss_mib())

    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        scenario = build_scenario(ScenarioConfig(flow=FLOW, hv_share=HV_SHARE), Path(tmp),
                                  end_time=run.end_time, seed=SEED)
        rec = run_scenario(scenario, make_controller(method), run, watch=watch)
    summary = summarize(rec, run.warmup, run.end_time)
    return {"method": method, "rss": samples, "wall_s": time.perf_counter() - started,
            "vehicles": summary.vehicles_measured, "collisions": summary.collisions}


def growth(samples: list[float]) -> float:
    """RSS growth from the end of the first hour to the end of the run (a fraction)."""
    return samples[-1] / samples[0] - 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=10.0,
                        help="simulated hours per method, at least 2 (default 10)")
    parser.add_argument("--methods", default="reservation,harl",
                        help="comma-separated methods (default reservation,harl)")
    args = parser.parse_args()
    if args.hours < 2:
        parser.error(f"--hours must be at least 2, the first hour and one after it "
                     f"(got {args.hours:g})")
    methods = [m for m in args.methods.split(",") if m]
    with mp.get_context("spawn").Pool(len(methods)) as pool:
        results = pool.starmap(soak, [(m, args.hours) for m in methods])
    worst = 0.0
    for r in results:
        g = growth(r["rss"])
        worst = max(worst, g)
        hourly = " ".join(f"{x:.0f}" for x in r["rss"])
        print(f"{r['method']}: {args.hours:g} h at {FLOW:g} veh/lane/h, HV share {HV_SHARE:g}, "
              f"in {r['wall_s']:.0f} s wall; {r['vehicles']} vehicles measured, "
              f"{r['collisions']} collisions; RSS per hour [MiB]: {hourly}; growth after "
              f"hour 1: {100 * g:+.1f} %")
    print(f"rss_growth={worst:.4f}")


if __name__ == "__main__":
    main()
