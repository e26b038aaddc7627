"""How many vehicles of each approach a run's measured hour passed through the junction, and
their mean t_cross: what the means over all vehicles leave out, such as an approach that a
method starves (docs/results.md, "Who gets through"; `reproduce` writes the same counts as
tables, from `harl_aim.report.approaches`).

    python scripts/approach_counts.py results/reproduce/hv0.8/runs/sumo-priority/flow900/seed1
    python scripts/approach_counts.py 'results/reproduce/hv0.8/runs/*/flow900/seed1'
    python scripts/approach_counts.py --pool 'results/reproduce/hv0.2/runs/harl/flow450/seed*'
    python scripts/approach_counts.py --by lane 'results/reproduce/hv0.8/runs/*/flow900/seed1'

Each argument is a run folder (one that `harl-aim evaluate` or `reproduce` wrote, with its
`vehicles.csv`), or a quoted pattern of them. One line per run: for each approach (the edge a
movement comes from), the measured vehicles that completed the 30 m window, and their mean
t_cross in seconds. With `--pool`, one line more for all the runs together: per approach, the
mean number of vehicles per run and the mean t_cross of all of them. Set beside another
method's, it says whether a higher mean over all vehicles is slower crossings or only more
vehicles of a slow approach getting through. `--by lane` or `--by movement` counts per
entrance lane or per movement instead: a lane where a left turn waits for its gap holds up the
straight movement behind it.
"""

from __future__ import annotations

import argparse
import csv
import glob
import sys
from pathlib import Path

from harl_aim.report.approaches import GROUPS, crossings, pooled


def _line(counts: dict[str, tuple[float, float]], count: str = "{:d}") -> str:
    cells = ", ".join(f"{a} {count.format(n)} ({t:.1f} s)" for a, (n, t) in counts.items())
    return f"{count.format(sum(n for n, _ in counts.values()))} vehicles; " \
        f"{cells or 'none crossed'}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="run folders, or quoted patterns of them")
    p.add_argument("--pool", action="store_true",
                   help="a last line over all the runs: vehicles per run, mean t_cross")
    p.add_argument("--by", choices=sorted(GROUPS), default="approach",
                   help="count per approach (the entrance edge; default), entrance lane or "
                        "movement")
    args = p.parse_args(argv)
    runs = sorted({Path(r) for pattern in args.runs for r in (glob.glob(pattern) or [pattern])})
    missing = [r for r in runs if not (r / "vehicles.csv").is_file()]
    if missing:
        print(f"approach_counts: {missing[0]} holds no vehicles.csv (a run folder of "
              "`harl-aim evaluate` is needed)", file=sys.stderr)
        return 2
    lines, per_run = [], []
    for run in runs:
        try:
            crossed = crossings(run, args.by)
        except (KeyError, ValueError, csv.Error) as e:
            print(f"approach_counts: {run / 'vehicles.csv'} is not a run's vehicles.csv "
                  f"(needs movement_name, t_cross_s and measured: {e})", file=sys.stderr)
            return 2
        lines.append(f"{run}: " + _line({a: (len(t), sum(t) / len(t))
                                          for a, t in sorted(crossed.items())}))
        per_run.append(crossed)
    if args.pool:
        lines.append(f"{len(runs)} runs, per run: " + _line(pooled(per_run), "{:.1f}"))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # it only reads: one line, nothing to undo
        print("approach_counts: interrupted", file=sys.stderr)
        sys.exit(130)
