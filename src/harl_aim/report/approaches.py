"""Who gets through: per approach (the edge a movement comes from), the measured vehicles of a
run that completed the 30 m window and their t_cross, read from the run's vehicles.csv.

The tables' means are over the vehicles that crossed, so they say nothing of an approach that
crossed nothing, and a method that passes more vehicles of a slow approach (a minor road that
waited for a gap) has the higher mean even where each approach crossed faster under it. These
tables say which it is. `crossings` can also group by entrance lane or by movement, for a
lane that one turn holds up (a left turn waiting for a gap on a lane it shares with the
straight movement)."""

from __future__ import annotations

import csv
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

from harl_aim.io import atomic_write_text
from harl_aim.report.compare_tables import arrivals


def approach(movement_name: str) -> str:
    """The entrance edge of a movement named as vehicles.csv names it: `W2C_1->C2N_1 left`
    is `W2C` (a lane is its edge's id, an underscore and its index)."""
    return movement_name.split("->")[0].rsplit("_", 1)[0]


def entrance_lane(movement_name: str) -> str:
    """The lane a movement named as vehicles.csv names it comes from: `W2C_1->C2N_1 left` is
    `W2C_1`."""
    return movement_name.split("->")[0]


GROUPS: dict[str, Callable[[str], str]] = {
    "approach": approach, "lane": entrance_lane, "movement": lambda name: name}
"""What `crossings` can group by: a movement's name as vehicles.csv gives it, to its group's."""


def crossings(run: Path, by: str = "approach") -> dict[str, list[float]]:
    """Per approach (or per `GROUPS[by]`): the t_cross [s] of each measured vehicle of the run
    that crossed the window. Raises KeyError, ValueError or csv.Error on a file that is not a
    vehicles.csv."""
    group = GROUPS[by]
    crossed: dict[str, list[float]] = defaultdict(list)
    with open(run / "vehicles.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["measured"] == "1" and row["t_cross_s"]:
                crossed[group(row["movement_name"])].append(float(row["t_cross_s"]))
    return crossed


def pooled(runs: list[dict[str, list[float]]]) -> dict[str, tuple[float, float]]:
    """Per group (approach), over the runs' `crossings`: the vehicles that crossed per run,
    and the mean t_cross [s] of all of them."""
    every: dict[str, list[float]] = defaultdict(list)
    for crossed in runs:
        for a, t in crossed.items():
            every[a] += t
    return {a: (len(t) / len(runs), sum(t) / len(t)) for a, t in sorted(every.items())}


def markdown(title: str, by_method: dict[str, list[Path]]) -> str:
    """One row per method, one column per approach that any method passed, and one for all
    of them: the vehicles per run (to a tenth when over several runs) and, in brackets, their
    mean t_cross [s]."""
    counts = {m: pooled([crossings(r) for r in runs]) for m, runs in by_method.items()}
    columns = sorted({a for c in counts.values() for a in c})
    n = ".0f" if all(len(runs) == 1 for runs in by_method.values()) else ".1f"

    def cell(vehicles: float, t: float) -> str:
        return f"{vehicles:{n}} ({t:.1f})" if vehicles else "0"

    lines = [title, "", "| " + " | ".join(["method", *columns, "all"]) + " |",
             "|" + "---|" * (len(columns) + 2)]
    for m, c in counts.items():
        n_all = sum(v for v, _ in c.values())
        row = [cell(*c[a]) if a in c else "0" for a in columns]
        row.append(cell(n_all, sum(v * t for v, t in c.values()) / n_all) if n_all else "0")
        lines.append(f"| {m} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def write_approach_tables(folder: Path, runs: list[tuple[str, float, int, Path]],
                          n_seeds: int, hv_share: float | None = None,
                          demand: Path | None = None) -> list[Path]:
    """approaches_flow<F>.md (approaches_demand.md for the runs of a demand file) in `folder`
    for each flow of `runs` ((method, flow, seed, folder), as `complete_runs` gives them);
    their paths."""
    by_flow: dict[float, dict[str, list[Path]]] = {}
    for method, flow, _seed, run in runs:
        by_flow.setdefault(flow, {}).setdefault(method, []).append(run)
    share = "" if hv_share is None else f", HV share {hv_share:g}"
    paths = []
    for flow, by_method in sorted(by_flow.items()):
        title = (f"Who gets through: {arrivals(flow, demand)}{share}, per approach the "
                 f"vehicles per run that crossed the window and, in brackets, their mean "
                 f"t_cross [s], over {n_seeds} seed{'s' if n_seeds > 1 else ''}")
        path = folder / ("approaches_demand.md" if demand else f"approaches_flow{flow:g}.md")
        atomic_write_text(path, markdown(title, by_method))
        paths.append(path)
    return paths
