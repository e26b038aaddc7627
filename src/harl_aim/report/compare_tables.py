"""Tables of a comparison, one per flow, in the paper's layout (method | C | t_cross | std_t | F)
plus throughput, time loss and backlog; each cell the mean over seeds with its 95 % CI.
Drawn only from the saved metrics.json of each run."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from harl_aim.io import atomic_write_text
from harl_aim.report.stats import mean_ci
from harl_aim.report.table import COLUMNS, COUNTED


def collect(runs: list[tuple[str, float, int, Path]]) -> dict[float, dict[str, list[dict]]]:
    """flow -> method -> the metrics of each seed, read from each run's metrics.json."""
    out: dict[float, dict[str, list[dict]]] = {}
    for method, flow, _seed, folder in runs:
        metrics = json.loads((folder / "metrics.json").read_text())
        out.setdefault(flow, {}).setdefault(method, []).append(metrics)
    return out


def cells(rows: list[dict]) -> list[tuple[float, float]]:
    """(value, half-width of its 95 % CI) per column: a mean over seeds, or a count (no CI)."""
    return [(float(sum(r[attr] for r in rows)), math.nan) if attr in COUNTED
            else mean_ci([r[attr] for r in rows]) for _, attr, _ in COLUMNS]


def fmt_cell(mean: float, half: float, fmt: str, pm: str) -> str:
    """A mean and its 95 % interval. Every quantity of the tables is at least 0, so an interval
    that would reach below 0 is cut there (the cut interval covers the true mean as often as
    the whole one) and written as its ends, `m (0 to hi)`, instead of `m ± h`."""
    f = fmt.replace(":d", ":.0f")
    text = f.format(mean) if mean == mean else "n/a"
    if half != half:
        return text
    if mean - half < 0:
        return f"{text} (0 to {f.format(mean + half)})"
    return f"{text}{pm}{f.format(half)}"


SHIELD = (("shield interventions", "shield_interventions_per_cav", "{:.1f}", "per CAV"),
          ("speed overridden", "shield_overridden_s_per_cav", "{:.1f}", "s per CAV"))
"""What only a method with a safety layer reports (docs/metrics.md): a line under its table."""


def shield_notes(by_method: dict[str, list[dict]]) -> list[str]:
    """A line per method whose every run reports its shield's work, for under a table:
    interventions and seconds overridden per CAV, mean and 95 % interval over the seeds."""
    notes = []
    for method, rows in by_method.items():
        if rows and all(attr in r for r in rows for _, attr, _, _ in SHIELD):
            parts = [f"{name} {fmt_cell(*mean_ci([r[attr] for r in rows]), fmt, ' ± ')} {unit}"
                     for name, attr, fmt, unit in SHIELD]
            notes.append(f"`{method}`: " + "; ".join(parts) + ".")
    return notes


def with_notes(table: list[str], by_method: dict[str, list[dict]]) -> str:
    """A Markdown table's lines, then its shield notes after an empty line, if there are any."""
    notes = shield_notes(by_method)
    return "\n".join([*table, *(["", *notes] if notes else [])]) + "\n"


def over_seeds(n_seeds: int) -> str:
    """What a table's figures are, for its title."""
    return (f"mean ± 95 % CI over {n_seeds} seeds" if n_seeds > 1
            else "one seed (no interval)")


def arrivals(flow: float, demand: Path | None) -> str:
    """What the runs of a table arrived by, for its title."""
    return f"Demand {demand}" if demand else f"Flow {flow:g} veh/lane/h"


def markdown(flow: float, by_method: dict[str, list[dict]], n_seeds: int,
             demand: Path | None = None) -> str:
    header = ["method", *(name for name, _, _ in COLUMNS)]
    lines = [f"{arrivals(flow, demand)}, {over_seeds(n_seeds)}", "",
             "| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for method, rows in by_method.items():
        row = [fmt_cell(m, h, fmt, " ± ") for (m, h), (_, _, fmt) in zip(cells(rows), COLUMNS)]
        lines.append("| " + " | ".join([method, *row]) + " |")
    return with_notes(lines, by_method)


def csv_text(flow: float, by_method: dict[str, list[dict]], demand: Path | None = None) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["demand" if demand else "flow_veh_per_lane_h", "method", "seeds",
                *(x for _, attr, _ in COLUMNS for x in (attr, f"{attr}_ci95"))])
    for method, rows in by_method.items():
        w.writerow([str(demand) if demand else f"{flow:g}", method, len(rows),
                    *(f"{v:.6g}" for pair in cells(rows) for v in pair)])
    return out.getvalue()


def latex(flow: float, by_method: dict[str, list[dict]], n_seeds: int,
          demand: Path | None = None) -> str:
    names = {"C [1/h]": "$C$ [1/h]", "t_cross [s]": "$t_{cross}$ [s]",
             "std_t [s]": "$std_t$ [s]", "F [ml/veh]": "$F$ [ml/veh]"}
    head = " & ".join(["Method", *(names.get(n, n) for n, _, _ in COLUMNS)])
    body = []
    for method, rows in by_method.items():
        row = [fmt_cell(m, h, fmt, r" $\pm$ ")
               for (m, h), (_, _, fmt) in zip(cells(rows), COLUMNS)]
        body.append(" & ".join([method.replace("_", r"\_"), *row]) + r" \\")
    title = arrivals(flow, demand).replace("_", r"\_")
    what = over_seeds(n_seeds).replace("±", r"$\pm$").replace(" %", r"\,\%")
    return "\n".join([
        r"\begin{table}[h]", r"\centering",
        rf"\caption{{{title}, {what}}}",
        r"\begin{tabular}{l" + "c" * len(COLUMNS) + "}", r"\toprule", head + r" \\",
        r"\midrule", *body, r"\bottomrule", r"\end{tabular}", r"\end{table}", ""])


def write_tables(folder: Path, results: dict[float, dict[str, list[dict]]],
                 n_seeds: int, demand: Path | None = None) -> list[Path]:
    """Write flow<F>.md/.csv/.tex for every flow into `folder` (demand.* for the runs of a
    demand file); returns the Markdown paths."""
    written = []
    for flow, by_method in sorted(results.items()):
        stem = folder / ("demand" if demand else f"flow{flow:g}")
        atomic_write_text(stem.with_suffix(".md"), markdown(flow, by_method, n_seeds, demand))
        atomic_write_text(stem.with_suffix(".csv"), csv_text(flow, by_method, demand))
        atomic_write_text(stem.with_suffix(".tex"), latex(flow, by_method, n_seeds, demand))
        written.append(stem.with_suffix(".md"))
    return written
