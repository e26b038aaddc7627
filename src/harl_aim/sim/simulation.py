"""A running SUMO simulation of one scenario: start, step into snapshots, apply commands.

libsumo runs SUMO inside this process (one simulation per process); TraCI over a socket is
used only for sumo-gui. Both expose the same API, so the rest of this class does not care.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np

from harl_aim.scenario.build import Scenario
from harl_aim.scenario.demand import vehicle_id, vehicle_index
from harl_aim.sim.lanes import INTERNAL, LaneTable
from harl_aim.sim.snapshot import Collision, Snapshot
from harl_aim.sim.tools import binary

# speed mode of a CAV while a controller drives it: keep the safe following speed behind the
# leader on its lane and the acceleration bounds (bits 0-2), ignore right of way and signals
# at the junction (bits 3, 4 off; bit 5 on: disregard foes already inside the junction).
SPEED_MODE_CONTROLLED = 0b100111
SPEED_MODE_DEFAULT = 0b011111


def _backend(name: str) -> ModuleType:
    if name == "traci":
        import traci
        return traci
    import libsumo
    return libsumo


class Simulation:
    """One SUMO run. Use as a context manager; `step()` advances one step and returns a Snapshot."""

    def __init__(self, scenario: Scenario, *, signalized: bool = False, gui: bool = False,
                 backend: str | None = None, extra_options: dict[str, str] | None = None) -> None:
        """`backend` is "libsumo" (default) or "traci" (always, with `gui`)."""
        self.scenario = scenario
        self.signalized = signalized
        self.net = scenario.net_signalized if signalized else scenario.net
        self.lanes = LaneTable.from_net(self.net)
        self._movement = scenario.demand.movement
        self._is_hv = scenario.demand.is_hv
        cfg = scenario.sumocfg_signalized if signalized else scenario.sumocfg
        self._cmd = [binary("sumo-gui" if gui else "sumo"), "-c", str(Path(cfg))]
        for key, value in (extra_options or {}).items():
            self._cmd += [f"--{key}", value]
        if gui:
            self._cmd += ["--start", "true", "--quit-on-end", "true"]
        self._backend = "traci" if gui else (backend or "libsumo")
        if self._backend not in ("libsumo", "traci"):
            raise ValueError(f"backend must be 'libsumo' or 'traci' (got {backend!r})")
        self._sumo: ModuleType | None = None
        self._controlled: set[int] = set()
        self.signal_links: np.ndarray | None = None
        """Movement of each link index of the junction's traffic light (signalized runs)."""

    # -- life cycle -------------------------------------------------------------------------
    def __enter__(self) -> Simulation:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        sumo = _backend(self._backend)
        sumo.start(self._cmd)
        self._sumo = sumo
        tc = sumo.constants
        # position and heading are not read: LaneTable.position derives them exactly from
        # lane and lane position, and every variable read costs SUMO time in each step
        self._vars = (tc.VAR_LANE_ID, tc.VAR_LANEPOSITION, tc.VAR_SPEED, tc.VAR_FUELCONSUMPTION,
                      tc.VAR_TIMELOSS)
        if self.signalized:
            tls = self.net.junction_id
            by_lanes = {(m.from_lane, m.to_lane): m.index for m in self.net.movements}
            links = sumo.trafficlight.getControlledLinks(tls)
            self.signal_links = np.array([by_lanes[(link[0][0], link[0][1])] for link in links])

    def close(self) -> None:
        if self._sumo is not None:
            self._sumo.close()
            self._sumo = None

    @property
    def time(self) -> float:
        return float(self._sumo.simulation.getTime())

    # -- stepping ---------------------------------------------------------------------------
    def step(self) -> Snapshot:
        sumo = self._sumo
        sim, veh = sumo.simulation, sumo.vehicle
        started = float(sim.getTime())
        sumo.simulationStep()
        departed = sim.getDepartedIDList()
        for vid in departed:
            veh.subscribe(vid, self._vars)
        collisions = tuple(Collision(started, vehicle_index(c.collider),
                                     vehicle_index(c.victim), c.type, c.lane, float(c.pos))
                           for c in sim.getCollisions())
        collided = {c.collider for c in collisions} | {c.victim for c in collisions}
        arrived = [k for k in map(vehicle_index, sim.getArrivedIDList()) if k not in collided]
        self._controlled.difference_update(arrived)
        self._controlled.difference_update(collided)

        results = veh.getAllSubscriptionResults()
        n = len(results)
        lane_id, lpos_id, speed_id, fuel_id, loss_id = self._vars
        code = self.lanes.code
        index = np.fromiter(map(vehicle_index, results), dtype=np.int64, count=n)
        table = np.array([(code[r[lane_id]], r[lpos_id], r[speed_id], r[fuel_id], r[loss_id])
                          for r in results.values()], dtype=float).reshape(n, 5)
        lane = table[:, 0].astype(np.int64)
        movement = self._movement[index]
        dist = self.lanes.dist_to_stop(lane, table[:, 1], movement)
        xy, angle = self.lanes.position(movement, dist, self.scenario.vehicles.length)
        return Snapshot(
            time=float(sim.getTime()), index=index, is_hv=self._is_hv[index], movement=movement,
            xy=xy, speed=table[:, 2], angle=angle, lane=lane, dist_to_stop=dist,
            in_junction=self.lanes.kind[lane] == INTERNAL, fuel_rate=table[:, 3],
            time_loss=table[:, 4],
            departed=np.fromiter(map(vehicle_index, departed), dtype=np.int64),
            arrived=np.array(arrived, dtype=np.int64), collisions=collisions,
            pending=len(sim.getPendingVehicles()))

    # -- commands ---------------------------------------------------------------------------
    def apply_speeds(self, index: np.ndarray, speed: np.ndarray) -> None:
        """Drive the given CAVs at the given speeds [m/s] from the next step on.

        A vehicle's junction safety checks are switched off the first time it is driven, so its
        safety is the controller's job and any mistake shows as a collision.
        """
        veh = self._sumo.vehicle
        for k, v in zip(index.tolist(), speed.tolist()):
            vid = vehicle_id(k)
            if k not in self._controlled:
                veh.setSpeedMode(vid, SPEED_MODE_CONTROLLED)
                self._controlled.add(k)
            veh.setSpeed(vid, v)

    def release(self, index: np.ndarray) -> None:
        """Give vehicles back to SUMO's own driver model and right-of-way rules."""
        veh = self._sumo.vehicle
        for k in index.tolist():
            if k in self._controlled:
                veh.setSpeed(vehicle_id(k), -1)
                veh.setSpeedMode(vehicle_id(k), SPEED_MODE_DEFAULT)
                self._controlled.discard(k)

    def set_signal(self, state: str) -> None:
        """Set every link of the junction's traffic light ('G', 'y', 'r' per link index).

        SUMO then holds this state until the next call: it never advances phases by itself.
        """
        self._sumo.trafficlight.setRedYellowGreenState(self.net.junction_id, state)
