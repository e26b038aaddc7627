"""Generates the paper's 4-way, 2+2-lane unsignalized intersection with netconvert.

Plain XML (nodes, edges, connections) goes in; netconvert computes the junction, its internal
lanes and right of way. A signalized twin of any single-intersection net, for the signal
baselines, is made by netconvert too, from the net file itself.
"""

from __future__ import annotations

import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from harl_aim.scenario.config import ScenarioConfig
from harl_aim.scenario.netfile import read_net
from harl_aim.scenario.tools import netconvert

#: Approaches counter-clockwise from the south: name and unit vector pointing away from C.
APPROACHES = (("S", (0, -1)), ("E", (1, 0)), ("N", (0, 1)), ("W", (-1, 0)))


def write_xml(elem: ET.Element, path: Path) -> None:
    """A plain-XML input of netconvert, indented, with its declaration."""
    ET.indent(elem)
    ET.ElementTree(elem).write(path, encoding="utf-8", xml_declaration=True)


def _plain_xml(cfg: ScenarioConfig, folder: Path, in_len: float, out_len: float) -> list[str]:
    nodes = ET.Element("nodes")
    ET.SubElement(nodes, "node", id="C", x="0", y="0", type="priority")
    edges = ET.Element("edges")
    conns = ET.Element("connections")
    for name, (dx, dy) in APPROACHES:
        ET.SubElement(nodes, "node", id=f"{name}i", x=f"{dx * in_len:.2f}", y=f"{dy * in_len:.2f}")
        ET.SubElement(nodes, "node", id=f"{name}o", x=f"{dx * out_len:.2f}",
                      y=f"{dy * out_len:.2f}")
        # the north-south road is the major road: HVs from east and west yield at the junction
        prio = "2" if name in ("N", "S") else "1"
        common = {"numLanes": "2", "speed": f"{cfg.speed_limit}", "priority": prio,
                  "width": f"{cfg.lane_width}"}
        ET.SubElement(edges, "edge", id=f"{name}2C", attrib={"from": f"{name}i", "to": "C"},
                      **common)
        ET.SubElement(edges, "edge", id=f"C2{name}", attrib={"from": "C", "to": f"{name}o"},
                      **common)
    names = [n for n, _ in APPROACHES]
    for k, name in enumerate(names):
        right, straight, left = names[(k + 1) % 4], names[(k + 2) % 4], names[(k + 3) % 4]
        # right lane (0): straight and right; left lane (1): straight and left
        for from_lane, to, to_lane in ((0, right, 0), (0, straight, 0),
                                       (1, straight, 1), (1, left, 1)):
            ET.SubElement(conns, "connection", attrib={
                "from": f"{name}2C", "to": f"C2{to}",
                "fromLane": str(from_lane), "toLane": str(to_lane)})
    args = []
    for kind, suffix, elem in (("node", "nod", nodes), ("edge", "edg", edges),
                               ("connection", "con", conns)):
        write_xml(elem, folder / f"intersection.{suffix}.xml")
        args.append(f"--{kind}-files={folder / f'intersection.{suffix}.xml'}")
    return args


def build_network(cfg: ScenarioConfig, folder: Path) -> Path:
    """Write the plain XML and the net into `folder`; returns the net file's path.

    netconvert places the stop line where the junction's shape begins, so the nodes are moved
    out once by the measured shortfall to make each incoming lane exactly `approach_length`.
    """
    folder.mkdir(parents=True, exist_ok=True)
    net = folder / "intersection.net.xml"
    in_len, out_len = cfg.approach_length, cfg.exit_length
    for _ in range(2):
        inputs = _plain_xml(cfg, folder, in_len, out_len)
        netconvert([*inputs, "--output-file", str(net), "--no-turnarounds", "true",
                    "--offset.disable-normalization", "true", "--no-warnings", "true"])
        parsed = read_net(net)
        in_got = parsed.lanes[f"{APPROACHES[0][0]}2C_0"].length
        out_got = parsed.lanes[f"C2{APPROACHES[0][0]}_0"].length
        if abs(in_got - cfg.approach_length) < 0.01 and abs(out_got - cfg.exit_length) < 0.01:
            break
        in_len += cfg.approach_length - in_got
        out_len += cfg.exit_length - out_got
    return net


def unsignalized(net: Path, out: Path, junction_id: str) -> Path:
    """`net` with the traffic light of `junction_id` taken off: a priority junction with the
    same lanes and connections. Through netconvert's plain files, because `--tls.unset` alone
    leaves the junction typed traffic_light without a program."""
    with tempfile.TemporaryDirectory() as tmp:
        plain = Path(tmp) / "plain"
        netconvert(["--sumo-net-file", str(net), "--plain-output-prefix", str(plain),
                    "--offset.disable-normalization", "true", "--no-warnings", "true"])
        nodes = ET.parse(f"{plain}.nod.xml")
        for node in nodes.getroot().iter("node"):
            if node.get("id") == junction_id:
                node.set("type", "priority")
                node.attrib.pop("tl", None)
        nodes.write(f"{plain}.nod.xml")
        connections = ET.parse(f"{plain}.con.xml")
        for c in connections.getroot().iter("connection"):
            c.attrib.pop("tl", None)
            c.attrib.pop("linkIndex", None)
        connections.write(f"{plain}.con.xml")
        netconvert([f"--node-files={plain}.nod.xml", f"--edge-files={plain}.edg.xml",
                    f"--connection-files={plain}.con.xml", "--output-file", str(out),
                    "--offset.disable-normalization", "true", "--no-warnings", "true"])
    return out


def signalized_twin(net: Path, folder: Path, own_light: Path | None = None) -> Path:
    """The same net with a traffic light on its intersection (for signal controllers).

    Its own program is never run: signal controllers set every state themselves. A net whose
    junction has a light of its own (`own_light`) is its own twin.
    """
    parsed = read_net(net)
    out = folder / (net.name.removesuffix(".net.xml") + ".tls.net.xml")
    if own_light is not None:
        shutil.copyfile(own_light, out)
        return out
    netconvert(["--sumo-net-file", str(net), "--output-file", str(out),
                "--tls.set", parsed.junction_id, "--offset.disable-normalization", "true",
                "--no-warnings", "true"])
    return out
