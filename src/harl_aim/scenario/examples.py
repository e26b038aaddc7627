"""More single-intersection nets, built with netconvert the way a user would build their own:
a T-junction (three approaches of one lane each), a 4-way junction with three incoming lanes per
approach, a 5-arm junction with angled arms, and any of them with a traffic light or with
netconvert's other defaults (turnarounds at the dead ends and at the junction). `--net` takes
each; tests use them to check that nothing in the project holds only for the generated
junction."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from harl_aim.scenario.network import write_xml
from harl_aim.scenario.tools import netconvert

ARM_M = 200.0
"""Length of every road to and from the junction [m]."""


def _build(folder: Path, name: str, arms: tuple[tuple[str, float, float], ...], lanes: int,
           speed: float, junction: str = "priority", turnarounds: bool = False) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    nodes = ET.Element("nodes")
    ET.SubElement(nodes, "node", id="C", x="0", y="0", type=junction)
    edges = ET.Element("edges")
    for arm, x, y in arms:
        ET.SubElement(nodes, "node", id=arm, x=f"{x:g}", y=f"{y:g}")
        for a, b in ((arm, "C"), ("C", arm)):
            ET.SubElement(edges, "edge", id=f"{a}2{b}", attrib={"from": a, "to": b},
                          numLanes=str(lanes), speed=f"{speed:g}")
    nod, edg, net = (folder / f"{name}.{kind}.xml" for kind in ("nod", "edg", "net"))
    write_xml(nodes, nod)
    write_xml(edges, edg)
    netconvert([f"--node-files={nod}", f"--edge-files={edg}", "--output-file", str(net),
                *([] if turnarounds else ["--no-turnarounds", "true"])])
    return net


FOUR_ARMS = (("W", -ARM_M, 0.0), ("E", ARM_M, 0.0), ("S", 0.0, -ARM_M), ("N", 0.0, ARM_M))


def t_junction(folder: Path, speed: float = 15.0, **netconvert: object) -> Path:
    """West, east and south arms, one lane each way. `netconvert`: `junction` (a node type,
    default priority) and `turnarounds` (netconvert's default, off here unless given)."""
    return _build(folder, "t-junction", (("W", -ARM_M, 0.0), ("E", ARM_M, 0.0),
                                         ("S", 0.0, -ARM_M)), 1, speed, **netconvert)


def four_way_three_lanes(folder: Path, speed: float = 15.0, **netconvert: object) -> Path:
    """Four arms, three lanes each way; netconvert assigns the turns to the lanes."""
    return _build(folder, "four-way-3", FOUR_ARMS, 3, speed, **netconvert)


def four_way(folder: Path, speed: float = 15.0, lanes: int = 2, **netconvert: object) -> Path:
    """Four arms of `lanes` lanes each way (with `junction="traffic_light"`: a signalized
    4-way as netconvert builds one)."""
    return _build(folder, f"four-way-{lanes}", FOUR_ARMS, lanes, speed, **netconvert)


def five_arms(folder: Path, speed: float = 15.0, **netconvert: object) -> Path:
    """Five arms of two lanes each way, at angles of 0, 80, 150, 215 and 290 degrees."""
    arms = tuple((f"A{k}", ARM_M * math.cos(math.radians(a)), ARM_M * math.sin(math.radians(a)))
                 for k, a in enumerate((0, 80, 150, 215, 290)))
    return _build(folder, "five-arms", arms, 2, speed, **netconvert)
