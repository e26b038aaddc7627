"""SUMO input files of a run: routes with both vehicle types, and a sumocfg sumo-gui can open."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from harl_aim.scenario.config import VehicleSpec
from harl_aim.scenario.demand import Demand, vehicle_id
from harl_aim.scenario.netfile import NetFile

HV_TYPE, CAV_TYPE = "hv", "cav"
#: SUMO's default passenger-car class, written out so a SUMO upgrade cannot change it silently.
EMISSION_CLASS = "HBEFA4/PC_petrol_Euro-4"


CAV_TAU_S = 1.0
"""CAVs' desired time headway in SUMO's Krauss model [s] (docs/design.md, "Vehicles")."""


def _vtypes(root: ET.Element, spec: VehicleSpec) -> None:
    common = {"length": f"{spec.length}", "width": f"{spec.width}", "accel": f"{spec.accel}",
              "maxSpeed": f"{spec.max_speed}", "minGap": f"{spec.min_gap}",
              "speedFactor": "1", "speedDev": "0", "emissionClass": EMISSION_CLASS,
              "emergencyDecel": f"{spec.decel}",
              # vehicles keep the lane they entered on: the lane fixes the movement
              "lcStrategic": "-1", "lcSpeedGain": "0", "lcKeepRight": "0", "lcCooperative": "0"}
    ET.SubElement(root, "vType", id=HV_TYPE, carFollowModel="IDM",
                  decel=f"{spec.hv_comfort_decel}", tau=f"{spec.hv_headway}", color="0.6,0.6,0.6",
                  **common)
    ET.SubElement(root, "vType", id=CAV_TYPE, carFollowModel="Krauss", sigma="0",
                  tau=f"{CAV_TAU_S}", decel=f"{spec.decel}", color="0.1,0.5,1.0", **common)


def write_routes(path: Path, net: NetFile, demand: Demand, spec: VehicleSpec) -> None:
    root = ET.Element("routes")
    _vtypes(root, spec)
    for m in net.movements:
        ET.SubElement(root, "route", id=f"m{m.index}", edges=f"{m.from_edge} {m.to_edge}")
    lane_index = {m.index: m.from_lane.rsplit("_", 1)[1] for m in net.movements}
    # where an entrance lane has two links into the same exit edge, SUMO would choose one
    # itself; the arrival lane makes it take the movement's own link (and its signal)
    exit_index = {m.index: m.to_lane.rsplit("_", 1)[1] for m in net.movements}
    for k in range(len(demand)):
        m = int(demand.movement[k])
        ET.SubElement(root, "vehicle", id=vehicle_id(k),
                      type=HV_TYPE if demand.is_hv[k] else CAV_TYPE, route=f"m{m}",
                      depart=f"{demand.depart[k]:.2f}", departLane=lane_index[m],
                      arrivalLane=exit_index[m],
                      departSpeed="max", departPos="base")
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)


def sumo_options(step_length: float, end_time: float, seed: int) -> dict[str, str]:
    """Every run's SUMO options; the comments say why each is not SUMO's default."""
    return {
        "step-length": f"{step_length}",
        "end": f"{end_time}",
        "seed": str(seed),
        # junction collisions are off by default; without them a junction crash is invisible
        "collision.check-junctions": "true",
        # only physical contact is a collision (the default also counts a gap below minGap)
        "collision.mingap-factor": "0",
        # collided vehicles leave; they are also put in the arrived list, the metrics skip them
        "collision.action": "remove",
        # a stuck vehicle must stay stuck and show as delay, not jump across the junction
        "time-to-teleport": "-1",
        "no-step-log": "true",
        "no-warnings": "true",
    }


def write_sumocfg(path: Path, net_file: Path, routes_file: Path, options: dict[str, str]) -> None:
    """A SUMO configuration whose files are named relative to it (SUMO reads them so), so that
    the folder still runs after it is moved, as every result folder is from its scratch."""
    root = ET.Element("configuration")
    inputs = ET.SubElement(root, "input")
    here = Path(path).resolve().parent
    ET.SubElement(inputs, "net-file", value=os.path.relpath(net_file.resolve(), here))
    ET.SubElement(inputs, "route-files", value=os.path.relpath(routes_file.resolve(), here))
    other = ET.SubElement(root, "options")
    for key, value in options.items():
        ET.SubElement(other, key, value=value)
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
