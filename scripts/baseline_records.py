"""Per-vehicle evidence behind the comparison tables: for each method and flow, pooled over
seeds, the t_cross quantiles, the share of measured vehicles that were held in the window
(t_cross over twice the window's free-flow time) and the insertion backlog at the end.

    python scripts/baseline_records.py results/baselines
"""

from __future__ import annotations

import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from harl_aim.scenario import WINDOW_START_M


def main(out: Path) -> None:
    pooled: dict[tuple[float, str], dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for metrics_file in sorted(out.glob("runs/*/flow*/seed*/metrics.json")):
        run = metrics_file.parent
        method = json.loads(metrics_file.read_text())["method"]
        flow = json.loads((run / "config.json").read_text())["scenario"]["flow"]
        rows = [r for r in csv.DictReader((run / "vehicles.csv").open()) if r["measured"] == "1"]
        t = np.array([float(r["t_cross_s"]) for r in rows])
        pooled[(flow, method)]["t"].extend(t.tolist())
        pooled[(flow, method)]["backlog"].append(json.loads(metrics_file.read_text())["backlog"])
    free_flow = (WINDOW_START_M + 20.8) / 15.0  # straight movement of the default junction [s]
    print("| flow | method | vehicles | t_cross p50 [s] | p90 [s] | held (> 2x free flow) "
          "| backlog at end (mean) |")
    print("|---|---|---|---|---|---|---|")
    for (flow, method), data in sorted(pooled.items()):
        t = np.array(data["t"])
        print(f"| {flow:g} | {method} | {len(t)} | {np.median(t):.1f} | "
              f"{np.quantile(t, 0.9):.1f} | {np.mean(t > 2 * free_flow):.0%} | "
              f"{np.mean(data['backlog']):.0f} |")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "results/baselines"))
