"""Summarize the AIM-safety grids (scripts/aim_safety_grid.sh, scripts/aim_other_nets.sh) as
markdown: per flow and HV share the sweep's table, then one line over every run (how many, how
many collided, how many deadlocked, the most collisions in one run).

    python scripts/aim_safety_report.py results/aim-safety [results/aim-other-nets]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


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


def tables(root: Path) -> str:
    out = []
    for md in sorted(root.glob("**/sweep/hv*/flow*.md"),
                     key=lambda p: (str(p.parents[2]), float(p.parent.name[2:]))):
        where = md.parents[2].relative_to(root)
        out.append(f"**{where}, HV share {md.parent.name[2:]}**: "
                   + md.read_text().strip().split("\n", 1)[0] + "\n")
        out.append(md.read_text().strip().split("\n", 1)[1].strip() + "\n")
    return "\n".join(out)


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    for root in map(Path, argv):
        if not root.is_dir():
            print(f"aim_safety_report: {root} is not a folder", file=sys.stderr)
            return 2
        print(tables(root))
        print(runs_summary(root) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
