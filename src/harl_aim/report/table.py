"""The metrics table in the paper's layout (method | C | t_cross | std_t | F) plus our extras."""

from __future__ import annotations

from harl_aim.metrics.aggregate import Summary

COLUMNS = (
    ("C [1/h]", "collisions_per_hour", "{:.1f}"),
    ("t_cross [s]", "t_cross_mean", "{:.2f}"),
    ("std_t [s]", "t_cross_std", "{:.2f}"),
    ("F [ml/veh]", "fuel_ml_per_vehicle", "{:.2f}"),
    ("throughput [veh/h]", "throughput_veh_per_hour", "{:.0f}"),
    ("time loss [s]", "time_loss_mean", "{:.2f}"),
    ("backlog [veh]", "backlog", "{:d}"),
    ("deadlocked [runs]", "deadlocked", "{:d}"),
)
COUNTED = frozenset({"deadlocked"})
"""Columns summed over seeds (how many runs), not averaged."""


def markdown_table(rows: list[tuple[str, Summary]]) -> str:
    header = ["method", *(name for name, _, _ in COLUMNS)]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for method, s in rows:
        cells = [fmt.format(getattr(s, attr)) for _, attr, fmt in COLUMNS]
        lines.append("| " + " | ".join([method, *cells]) + " |")
    return "\n".join(lines)
