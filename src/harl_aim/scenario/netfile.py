"""Reads a SUMO net file into the movements of its one intersection.

Plain XML parsing, so scenario code needs no SUMO import. A movement is the paper's connection
C = (entrance lane, exit lane); its path is the chain of internal lanes across the junction.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harl_aim.errors import UsageError

TURNS = {"s": "straight", "l": "left", "L": "partial left", "r": "right", "R": "partial right",
         "t": "turnaround"}
"""SUMO's `dir` of a connection, in words."""


@dataclass(frozen=True)
class Lane:
    id: str
    edge: str
    length: float
    """Length in SUMO's lane-position units [m]."""
    shape: np.ndarray
    """Polyline, shape (n, 2) [m]."""
    speed: float
    """Speed limit [m/s]."""


@dataclass(frozen=True)
class Movement:
    """One way through the junction, from an incoming lane to an outgoing lane."""

    index: int
    from_edge: str
    from_lane: str
    to_edge: str
    to_lane: str
    direction: str
    """SUMO's dir attribute: s straight, l left, r right, t turnaround (L/R partial)."""
    internal_lanes: tuple[str, ...]
    path_length: float
    """Distance from the stop line to the exit of the junction along the path [m]."""

    @property
    def name(self) -> str:
        """What a reader calls it: entrance lane -> exit lane and the turn, e.g.
        `W2C_1->C2N_1 left` (lanes as SUMO names them: edge id, underscore, index)."""
        return f"{self.from_lane}->{self.to_lane} {TURNS.get(self.direction, self.direction)}"

    @property
    def is_left(self) -> bool:
        return self.direction in ("l", "L", "t")


@dataclass(frozen=True)
class NetFile:
    path: Path
    junction_id: str
    center: np.ndarray
    lanes: dict[str, Lane]
    incoming_edges: tuple[str, ...]
    """Ordered counter-clockwise by the direction they come from, starting from the south."""
    movements: tuple[Movement, ...]
    yields: np.ndarray
    """(M, M) True where movement i must yield to movement j by the junction's right of way
    (its <request> response bits; all False on a junction that lists none)."""
    junction_type: str = "priority"
    """SUMO's type of the intersection (priority, traffic_light, right_before_left, ...)."""
    program: tuple[tuple[float, str], ...] = ()
    """The phases (duration [s], state by link index) of the intersection's traffic light
    program as the file gives it (its first <tlLogic>); () without a light."""

    @property
    def path_lengths(self) -> np.ndarray:
        """(M,) path length of each movement through the junction [m]."""
        return np.array([m.path_length for m in self.movements])

    @property
    def junction_speeds(self) -> np.ndarray:
        """(M,) the lowest speed limit on each movement's path through the junction [m/s]."""
        return np.array([min(self.lanes[lane].speed for lane in m.internal_lanes)
                         for m in self.movements])

    @property
    def wait_positions(self) -> np.ndarray:
        """(M,) [m] past the stop line, where SUMO's drivers of each movement wait inside the
        junction for their foes: the end of the first internal lane of a path SUMO splits at an
        internal junction (a left turn's, typically); 0 where it has none and they wait at
        the line."""
        return np.array([self.lanes[m.internal_lanes[0]].length
                         if len(m.internal_lanes) > 1 else 0.0 for m in self.movements])

    def movement_path(self, m: Movement) -> tuple[np.ndarray, np.ndarray]:
        """Polyline of a movement's path and, per vertex, its distance from the stop line [m].

        Distances are in SUMO's lane-position units, so they match a vehicle's lane position
        even where netconvert's lane length differs from the drawn shape's length.
        """
        points: list[np.ndarray] = []
        dists: list[np.ndarray] = []
        offset = 0.0
        for lane_id in m.internal_lanes:
            lane = self.lanes[lane_id]
            seg = np.linalg.norm(np.diff(lane.shape, axis=0), axis=1)
            arc = np.concatenate([[0.0], np.cumsum(seg)])
            scale = lane.length / arc[-1] if arc[-1] > 0 else 1.0
            start = 1 if points else 0  # consecutive internal lanes share their end/start point
            points.append(lane.shape[start:])
            dists.append(offset + arc[start:] * scale)
            offset += lane.length
        return np.concatenate(points), np.concatenate(dists)


def _shape(text: str) -> np.ndarray:
    return np.array([[float(c) for c in p.split(",")[:2]] for p in text.split()], dtype=float)


def read_net(path: str | Path) -> NetFile:
    """Parse a SUMO .net.xml with one intersection; a bad file raises UsageError saying why."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"net file {path} is a folder; give the .net.xml file in it")
    if not path.is_file():
        raise UsageError(f"net file not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UsageError(f"net file {path} is not valid XML ({exc})") from None
    if root.tag != "net":
        raise UsageError(f"net file {path} is not a SUMO net (root element <{root.tag}>)")

    lanes: dict[str, Lane] = {}
    internal_edges: set[str] = set()
    for edge in root.iter("edge"):
        if edge.get("function") == "internal":
            internal_edges.add(edge.get("id"))
        for lane in edge.iter("lane"):
            lanes[lane.get("id")] = Lane(lane.get("id"), edge.get("id"),
                                         float(lane.get("length")), _shape(lane.get("shape")),
                                         float(lane.get("speed")))

    def approaches(j: ET.Element) -> int:
        return len({lanes[la].edge for la in (j.get("incLanes") or "").split() if la in lanes
                    and lanes[la].edge not in internal_edges})

    # the intersection: a junction with internal lanes and three or more approaches; the
    # others (netconvert's dead ends with their turnaround lanes, say) are not controlled
    junctions = [j for j in root.iter("junction")
                 if j.get("type") not in ("internal", "dead_end") and j.get("intLanes")
                 and approaches(j) >= 3]
    if len(junctions) != 1:
        raise UsageError(f"net file {path} must have exactly one intersection (a junction with "
                         f"three or more approaches); found {len(junctions)}"
                         + (f": {', '.join(j.get('id') for j in junctions)}" if junctions
                            else ""))
    junction = junctions[0]
    own = set((junction.get("intLanes") or "").split())
    if junction.get("type") == "unregulated":
        raise UsageError(f"junction {junction.get('id')} in {path} is 'unregulated': SUMO never "
                         "registers collisions there; rebuild it as priority or traffic_light")
    center = np.array([float(junction.get("x")), float(junction.get("y"))])

    conns = list(root.iter("connection"))
    # internal lane -> the internal lane that continues it (left turns with a waiting point)
    continues: dict[str, str] = {}
    for c in conns:
        if c.get("from") in internal_edges and c.get("via"):
            continues[f"{c.get('from')}_{c.get('fromLane')}"] = c.get("via")

    movements: list[Movement] = []
    for c in conns:
        if c.get("from") in internal_edges or not c.get("via"):
            continue
        chain = [c.get("via")]
        while chain[-1] in continues:
            chain.append(continues[chain[-1]])
        if own.isdisjoint(chain) or c.get("dir") == "t":
            continue  # another junction's, or a turnaround: not a movement through this one
        movements.append(Movement(
            index=-1, from_edge=c.get("from"), from_lane=f"{c.get('from')}_{c.get('fromLane')}",
            to_edge=c.get("to"), to_lane=f"{c.get('to')}_{c.get('toLane')}",
            direction=c.get("dir"), internal_lanes=tuple(chain),
            path_length=sum(lanes[lane].length for lane in chain)))
    if not movements:
        raise UsageError(f"net file {path} has no connections through junction "
                         f"{junction.get('id')}")

    def bearing(edge_id: str) -> float:
        # angle of the direction the incoming edge comes from, seen from the junction centre,
        # measured counter-clockwise from the south
        lane = next(la for la in lanes.values() if la.edge == edge_id)
        v = lane.shape[0] - center
        return float((np.degrees(np.arctan2(v[1], v[0])) + 90.0) % 360.0)

    incoming = tuple(sorted({m.from_edge for m in movements}, key=bearing))
    order = {"r": 0, "R": 0, "s": 1, "l": 2, "L": 2, "t": 3}
    movements.sort(key=lambda m: (incoming.index(m.from_edge), m.from_lane,
                                  order.get(m.direction, 4), m.to_lane))
    movements = [Movement(i, *(getattr(m, f) for f in
                               ("from_edge", "from_lane", "to_edge", "to_lane", "direction",
                                "internal_lanes", "path_length")))
                 for i, m in enumerate(movements)]
    return NetFile(path, junction.get("id"), center, lanes, incoming, tuple(movements),
                   _yields(junction, movements), junction.get("type"),
                   _program(root, conns, movements, path))


def _program(root: ET.Element, conns: list[ET.Element], movements: list[Movement],
             path: Path) -> tuple[tuple[float, str], ...]:
    """The phases of the light that controls the movements' connections, if any."""
    from_lanes = {m.from_lane for m in movements}
    lights = {c.get("tl") for c in conns if c.get("tl")
              and f"{c.get('from')}_{c.get('fromLane')}" in from_lanes}
    if not lights:
        return ()
    logic = next((t for t in root.iter("tlLogic") if t.get("id") in lights), None)
    if logic is None:
        raise UsageError(f"net file {path}: traffic light {', '.join(sorted(lights))} has no "
                         "<tlLogic> program")
    try:
        phases = tuple((float(ph.get("duration")), ph.get("state")) for ph in logic.iter("phase"))
    except (TypeError, ValueError):
        raise UsageError(f"net file {path}: a phase of traffic light {logic.get('id')} has no "
                         "numeric duration") from None
    if not phases or any(d <= 0 or not state for d, state in phases):
        raise UsageError(f"net file {path}: traffic light {logic.get('id')} needs phases with "
                         "a duration > 0 and a state")
    return phases


def _yields(junction: ET.Element, movements: list[Movement]) -> np.ndarray:
    """Right of way between movements from the junction's <request> elements: link i's
    `response` has a 1 for each link j it must yield to, link 0 its last character. A link's
    index is the place of its internal lane in the junction's `intLanes`."""
    int_lanes = (junction.get("intLanes") or "").split()
    link = [next((int_lanes.index(la) for la in m.internal_lanes if la in int_lanes), -1)
            for m in movements]
    response = {int(r.get("index")): r.get("response", "") for r in junction.iter("request")}
    out = np.zeros((len(movements), len(movements)), dtype=bool)
    for i, li in enumerate(link):
        bits = response.get(li, "")
        for j, lj in enumerate(link):
            if li >= 0 and 0 <= lj < len(bits):
                out[i, j] = bits[len(bits) - 1 - lj] == "1"
    return out
