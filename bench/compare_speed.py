"""Speed-up of `harl-aim compare` from 1 to 2 Ray workers on the same small grid (fresh output
folders, so every run is simulated); the last line is `speedup=<wall 1 worker / wall 2>`."""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from harl_aim.evaluate import RunConfig
from harl_aim.experiments import runner
from harl_aim.experiments.grid import GridConfig

METHODS = ("fixed-time", "lqf")
FLOW = 900.0


def grid(out: Path, seeds: int, duration: float) -> list[runner.RunSpec]:
    return GridConfig(methods=METHODS, flows=(FLOW,), seeds=seeds,
                      run=RunConfig(duration=duration)).specs(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seeds", type=int, default=4, help="seeds per method (default 4)")
    p.add_argument("--duration", type=float, default=600.0, help="measured time per run [s]")
    args = p.parse_args()
    walls = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory(prefix="compare_speed_") as tmp:
            specs = grid(Path(tmp), args.seeds, args.duration)
            started = time.perf_counter()
            results = runner.run_all(specs, workers, None, progress=False)
            walls[workers] = time.perf_counter() - started
            assert all(r["ok"] for r in results), results
        print(f"{len(specs)} runs ({', '.join(METHODS)} at {FLOW:g} veh/lane/h, "
              f"{args.duration:g} s + warm-up each) with {workers} worker(s): "
              f"{walls[workers]:.1f} s wall", flush=True)
    print(f"speedup={walls[1] / walls[2]:.2f}")


if __name__ == "__main__":
    main()
