"""Seeded demand: Poisson arrivals on every incoming lane, a movement and a type per vehicle;
or, from a user's demand file, arrivals at each turn's own flow: a CSV of Poisson flows per
turn, or a SUMO route file whose `<flow>`s, `<vehicle>`s and `<trip>`s keep their own timing."""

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


SPACINGS = ("poisson", "even", "bernoulli", "once")


@dataclass(frozen=True)
class DemandRow:
    """One stream of a demand file: arrivals from an incoming edge to an outgoing edge."""

    from_edge: str
    to_edge: str
    flow: float
    """[veh/h] over all the lanes that make this turn (unused for `once`)."""
    hv_share: float | None
    """None: the run's --hv-share."""
    begin: float = 0.0
    """[s] first possible departure."""
    end: float = math.inf
    """[s] departures before this time only (and before the run's end)."""
    spacing: str = "poisson"
    """poisson: exponential gaps (a CSV row, SUMO's period="exp(r)"); even: equal gaps from
    `begin` (vehsPerHour, period, number); bernoulli: one try per second (probability);
    once: one vehicle at `begin` (a vehicle or trip)."""
    limit: int | None = None
    """At most this many departures (a flow's `number` beside its rate)."""
    route: tuple[str, ...] = ()
    """A route file's edges, when they reach beyond the turn: the turn is the pair of
    consecutive edges that the net has (vehicles then start on its incoming edge)."""

    def departures(self, end_time: float, rng: np.random.Generator) -> np.ndarray:
        """The departure times of this stream before `end_time` [s]."""
        return self._departures(end_time, rng)[:self.limit]

    def _departures(self, end_time: float, rng: np.random.Generator) -> np.ndarray:
        stop = min(self.end, end_time)
        if self.spacing == "once":
            return np.array([self.begin]) if self.begin < end_time else np.zeros(0)
        if self.flow <= 0 or stop <= self.begin:
            return np.zeros(0)
        rate = self.flow / 3600.0
        span = stop - self.begin
        if self.spacing == "even":
            return self.begin + np.arange(math.ceil(span * rate - 1e-9)) / rate
        if self.spacing == "bernoulli":
            seconds = self.begin + np.arange(math.ceil(span))
            return seconds[rng.random(len(seconds)) < rate]
        n = int(rate * span + 10 * np.sqrt(rate * span + 1) + 10)
        times = self.begin + np.cumsum(rng.exponential(1.0 / rate, size=n))
        return times[times < stop]


DEMAND_COLUMNS = ("from", "to", "flow")
"""The columns a demand file must have; `hv_share` may be added (docs/metrics.md, "Demand
files")."""


def read_demand_file(path: str | Path) -> tuple[DemandRow, ...]:
    """The rows of a demand file: a CSV (columns from, to, flow [veh/h], and optionally
    hv_share) or a SUMO route file (.xml); a file that is missing, empty or malformed raises
    UsageError saying which line and why."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"demand file not found: {path}")
    if path.name.endswith(".xml"):
        return read_route_file(path)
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


ROUTE_TYPES = {"hv": 1.0, "cav": 0.0}
"""A route file's `type` that fixes a vehicle's kind (the ids of our vehicle types); any other
type, or none, draws HV or CAV by --hv-share."""


def read_route_file(path: Path) -> tuple[DemandRow, ...]:
    """The `<flow>`s, `<vehicle>`s and `<trip>`s of a SUMO route file as demand rows, each with
    SUMO's timing: vehsPerHour, period and number give equal gaps from `begin`, period="exp(r)"
    Poisson arrivals at r veh/s, probability one try per second; `end` defaults to 24 h as in
    SUMO. Routes are named by `route` (a `<route>` of the file), an inner `<route>`, or
    from/to (and via)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UsageError(f"demand file {path} is not valid XML ({exc})") from None
    if root.tag != "routes":
        raise UsageError(f"demand file {path} is not a SUMO route file (its root is "
                         f"<{root.tag}>, not <routes>)")
    named = {r.get("id"): r.get("edges", "").split() for r in root.findall("route")}
    rows = []
    for element in root:
        if element.tag not in ("flow", "vehicle", "trip"):
            continue
        where = f"demand file {path}, <{element.tag} id={element.get('id')!r}>"
        edges = _route_edges(element, named, where)
        share = ROUTE_TYPES.get(element.get("type", ""))
        if element.tag == "flow":
            rows.append(_flow_row(element, edges, share, where))
        else:
            depart = _number(element, "depart", where)
            rows.append(DemandRow(edges[0], edges[-1], 0.0, share, begin=depart,
                                  spacing="once", route=tuple(edges)))
    if not rows:
        raise UsageError(f"demand file {path} has no <flow>, <vehicle> or <trip>")
    return tuple(rows)


def _route_edges(element, named: dict[str, list[str]], where: str) -> list[str]:
    inner = element.find("route")
    if element.get("route") is not None:
        edges = named.get(element.get("route"))
        if edges is None:
            raise UsageError(f"{where}: its route {element.get('route')!r} is not defined in "
                             "the file")
    elif inner is not None:
        edges = inner.get("edges", "").split()
    else:
        edges = [element.get("from"), *element.get("via", "").split(), element.get("to")]
        edges = [e for e in edges if e]
    if len(edges) < 2:
        raise UsageError(f"{where}: needs a route of at least two edges (route, an inner "
                         "<route> or from and to)")
    return edges


def _number(element, name: str, where: str, default: float | None = None) -> float:
    text = element.get(name)
    if text is None:
        if default is None:
            raise UsageError(f"{where}: needs {name}")
        return default
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{where}: {name} must be a number of seconds (got {text!r}; "
                         "'triggered' and other keywords are not supported)") from None
    if not math.isfinite(value) or value < 0:
        raise UsageError(f"{where}: {name} must be >= 0 (got {text})")
    return value


def _flow_row(element, edges: list[str], share: float | None, where: str) -> DemandRow:
    begin = _number(element, "begin", where, 0.0)
    end = _number(element, "end", where, 86_400.0)
    given = [k for k in ("vehsPerHour", "period", "probability", "number")
             if element.get(k) is not None]
    if len(given) != 1 and not (len(given) == 2 and "number" in given):
        raise UsageError(f"{where}: needs exactly one of vehsPerHour, period, probability, "
                         f"number (got {', '.join(given) or 'none'})")
    rate_key = next((k for k in given if k != "number"), "number")
    text = element.get(rate_key, "")
    spacing = "even"
    if rate_key == "period" and text.startswith("exp(") and text.endswith(")"):
        text, spacing = text[4:-1], "poisson"
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{where}: {rate_key} must be a number (got {text!r})") from None
    if not math.isfinite(value) or value <= 0 or (rate_key == "probability" and value > 1):
        allowed = "(0, 1]" if rate_key == "probability" else "> 0"
        raise UsageError(f"{where}: {rate_key} must be {allowed} (got {text})")
    if rate_key == "vehsPerHour":
        flow = value
    elif rate_key == "period":
        flow = value * 3600.0 if spacing == "poisson" else 3600.0 / value
    elif rate_key == "probability":
        flow, spacing = value * 3600.0, "bernoulli"
    else:  # number alone: that many, equally spaced over [begin, end)
        if end <= begin:
            raise UsageError(f"{where}: number needs end > begin")
        flow = value * 3600.0 / (end - begin)
    # a rate and a count: the count ends the flow
    limit = int(_number(element, "number", where)) if rate_key != "number" and \
        "number" in given else None
    return DemandRow(edges[0], edges[-1], flow, share, begin=begin, end=end, spacing=spacing,
                     limit=limit, route=tuple(edges))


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
        movements = turns.get((row.from_edge, row.to_edge)) or next(
            (turns[pair] for pair in zip(row.route, row.route[1:]) if pair in turns), None)
        if movements is None:
            known = ", ".join(f"{a}->{b}" for a, b in sorted(turns))
            raise UsageError(f"the demand file's turn {row.from_edge} -> {row.to_edge} is not "
                             f"a turn of this net; its turns: {known}")
        times = row.departures(end_time, rng)
        if not len(times):
            continue
        departs.append(times)
        moves.append(rng.choice(np.array(movements), size=len(times)))
        share = hv_share if row.hv_share is None else row.hv_share
        hvs.append(rng.random(len(times)) < share)
    if not departs:
        raise UsageError("the demand file asks for no vehicles before the run's end (every "
                         "flow is 0, or begins after it)")
    depart = np.concatenate(departs)
    order = np.argsort(depart, kind="stable")
    return Demand(depart[order], np.concatenate(moves)[order], np.concatenate(hvs)[order])
