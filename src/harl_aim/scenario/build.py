"""Puts a run's scenario together: net (generated or the user's), its signalized twin, demand,
conflict points, and the route and sumocfg files, all in one folder."""

from __future__ import annotations

import hashlib
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harl_aim.scenario.config import ScenarioConfig, VehicleSpec
from harl_aim.scenario.conflicts import ConflictPoints, compute_conflict_points
from harl_aim.scenario.demand import Demand, file_demand, poisson_demand, read_demand_file
from harl_aim.scenario.files import sumo_options, write_routes, write_sumocfg
from harl_aim.scenario.netfile import NetFile, read_net
from harl_aim.scenario.network import build_network, signalized_twin, unsignalized


@dataclass(frozen=True)
class Scenario:
    config: ScenarioConfig
    vehicles: VehicleSpec
    net: NetFile
    net_signalized: NetFile
    """The same junction with a traffic light; its internal lanes have other ids, the
    movements (and their indices) are the same."""
    conflicts: ConflictPoints
    demand: Demand
    folder: Path
    sumocfg: Path
    """Config over the unsignalized net."""
    sumocfg_signalized: Path
    """The same run over the net with a traffic light, for signal controllers."""
    step_length: float
    end_time: float
    signal_program: tuple[tuple[float, str], ...] = ()
    """A user's traffic_light net's own program (its phases: duration [s], state by link
    index), which the signal controllers run; () for the others."""

    def layout_signature(self) -> str:
        """A digest of the junction as a learned policy sees it: each movement's turn and path
        length, and each conflict point's position from the centre and its two movements, to
        0.1 m. Two nets with the same signature give the same observations of the same traffic;
        the approach and exit lengths do not enter it."""
        net, conflicts = self.net, self.conflicts
        layout = {"movements": [(m.direction, round(m.path_length, 1)) for m in net.movements],
                  "points": np.round(conflicts.xy - net.center, 1).tolist(),
                  "pairs": conflicts.movements.tolist(), "kind": conflicts.kind.tolist()}
        text = json.dumps(layout, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_scenario(cfg: ScenarioConfig, folder: Path, *, end_time: float, seed: int,
                   step_length: float = 0.1, net_file: Path | None = None,
                   vehicles: VehicleSpec | None = None, demand: Demand | None = None,
                   demand_file: Path | None = None) -> Scenario:
    """Write every SUMO input of one run into `folder`.

    `net_file` replaces the generated intersection by a user's single-intersection net;
    `demand_file` the uniform Poisson arrivals by a user's flows per turn (`cfg.flow` and
    `cfg.turn_share` then do not apply); `demand` replaces both (tests use it to place single
    vehicles).
    """
    vehicles = vehicles or VehicleSpec()
    folder = Path(folder)
    if net_file is not None:
        read_net(net_file)  # a bad file fails with its reason before anything is written
    rows = read_demand_file(demand_file) if demand_file is not None else None
    folder.mkdir(parents=True, exist_ok=True)
    own_light = None
    if net_file is None:
        net_path = build_network(cfg, folder)
    else:
        net_path = folder / "intersection.net.xml"
        users = read_net(net_file)
        own_light = Path(net_file) if users.junction_type == "traffic_light" else None
        if own_light is not None:
            # the runs without signals need the junction without its light: SUMO's right of
            # way, as netconvert gives it when the light is taken off
            unsignalized(Path(net_file), net_path, users.junction_id)
        elif Path(net_file).resolve() != net_path.resolve():
            shutil.copyfile(net_file, net_path)
    net = read_net(net_path)
    tls_path = signalized_twin(net_path, folder, own_light)
    net_tls = read_net(tls_path)
    if [(m.from_lane, m.to_lane) for m in net_tls.movements] != \
            [(m.from_lane, m.to_lane) for m in net.movements]:
        raise ValueError(f"netconvert changed the movements of {net_path} when adding a signal")
    if demand is None and rows is not None:
        demand = file_demand(net, rows, cfg.hv_share, end_time, seed)
    elif demand is None:
        demand = poisson_demand(net, cfg.flow, cfg.hv_share, cfg.turn_share, end_time, seed)
    routes = folder / "routes.rou.xml"
    write_routes(routes, net, demand, vehicles)
    options = sumo_options(step_length, end_time, seed)
    sumocfg = folder / "scenario.sumocfg"
    sumocfg_tls = folder / "scenario.tls.sumocfg"
    write_sumocfg(sumocfg, net_path, routes, options)
    write_sumocfg(sumocfg_tls, tls_path, routes, options)
    return Scenario(cfg, vehicles, net, net_tls, compute_conflict_points(net), demand, folder,
                    sumocfg, sumocfg_tls, step_length, end_time,
                    net_tls.program if own_light is not None else ())
