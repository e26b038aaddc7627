"""Summarize folders of sweeps (the AIM-safety grids of scripts/aim_safety_grid.sh and
scripts/aim_other_nets.sh, or any `harl-aim sweep` outputs) as markdown: one table per folder
of sweeps and HV share, a row per flow and method (mean ± 95 % CI over the seeds), the
controllers' own figures (e.g. harl-shield's interventions, the mean over seeds), the tail of
the crossing times (median, 99th percentile and longest t_cross of the measured vehicles of all
seeds together), then one line over every run below the folder (how many, how many collided,
how many deadlocked, the most collisions in one run).

    python scripts/aim_safety_report.py results/aim-safety [results/aim-other-nets]
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

COLUMNS = (("collisions_per_hour", "C [1/h]", 1), ("t_cross_mean", "t_cross [s]", 2),
           ("t_cross_std", "std_t [s]", 2), ("fuel_ml_per_vehicle", "F [ml/veh]", 2),
           ("throughput_veh_per_hour", "throughput [veh/h]", 0),
           ("deadlocked", "deadlocked [runs]", 0))


def _cell(row: dict[str, str], key: str, digits: int) -> str:
    value, ci = float(row[key]), float(row[f"{key}_ci95"])
    if key == "deadlocked":  # a count over the seeds, not a mean
        return f"{value * int(row['seeds']):.0f}"
    text = f"{value:.{digits}f}"
    return text if math.isnan(ci) else f"{text} ± {ci:.{digits}f}"


def tables(root: Path) -> str:
    """Per sweep folder (a flow, maybe on a net) and HV share, its rows."""
    groups: dict[tuple[str, float], list[dict[str, str]]] = {}
    for path in sorted(root.glob("**/sweep/hv*/flow*.csv")):
        # the sweep's --out below root, without a flowF folder of its own (the grid scripts
        # give each flow its sweep); "." for root itself
        out = path.parents[2].relative_to(root)
        where = str(out.parent if out.name.startswith("flow") else out)
        share = float(path.parent.name[2:])
        with path.open() as f:
            groups.setdefault((where, share), []).extend(csv.DictReader(f))
    out = []
    for (where, share), rows in sorted(groups.items()):
        seeds = sorted({r["seeds"] for r in rows})
        title = f"HV share {share:g}" + ("" if where == "." else f", `{where}`")
        out += [f"**{title}** (mean ± 95 % CI over {', '.join(seeds)} seed(s))", "",
                "| flow | method | " + " | ".join(c[1] for c in COLUMNS) + " |",
                "|---|---|" + "---|" * len(COLUMNS)]
        for r in sorted(rows, key=lambda r: float(r["flow_veh_per_lane_h"])):
            out.append(f"| {float(r['flow_veh_per_lane_h']):g} | {r['method']} | "
                       + " | ".join(_cell(r, k, d) for k, _, d in COLUMNS) + " |")
        out.append("")
    return "\n".join(out)


def controller_figures(root: Path) -> str:
    """Mean over seeds of every figure a controller added to metrics.json, per folder of seeds
    (runs/METHOD/flowF, whose seedS folders hold the runs)."""
    fields = {c[0] for c in COLUMNS} | {"method", "collisions", "t_cross_std", "backlog",
                                        "deadlock_start_s", "time_loss_mean", "vehicles_arrived",
                                        "vehicles_measured"}
    groups: dict[Path, list[dict[str, float]]] = {}
    for path in sorted(root.rglob("metrics.json")):
        metrics = json.loads(path.read_text())
        own = {k: v for k, v in metrics.items() if k not in fields}
        if own:
            groups.setdefault(path.parents[1].relative_to(root), []).append(own)
    lines = [f"- `{where}` ({len(rows)} runs): " + ", ".join(
        f"{k}={sum(r[k] for r in rows) / len(rows):.3g}" for k in rows[0])
        for where, rows in sorted(groups.items())]
    return "\n".join(lines)


def tails(root: Path) -> str:
    """Median, 99th percentile and longest t_cross [s] of the measured vehicles, all seeds of a
    folder (runs/METHOD/flowF) together: std_t alone does not tell a long tail."""
    groups: dict[Path, list[float]] = {}
    for path in sorted(root.rglob("vehicles.csv")):
        with path.open() as f:
            rows = csv.DictReader(f)
            if not {"t_cross_s", "measured"} <= set(rows.fieldnames or ()):
                raise ValueError(f"{path} is not a run's vehicles.csv (no t_cross_s, measured)")
            times = [float(r["t_cross_s"]) for r in rows if r["measured"] == "1"]
        groups.setdefault(path.parents[1].relative_to(root), []).extend(times)
    lines = []
    for where, times in sorted(groups.items()):
        if not times:
            lines.append(f"- `{where}`: no vehicle measured")
            continue
        times.sort()
        at = [times[min(len(times) - 1, int(q * len(times)))] for q in (0.5, 0.99)]
        lines.append(f"- `{where}` ({len(times)} vehicles): t_cross median {at[0]:.1f} s, "
                     f"99th percentile {at[1]:.1f} s, longest {times[-1]:.1f} s")
    return "\n".join(lines)


def runs_summary(root: Path) -> str:
    metrics = sorted(root.rglob("metrics.json"))
    data = [json.loads(p.read_text()) for p in metrics]
    collided = [p.parent for p, m in zip(metrics, data) if m["collisions"] > 0]
    locked = [p.parent for p, m in zip(metrics, data) if m["deadlocked"]]
    most = max((m["collisions"] for m in data), default=0)
    lines = [f"{len(data)} runs under `{root}`: {len(collided)} with a collision (most in one "
             f"run: {most}), {len(locked)} deadlocked."]
    lines += [f"- collided: `{p}`" for p in collided] + [f"- deadlocked: `{p}`" for p in locked]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: " + __doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    for root in map(Path, argv):
        if not root.is_dir():
            print(f"aim_safety_report: {root} is not a folder", file=sys.stderr)
            return 2
        try:
            tail = tails(root)
        except ValueError as exc:
            print(f"aim_safety_report: {exc}", file=sys.stderr)
            return 2
        print(tables(root))
        figures = controller_figures(root)
        if figures:
            print(figures + "\n")
        print(tail + "\n")
        print(runs_summary(root) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
