"""Seeded demand: Poisson arrivals on every incoming lane, a movement and a type per vehicle;
or, from a user's demand file, Poisson arrivals at each turn's own flow."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harl_aim.errors import UsageError
from harl_aim.scenario.netfile import NetFile


@dataclass(frozen=True)
class Demand:
    """Every vehicle of a run, sorted by departure; vehicle k has SUMO id `vehicle_id(k)`."""

    depart: np.ndarray
    """(V,) scheduled departure [s]."""
    movement: np.ndarray
    """(V,) movement index."""
    is_hv: np.ndarray
    """(V,) True for a human-driven vehicle, False for a CAV."""

    def __len__(self) -> int:
        return len(self.depart)


def vehicle_id(k: int) -> str:
    return f"v{k}"


def vehicle_index(vid: str) -> int:
    """Inverse of `vehicle_id`, cheap enough for the per-step path."""
    return int(vid[1:])


def lane_choices(net: NetFile, turn_share: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per incoming lane: its movements and the probability of each.

    Turning movements share `turn_share` equally, straight ones the rest; a lane that has only
    one kind sends all its vehicles there.
    """
    out = {}
    for lane in sorted({m.from_lane for m in net.movements}):
        ms = [m for m in net.movements if m.from_lane == lane]
        straight = np.array([m.direction == "s" for m in ms])
        n_s, n_t = int(straight.sum()), int((~straight).sum())
        if n_s == 0 or n_t == 0:
            p = np.full(len(ms), 1.0 / len(ms))
        else:
            p = np.where(straight, (1 - turn_share) / n_s, turn_share / n_t)
        out[lane] = (np.array([m.index for m in ms]), p)
    return out


def poisson_demand(net: NetFile, flow: float, hv_share: float, turn_share: float,
                   end_time: float, seed: int) -> Demand:
    """Arrivals with exponential gaps of mean 3600/flow s on each incoming lane until end_time."""
    rng = np.random.default_rng(seed)
    rate = flow / 3600.0
    departs, moves = [], []
    for _lane, (movements, p) in lane_choices(net, turn_share).items():
        # draw enough gaps in one go; the expected count plus a wide margin
        n = int(rate * end_time + 10 * np.sqrt(rate * end_time + 1) + 10)
        times = np.cumsum(rng.exponential(1.0 / rate, size=n))
        times = times[times < end_time]
        departs.append(times)
        moves.append(rng.choice(movements, size=len(times), p=p))
    depart = np.concatenate(departs)
    movement = np.concatenate(moves)
    order = np.argsort(depart, kind="stable")
    is_hv = rng.random(len(depart)) < hv_share
    return Demand(depart[order], movement[order], is_hv)


@dataclass(frozen=True)
class DemandRow:
    """One line of a demand file: a flow from an incoming edge to an outgoing edge."""

    from_edge: str
    to_edge: str
    flow: float
    """[veh/h] over all the lanes that make this turn."""
    hv_share: float | None
    """None: the run's --hv-share."""


DEMAND_COLUMNS = ("from", "to", "flow")
"""The columns a demand file must have; `hv_share` may be added (docs/metrics.md, "Demand
files")."""


def read_demand_file(path: str | Path) -> tuple[DemandRow, ...]:
    """The rows of a demand CSV (columns from, to, flow [veh/h], and optionally hv_share); a
    file that is missing, empty or malformed raises UsageError saying which line and why."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"demand file not found: {path}")
    try:
        lines = list(csv.DictReader(io.StringIO(path.read_text(encoding="utf-8"))))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise UsageError(f"demand file {path} is not a CSV file ({exc})") from None
    header = set(lines[0]) if lines else set()
    if not lines or not set(DEMAND_COLUMNS) <= header:
        raise UsageError(f"demand file {path} needs a header with columns "
                         f"{', '.join(DEMAND_COLUMNS)} (optionally hv_share) and one row per "
                         "turn, e.g. 'W2C,C2E,600'")
    rows, seen = [], set()
    for n, line in enumerate(lines, start=2):
        where = f"demand file {path}, line {n}"
        try:
            flow = float(line["flow"])
            share = line.get("hv_share")
            hv = float(share) if share not in (None, "") else None
        except (TypeError, ValueError):
            raise UsageError(f"{where}: flow and hv_share must be numbers "
                             f"(got {line.get('flow')!r}, {line.get('hv_share')!r})") from None
        if not (0.0 <= flow <= 10_000.0 and math.isfinite(flow)):
            raise UsageError(f"{where}: flow must be in [0, 10000] veh/h (got {flow:g})")
        if hv is not None and not 0.0 <= hv <= 1.0:
            raise UsageError(f"{where}: hv_share must be in [0, 1] (got {hv:g})")
        key = (str(line["from"]).strip(), str(line["to"]).strip())
        if key in seen:
            raise UsageError(f"{where}: the turn {key[0]} -> {key[1]} is given twice")
        seen.add(key)
        rows.append(DemandRow(key[0], key[1], flow, hv))
    return tuple(rows)


def file_demand(net: NetFile, rows: tuple[DemandRow, ...], hv_share: float, end_time: float,
                seed: int) -> Demand:
    """Poisson arrivals for each turn of a demand file at its own flow, each arrival on one of
    the lanes that make the turn (uniformly), HV or CAV by the row's share (else `hv_share`);
    a turn the net does not have raises UsageError naming the ones it has."""
    rng = np.random.default_rng(seed)
    turns: dict[tuple[str, str], list[int]] = {}
    for m in net.movements:
        turns.setdefault((m.from_edge, m.to_edge), []).append(m.index)
    departs, moves, hvs = [], [], []
    for row in rows:
        movements = turns.get((row.from_edge, row.to_edge))
        if movements is None:
            known = ", ".join(f"{a}->{b}" for a, b in sorted(turns))
            raise UsageError(f"the demand file's turn {row.from_edge} -> {row.to_edge} is not "
                             f"a turn of this net; its turns: {known}")
        if row.flow == 0:
            continue
        rate = row.flow / 3600.0
        n = int(rate * end_time + 10 * np.sqrt(rate * end_time + 1) + 10)
        times = np.cumsum(rng.exponential(1.0 / rate, size=n))
        times = times[times < end_time]
        departs.append(times)
        moves.append(rng.choice(np.array(movements), size=len(times)))
        share = hv_share if row.hv_share is None else row.hv_share
        hvs.append(rng.random(len(times)) < share)
    if not departs:
        raise UsageError("the demand file asks for no vehicles (every flow is 0)")
    depart = np.concatenate(departs)
    order = np.argsort(depart, kind="stable")
    return Demand(depart[order], np.concatenate(moves)[order], np.concatenate(hvs)[order])
