"""Collision forensics: one row per collision event that SUMO reported (`collisions.csv`),
with both vehicles' type, movement, who drove them, their speed, acceleration and last 3 s of
speed, where it happened and the conflict point of their two movements nearest to it; and the
summary `harl-aim collisions` prints over runs."""

from __future__ import annotations

import csv
import io
import re
from collections import Counter
from pathlib import Path

import numpy as np

from harl_aim.errors import UsageError
from harl_aim.metrics.recorder import Recorder
from harl_aim.scenario.build import Scenario
from harl_aim.scenario.demand import vehicle_id

COLUMNS = ("time_s", "kind", "where", "lane", "pos_m", "conflict_point", "point_distance_m",
           *(f"{side}_{name}" for side in ("collider", "victim")
             for name in ("id", "type", "movement", "movement_name", "driven_by",
                          "controller_state", "speed_m_s", "accel_m_s2", "speed_last_3s_m_s")))
"""`where` is junction (an internal lane of the intersection) or lane; `driven_by` is the
method for a CAV and `sumo` for an HV (SUMO's driver model); `controller_state` what the
controller had decided for the vehicle as of the step before (`Controller.describe`)."""


def movement_name(scenario: Scenario, m: int) -> str:
    mv = scenario.net.movements[m]
    return f"{mv.from_edge}>{mv.to_edge} ({mv.direction})"


def collision_rows(rec: Recorder, scenario: Scenario, method: str) -> list[dict[str, str]]:
    """One row per collision event of the run, in SUMO's order."""
    cp, demand = scenario.conflicts, scenario.demand
    rows = []
    for c, impact in zip(rec.collisions, rec.impacts):
        pair = (c.collider, c.victim)
        m = [int(demand.movement[k]) for k in pair]
        shared = np.flatnonzero(((cp.movements[:, 0] == m[0]) & (cp.movements[:, 1] == m[1]))
                                | ((cp.movements[:, 0] == m[1]) & (cp.movements[:, 1] == m[0])))
        point, distance = "", ""
        if len(shared) and not np.isnan(impact.xy).any():
            gap = np.linalg.norm(cp.xy[shared] - impact.xy.mean(axis=0), axis=1)
            point, distance = str(int(shared[gap.argmin()])), f"{gap.min():.2f}"
        row = {"time_s": f"{c.time:.2f}", "kind": c.kind,
               "where": "junction" if c.lane.startswith(":") else "lane", "lane": c.lane,
               "pos_m": f"{c.pos:.2f}", "conflict_point": point, "point_distance_m": distance}
        for j, (side, k) in enumerate(zip(("collider", "victim"), pair)):
            hv = bool(demand.is_hv[k])
            row |= {f"{side}_id": vehicle_id(k), f"{side}_type": "hv" if hv else "cav",
                    f"{side}_movement": str(m[j]),
                    f"{side}_movement_name": movement_name(scenario, m[j]),
                    f"{side}_driven_by": "sumo" if hv else method,
                    f"{side}_controller_state": impact.controller_state[j],
                    f"{side}_speed_m_s": f"{impact.speed[j]:.2f}",
                    f"{side}_accel_m_s2": f"{impact.accel[j]:.2f}",
                    f"{side}_speed_last_3s_m_s": " ".join(
                        f"{v:.2f}" for v in impact.speed_history[j] if not np.isnan(v))}
        rows.append(row)
    return rows


def collisions_csv(rows: list[dict[str, str]]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def read_collisions(run: Path) -> list[dict[str, str]]:
    path = Path(run) / "collisions.csv"
    if not path.is_file():
        raise UsageError(f"{path} does not exist (is {run} a folder of `harl-aim evaluate` or "
                         "of one run of `compare`?)")
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


STANDING_M_S = 0.5
"""An HV slower than this [m/s] at impact stood where it was hit."""


def cause(row: dict[str, str]) -> str:
    """The cause class of one event, from the controllers' states and the speeds at impact,
    where it can be told."""
    sides = [{key[len(side) + 1:]: value for key, value in row.items()
              if key.startswith(side + "_")} for side in ("collider", "victim")]
    states = [s["controller_state"] for s in sides]
    if not any(states):
        return "no reservation involved (neither vehicle had a controller state)"
    if any(st.startswith("entered without a grant") for st in states):
        return "entered without a grant"
    for s in sides:
        if s["type"] == "cav" and "every slot over" in s["controller_state"]:
            return "granted CAV still crossing after its slots (slowed, e.g. by its leader)"
    for s in sides:
        if s["type"] == "hv" and row["where"] == "junction" and \
                float(s["speed_m_s"] or "nan") < STANDING_M_S:
            return "HV standing in the junction (its driver yielded inside)"
    for s in sides:
        if s["type"] == "hv" and "every slot over" in s["controller_state"]:
            return "HV later than its interval"
    learned = [st for st in states if st.startswith("learned:")]
    if learned:  # the expected reservation table of the learned methods, at the last decision
        if any("table HOLD" in st for st in learned):
            return "learned CAV kept its slots by the HOLD rule while it clashed"
        if any("table unassigned" in st for st in learned):
            return "learned CAV drove on although the table left it unassigned"
        if any("clash" in st for st in learned):
            return "learned CAV assigned, but the table saw a clash with it"
        return "the table saw no clash (its slots missed this conflict)"
    if all("; slots " in st for st in states):
        return "both within their slots (zone or margin too small for this pair)"
    if any(st.startswith(("waiting", "not asked")) for st in states):
        return "a vehicle without a grant in the junction"
    return "not told"


TREND_M_S2 = 0.2
"""A mean acceleration over the last 3 s within this of 0 [m/s^2] is steady."""
HARD_BRAKE_M_S2 = 1.2
"""Braking harder than this [m/s^2] in some half-second is past what HARL's lower agents can
ask for (Table 1: -0.55 m/s per 0.5 s, plus the upper agent's span, which is never negative)."""


def motion(speeds: str, step: float = 0.1) -> str | None:
    """What a vehicle did over its last 3 s before impact, from `speed_last_3s_m_s` (one
    speed per `step` s): speeding up, steady, or slowing (and how hard at most); None when
    fewer than 1 s of speeds were kept."""
    v = np.array(speeds.split(), dtype=float)
    half = round(0.5 / step)
    if len(v) <= 2 * half:
        return None
    mean_accel = (v[-1] - v[0]) / (step * (len(v) - 1))
    if mean_accel > TREND_M_S2:
        return "speeding up"
    if mean_accel >= -TREND_M_S2:
        return "steady"
    hardest = -float(np.min(v[half:] - v[:-half])) / (half * step)
    return (f"slowing, at most {HARD_BRAKE_M_S2:g} m/s^2" if hardest <= HARD_BRAKE_M_S2
            else f"slowing, harder than {HARD_BRAKE_M_S2:g} m/s^2 in some half-second")


def summary_text(runs: list[Path]) -> str:
    """Counts by pair type, movement pair, conflict point and place, over the runs' events."""
    rows = [r for run in runs for r in read_collisions(run)]
    lines = [f"{len(rows)} collision events in {len(runs)} run(s)"]
    if not rows:
        return lines[0]
    counts = {
        "pair type": Counter("-".join(sorted((r["collider_type"], r["victim_type"])))
                             for r in rows),
        "movement pair": Counter(" x ".join(sorted((r["collider_movement_name"],
                                                    r["victim_movement_name"])))
                                 for r in rows),
        "conflict point": Counter(r["conflict_point"] or "none (no shared point)" for r in rows),
        "where (SUMO's kind)": Counter(f"{r['where']} ({r['kind']})" for r in rows),
        "driven by": Counter(" / ".join(sorted((r["collider_driven_by"], r["victim_driven_by"])))
                             for r in rows),
        # the controllers' states with their times and counts blanked, so that alike ones group
        "controller state (either vehicle)": Counter(
            re.sub(r"\d+(\.\d+)?", "#", r[f"{side}_controller_state"]) or "(none)"
            for r in rows for side in ("collider", "victim")),
        "cause (where it can be told)": Counter(cause(r) for r in rows),
        "what each CAV did in its last 3 s": Counter(
            motion(r[f"{side}_speed_last_3s_m_s"]) or "(under 1 s of speeds)"
            for r in rows for side in ("collider", "victim") if r[f"{side}_type"] == "cav")}
    for title, counter in counts.items():
        lines.append(f"\nby {title}:")
        lines += [f"  {n:5d}  {key}" for key, n in counter.most_common()]
    return "\n".join(lines)
