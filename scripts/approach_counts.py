"""How many vehicles of each approach a run's measured hour passed through the junction, and
their mean t_cross: what the means over all vehicles leave out, such as an approach that a
method starves (docs/results.md, "Who gets through").

    python scripts/approach_counts.py results/reproduce/hv0.8/runs/sumo-priority/flow900/seed1
    python scripts/approach_counts.py 'results/reproduce/hv0.8/runs/*/flow900/seed1'

Each argument is a run folder (one that `harl-aim evaluate` or `reproduce` wrote, with its
`vehicles.csv`), or a quoted pattern of them. One line per run: for each approach (the edge a
movement comes from), the measured vehicles that completed the 30 m window, and their mean
t_cross in seconds.
"""

from __future__ import annotations

import argparse
import csv
import glob
import sys
from collections import defaultdict
from pathlib import Path


def approach_counts(run: Path) -> dict[str, tuple[int, float]]:
    """Per approach: the measured vehicles that crossed the window, and their mean t_cross."""
    crossed: dict[str, list[float]] = defaultdict(list)
    with open(run / "vehicles.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["measured"] == "1" and row["t_cross_s"]:
                approach = row["movement_name"].split("_")[0]  # "S2C_0->C2N_0 straight"
                crossed[approach].append(float(row["t_cross_s"]))
    return {a: (len(t), sum(t) / len(t)) for a, t in sorted(crossed.items())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="run folders, or quoted patterns of them")
    args = p.parse_args(argv)
    runs = sorted({Path(r) for pattern in args.runs for r in (glob.glob(pattern) or [pattern])})
    missing = [r for r in runs if not (r / "vehicles.csv").is_file()]
    if missing:
        print(f"approach_counts: {missing[0]} holds no vehicles.csv (a run folder of "
              "`harl-aim evaluate` is needed)", file=sys.stderr)
        return 2
    for run in runs:
        try:
            counts = approach_counts(run)
        except (KeyError, ValueError, csv.Error) as e:
            print(f"approach_counts: {run / 'vehicles.csv'} is not a run's vehicles.csv "
                  f"(needs movement_name, t_cross_s and measured: {e})", file=sys.stderr)
            return 2
        total = sum(n for n, _ in counts.values())
        cells = ", ".join(f"{a} {n} ({t:.1f} s)" for a, (n, t) in counts.items())
        print(f"{run}: {total} vehicles; {cells or 'none crossed'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
