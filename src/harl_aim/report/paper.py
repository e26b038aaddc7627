"""The paper's Tables 4-6 (C, t_cross, std_t, F at 450, 900 and 1200 veh/lane/h), as printed
in its text, and tables that put our measured figures beside them.

Source: the HARL paper, section "Results and Analysis", Tables 4 (low), 5 (medium) and 6
(high flow). C is the paper's N_col, collisions per hour. The paper has no `reservation` row.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from harl_aim.io import atomic_write_text
from harl_aim.report.compare_tables import cells, fmt_cell, over_seeds, with_notes
from harl_aim.report.table import COLUMNS

# flow -> method -> (C [1/h], t_cross [s], std_t [s], F [ml/veh])
PAPER: dict[float, dict[str, tuple[float, float, float, float]]] = {
    450.0: {"fixed-time": (0, 46.97, 48.24, 59.34), "lqf": (0, 13.80, 9.64, 19.81),
            "fcfs-vtl": (0, 43.86, 45.0, 52.93), "fcfs-vtl-platoon": (0, 48.21, 44.05, 58.35),
            "sac": (185, 8.10, 0.90, 8.02), "harl": (0, 6.57, 1.89, 11.11)},
    900.0: {"fixed-time": (0, 35.44, 48.80, 45.13), "lqf": (0, 15.67, 8.96, 22.14),
            "fcfs-vtl": (0, 42.18, 38.97, 51.94), "fcfs-vtl-platoon": (0, 54.28, 64.72, 80.00),
            "sac": (688, 8.34, 1.39, 9.11), "harl": (0, 10.44, 15.15, 21.67)},
    1200.0: {"fixed-time": (0, 33.79, 49.99, 43.43), "lqf": (0, 19.33, 10.24, 26.10),
             "fcfs-vtl": (0, 45.82, 49.48, 57.42), "fcfs-vtl-platoon": (0, 51.10, 69.08, 67.74),
             "sac": (996, 8.01, 0.93, 8.37), "harl": (11, 8.69, 7.28, 16.23)},
}
TABLE_OF_FLOW = {450.0: 4, 900.0: 5, 1200.0: 6}


def paper_metrics() -> dict[float, dict[str, dict[str, float]]]:
    """The paper's figures by flow, method and our metric names (for the bars' marks)."""
    names = ("collisions_per_hour", "t_cross_mean", "t_cross_std", "fuel_ml_per_vehicle")
    return {flow: {m: dict(zip(names, row)) for m, row in by.items()}
            for flow, by in PAPER.items()}
PAPER_COLUMNS = 4
"""The paper reports the first four of our COLUMNS: C, t_cross, std_t, F."""


def _paper_cells(flow: float, method: str) -> list[str]:
    row = PAPER.get(flow, {}).get(method)
    if row is None:
        return ["-"] * PAPER_COLUMNS
    return [fmt.format(v) for v, (_, _, fmt) in zip(row, COLUMNS[:PAPER_COLUMNS])]


def _title(flow: float, n_seeds: int, hv_share: float) -> str:
    table = TABLE_OF_FLOW.get(flow)
    which = f"the paper's Table {table}" if table else "no table of the paper"
    return f"Flow {flow:g} veh/lane/h, HV share {hv_share:g} ({which}); ours: {over_seeds(n_seeds)}"


def _header() -> list[str]:
    paired = [f"{name} {who}" for name, _, _ in COLUMNS[:PAPER_COLUMNS]
              for who in ("paper", "ours")]
    return ["method", *paired, *(name for name, _, _ in COLUMNS[PAPER_COLUMNS:])]


def _row(flow: float, method: str, rows: list[dict], pm: str) -> list[str]:
    ours = [fmt_cell(m, h, fmt, pm) for (m, h), (_, _, fmt) in zip(cells(rows), COLUMNS)]
    paper = _paper_cells(flow, method)
    paired = [x for pair in zip(paper, ours[:PAPER_COLUMNS]) for x in pair]
    return [method, *paired, *ours[PAPER_COLUMNS:]]


def markdown(flow: float, by_method: dict[str, list[dict]], n_seeds: int,
             hv_share: float) -> str:
    header = _header()
    lines = [_title(flow, n_seeds, hv_share), "", "| " + " | ".join(header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(_row(flow, m, rows, " ± ")) + " |"
              for m, rows in by_method.items()]
    return with_notes(lines, by_method)


def csv_text(flow: float, by_method: dict[str, list[dict]], hv_share: float) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["flow_veh_per_lane_h", "hv_share", "method", "seeds",
                *(f"paper_{attr}" for _, attr, _ in COLUMNS[:PAPER_COLUMNS]),
                *(x for _, attr, _ in COLUMNS for x in (attr, f"{attr}_ci95"))])
    for method, rows in by_method.items():
        paper = PAPER.get(flow, {}).get(method)
        w.writerow([f"{flow:g}", f"{hv_share:g}", method, len(rows),
                    *([f"{v:g}" for v in paper] if paper else [""] * PAPER_COLUMNS),
                    *(f"{v:.6g}" for pair in cells(rows) for v in pair)])
    return out.getvalue()


def latex(flow: float, by_method: dict[str, list[dict]], n_seeds: int, hv_share: float) -> str:
    head = " & ".join(h.replace("_", r"\_") for h in _header())
    body = [" & ".join(c.replace("_", r"\_") for c in _row(flow, m, rows, r" $\pm$ ")) + r" \\"
            for m, rows in by_method.items()]
    return "\n".join([
        r"\begin{table}[h]", r"\centering", rf"\caption{{{_title(flow, n_seeds, hv_share)}}}"
        .replace("%", r"\%").replace("±", r"$\pm$"),
        r"\begin{tabular}{l" + "c" * (len(_header()) - 1) + "}", r"\toprule", head + r" \\",
        r"\midrule", *body, r"\bottomrule", r"\end{tabular}", r"\end{table}", ""])


def write_paper_tables(folder: Path, results: dict[float, dict[str, list[dict]]], n_seeds: int,
                       hv_share: float) -> list[Path]:
    """paper_flow<F>.md/.csv/.tex per flow, ours beside the paper's; returns the .md paths."""
    written = []
    for flow, by_method in sorted(results.items()):
        stem = folder / f"paper_flow{flow:g}"
        atomic_write_text(stem.with_suffix(".md"), markdown(flow, by_method, n_seeds, hv_share))
        atomic_write_text(stem.with_suffix(".csv"), csv_text(flow, by_method, hv_share))
        atomic_write_text(stem.with_suffix(".tex"), latex(flow, by_method, n_seeds, hv_share))
        written.append(stem.with_suffix(".md"))
    return written
