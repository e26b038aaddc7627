"""Two more single-intersection nets, built with netconvert the way a user would build their
own: a T-junction (three approaches of one lane each) and a 4-way junction with three incoming
lanes per approach. `--net` takes either; tests use them to check that nothing in the project
holds only for the generated junction."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from harl_aim.scenario.network import write_xml
from harl_aim.scenario.tools import netconvert

ARM_M = 200.0
"""Length of every road to and from the junction [m]."""


def _build(folder: Path, name: str, arms: tuple[tuple[str, float, float], ...], lanes: int,
           speed: float) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    nodes = ET.Element("nodes")
    ET.SubElement(nodes, "node", id="C", x="0", y="0", type="priority")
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
                "--no-turnarounds", "true"])
    return net


def t_junction(folder: Path, speed: float = 15.0) -> Path:
    """West, east and south arms, one lane each way."""
    return _build(folder, "t-junction", (("W", -ARM_M, 0.0), ("E", ARM_M, 0.0),
                                         ("S", 0.0, -ARM_M)), 1, speed)


def four_way_three_lanes(folder: Path, speed: float = 15.0) -> Path:
    """Four arms, three lanes each way; netconvert assigns the turns to the lanes."""
    return _build(folder, "four-way-3", (("W", -ARM_M, 0.0), ("E", ARM_M, 0.0),
                                         ("S", 0.0, -ARM_M), ("N", 0.0, ARM_M)), 3, speed)
