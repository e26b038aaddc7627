"""A running SUMO simulation of one scenario: start, step into snapshots, apply commands.

libsumo runs SUMO inside this process (one simulation per process); TraCI over a socket is
used only for sumo-gui. Both expose the same API, so the rest of this class does not care.

Every value read from SUMO costs time inside each step, so per step and vehicle only the
odometer is read; distance to the stop line, lane, position, heading and speed follow from it
exactly (SUMO's Euler update moves a vehicle by speed x step). Fuel is read only where it is
measured, and the trips' time loss comes from SUMO's tripinfo output at the end.
"""

from __future__ import annotations

import bisect
import os
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from harl_aim.errors import UsageError
from harl_aim.scenario.build import Scenario
from harl_aim.scenario.config import WINDOW_START_M
from harl_aim.scenario.demand import vehicle_id, vehicle_index
from harl_aim.scenario.tools import binary
from harl_aim.sim.command import NO_COMMAND, Command
from harl_aim.sim.lanes import LaneTable
from harl_aim.sim.snapshot import Collision, Snapshot

# speed mode of a CAV while a controller drives it: keep the safe following speed behind the
# leader on its lane and the acceleration bounds (bits 0-2), ignore right of way and signals
# at the junction (bits 3, 4 off; bit 5 on: disregard foes already inside the junction).
SPEED_MODE_CONTROLLED = 0b100111
SPEED_MODE_DEFAULT = 0b011111

_NO_VEHICLES = np.zeros(0, dtype=np.int64)
_NO_VEHICLES.flags.writeable = False  # shared by every step without departures or arrivals


_libsumo_busy = False
"""libsumo holds one simulation per process: True while one is running."""


def libsumo_available() -> bool:
    """Whether this process can start a libsumo simulation now."""
    return not _libsumo_busy


TRACI_TRIES = 10
"""Connection attempts of TraCI to a SUMO it started (one per second; TraCI's default is 60)."""


def check_gui(what: str = "--gui") -> None:
    """Fail in one line, before anything starts, where sumo-gui cannot open a window; `what`
    names what asked for it."""
    binary("sumo-gui")
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError(f"{what} needs a display, and DISPLAY is not set: run without it, "
                         "on a desktop, or under xvfb-run")


class Simulation:
    """One SUMO run. Use as a context manager; `step()` advances one step and returns a Snapshot."""

    def __init__(self, scenario: Scenario, *, signalized: bool = False, gui: bool = False,
                 backend: str | None = None, fuel_from: float | None = WINDOW_START_M,
                 extra_options: dict[str, str] | None = None) -> None:
        """`backend` is "libsumo" (default) or "traci" (always, with `gui`). Fuel is read for
        vehicles from `fuel_from` metres before the stop line to the junction exit, or for
        every vehicle on every step when `fuel_from` is None."""
        self.scenario = scenario
        self.signalized = signalized
        self.net = scenario.net_signalized if signalized else scenario.net
        self.lanes = LaneTable.from_net(self.net)
        self._movement = scenario.demand.movement
        self._is_hv = scenario.demand.is_hv
        self.fuel_from = fuel_from
        n = len(scenario.demand)
        options = dict(extra_options or {})
        self._scratch = None
        if "tripinfo-output" not in options:
            self._scratch = Path(tempfile.mkdtemp(prefix="harl-aim-"))
            options["tripinfo-output"] = str(self._scratch / "tripinfo.xml")
        self._tripinfo = Path(options["tripinfo-output"])
        self._time_loss: dict[int, float] | Exception | None = None
        """The trips' time losses, read from the tripinfo output at `close()`."""
        cfg = scenario.sumocfg_signalized if signalized else scenario.sumocfg
        self._cmd = [binary("sumo-gui" if gui else "sumo"), "-c", str(Path(cfg))]
        for key, value in options.items():
            self._cmd += [f"--{key}", value]
        if gui:
            self._cmd += ["--start", "true", "--quit-on-end", "true"]
        self._backend = "traci" if gui else (backend or "libsumo")
        if self._backend not in ("libsumo", "traci"):
            raise ValueError(f"backend must be 'libsumo' or 'traci' (got {backend!r})")
        self._sumo: ModuleType | Any | None = None
        """libsumo itself, or a TraCI connection: both have the same domains."""
        self._controlled: set[int] = set()
        # the vehicles on the network, kept up to date from SUMO's departure and arrival
        # events (asking SUMO for its id list and parsing ids every step costs more)
        self._ids: list[str] = []
        self._on_network = np.zeros(n, dtype=bool)
        self._rows = _Rows.empty()
        # departure times as SUMO reads them from the routes file, in its integer milliseconds
        # (a list: bisect on it is cheaper per step than numpy on an array)
        self._depart_ms: list[int] = np.round(
            np.round(scenario.demand.depart, 2) * 1000).astype(np.int64).tolist()
        self._inserted = 0
        self._time = 0.0
        """SUMO's time after the last step (at the start until the first) [s]."""
        self.signal_links: np.ndarray | None = None
        """Movement of each link index of the junction's traffic light (signalized runs)."""

    # -- life cycle -------------------------------------------------------------------------
    def __enter__(self) -> Simulation:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        global _libsumo_busy
        if self._backend == "traci":
            import traci
            label = f"harl-aim-{id(self)}"
            # bounded: a sumo-gui that cannot start must not keep TraCI retrying for a minute
            traci.start(self._cmd, label=label, numRetries=TRACI_TRIES)
            sumo = traci.getConnection(label)  # its own connection: several may run at once
        else:
            if _libsumo_busy:
                raise RuntimeError("libsumo runs one simulation per process and one is running; "
                                   "use backend='traci' for a second one")
            import libsumo as sumo
            sumo.start(self._cmd)
            _libsumo_busy = True
        self._sumo = sumo
        # libsumo's own C functions, without the Python wrappers around them: the per-vehicle
        # one alone costs about a tenth of a bare SUMO step through its wrapper. (libsumo's
        # simulationStep wrapper adds only the step listeners, which no one here registers.)
        native = getattr(sumo, "_libsumo", None)
        sim, veh = sumo.simulation, sumo.vehicle
        self._simulation_step = getattr(native, "simulation_step", sumo.simulationStep)
        self._get_time = getattr(native, "simulation_getTime", sim.getTime)
        self._departed_ids = getattr(native, "simulation_getDepartedIDList",
                                     sim.getDepartedIDList)
        self._arrived_ids = getattr(native, "simulation_getArrivedIDList", sim.getArrivedIDList)
        self._get_collisions = getattr(native, "simulation_getCollisions", sim.getCollisions)
        self._get_distance = getattr(native, "vehicle_getDistance", veh.getDistance)
        self._get_fuel = getattr(native, "vehicle_getFuelConsumption", veh.getFuelConsumption)
        self._time = float(self._get_time())
        if self.signalized:
            tls = self.net.junction_id
            by_lanes = {(m.from_lane, m.to_lane): m.index for m in self.net.movements}
            links = sumo.trafficlight.getControlledLinks(tls)
            # -1: a link that is no movement of ours (a turnaround), kept red
            self.signal_links = np.array([by_lanes.get((link[0][0], link[0][1]), -1)
                                          for link in links])

    def close(self) -> None:
        """End SUMO, which writes its tripinfo output as it ends; read the trips' time losses
        from it, and remove the scratch folder that held it. Whoever reads them or not, and
        however the run ended (a `with` block left by an exception), nothing of the run stays
        in the temporary directory: until session 19 the folder went only with a call of
        `trip_time_loss`, and every test or bench that drove a `Simulation` itself left one."""
        global _libsumo_busy
        if self._sumo is not None:
            self._sumo.close()
            if self._backend == "libsumo":
                _libsumo_busy = False
            self._sumo = None
            try:
                self._time_loss = {vehicle_index(t.get("id")): float(t.get("timeLoss"))
                                   for t in ET.parse(self._tripinfo).getroot().iter("tripinfo")}
            except (ET.ParseError, OSError) as exc:  # raised where the figures are asked for
                self._time_loss = exc
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)
            self._scratch = None

    def trip_time_loss(self) -> dict[int, float]:
        """SUMO's time loss [s] of every completed trip, from its tripinfo output, as read when
        the run closed: call it after `close()`."""
        if self._time_loss is None:
            raise RuntimeError("trip_time_loss() needs a run that started and closed")
        if isinstance(self._time_loss, Exception):
            raise self._time_loss
        return self._time_loss

    @property
    def time(self) -> float:
        return float(self._sumo.simulation.getTime())

    # -- stepping ---------------------------------------------------------------------------
    def step(self) -> Snapshot:
        started = self._time
        self._simulation_step()
        self._time = now = float(self._get_time())
        ids_departed = self._departed_ids()
        ids_arrived = self._arrived_ids()
        sumo_collisions = self._get_collisions()
        collisions = tuple(Collision(started, vehicle_index(c.collider),
                                     vehicle_index(c.victim), c.type, c.lane, float(c.pos))
                           for c in sumo_collisions) if sumo_collisions else ()
        if ids_departed or ids_arrived or collisions:
            departed, arrived = self._update_rows(ids_departed, ids_arrived, collisions)
        else:  # most steps: the same vehicles, in the same rows, as at the last one
            departed = arrived = _NO_VEHICLES
        ids, rows = self._ids, self._rows
        n = len(ids)
        odometer = np.fromiter(map(self._get_distance, ids), dtype=float, count=n)
        movement = rows.movement
        dist = rows.dist_at_depart - odometer
        speed = (odometer - rows.odometer) / self.scenario.step_length
        if len(departed):  # no previous odometer: ask SUMO for their insertion speed
            speed[n - len(departed):] = list(map(self._sumo.vehicle.getSpeed, ids_departed))
        rows.odometer = odometer
        lanes, length = self.lanes, self.scenario.vehicles.length

        def geometry() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            xy, angle = lanes.position(movement, dist, length)
            return xy, angle, lanes.lane_at(movement, dist)

        fuel = np.full(n, np.nan)
        if self.fuel_from is None:
            fuel[:] = list(map(self._get_fuel, ids))
        else:
            read = ((dist <= self.fuel_from) & (dist > rows.exit_dist)).nonzero()[0]
            if len(read):
                fuel[read] = list(map(self._get_fuel, map(ids.__getitem__, read.tolist())))
        return Snapshot.with_geometry(
            geometry, time=now, index=rows.index, is_hv=rows.is_hv, movement=movement,
            speed=speed, dist_to_stop=dist, fuel_rate=fuel, departed=departed, arrived=arrived,
            collisions=collisions, pending=self._pending(started))

    def _update_rows(self, ids_departed: tuple[str, ...], ids_arrived: tuple[str, ...],
                     collisions: tuple[Collision, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Take the vehicles that left out of the rows, then append those inserted in this
        step; returns the indices of both (arrived: collided ones excluded)."""
        collided = {c.collider for c in collisions} | {c.victim for c in collisions}
        # SUMO lists the vehicles it removed after a collision among the arrived ones too
        gone = set(map(vehicle_index, ids_arrived)) | collided
        arrived = np.array(sorted(gone - collided), dtype=np.int64)
        self._controlled.difference_update(gone)
        if gone:
            self._on_network[list(gone)] = False
            keep = self._on_network[self._rows.index]
            self._rows = self._rows.select(keep)
            self._ids = [v for v, kept in zip(self._ids, keep.tolist()) if kept]
        departed = np.fromiter(map(vehicle_index, ids_departed), dtype=np.int64,
                               count=len(ids_departed))
        if len(departed):  # appended last: their rows are the snapshot's last ones
            lane_pos = np.fromiter(map(self._sumo.vehicle.getLanePosition, ids_departed),
                                   dtype=float, count=len(departed))
            movement = self._movement[departed]
            self._rows = self._rows.append(
                departed, movement, self._is_hv[departed],
                self.lanes.incoming_length[movement] - lane_pos, -self.lanes.path_length[movement])
            self._on_network[departed] = True
            self._ids += ids_departed
            self._inserted += len(departed)
        return departed, arrived

    def _pending(self, started: float) -> int:
        """Vehicles due by the start of this step that SUMO has not inserted: SUMO tries to
        insert, at the start of each step, every vehicle whose departure time has come."""
        return bisect.bisect_right(self._depart_ms, round(started * 1000)) - self._inserted

    # -- commands ---------------------------------------------------------------------------
    def apply(self, cmd: Command) -> None:
        """Carry out a controller's command: releases, then speeds, then the signal state."""
        if cmd is NO_COMMAND:  # most steps of a signal
            return
        if len(cmd.release):
            self.release(cmd.release)
        if len(cmd.vehicles):
            self.apply_speeds(cmd.vehicles, cmd.speeds)
        if cmd.signal is not None:
            self.set_signal(cmd.signal)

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


class _Rows:
    """The vehicles on the network in the snapshot's row order, with what stays the same for
    each while it drives, and the last odometer. When vehicles come or go the arrays are
    replaced, never written, so the snapshots that share them (index, movement, is_hv) stay as
    they were; all but the odometer are read-only."""

    def __init__(self, index: np.ndarray, movement: np.ndarray, is_hv: np.ndarray,
                 dist_at_depart: np.ndarray, exit_dist: np.ndarray, odometer: np.ndarray) -> None:
        for array in (index, movement, is_hv, dist_at_depart, exit_dist):
            array.flags.writeable = False
        self.index = index
        """Vehicle index of each row."""
        self.movement = movement
        self.is_hv = is_hv
        self.dist_at_depart = dist_at_depart
        """Distance to the stop line at insertion [m]."""
        self.exit_dist = exit_dist
        """Distance to the stop line where the path leaves the junction (negative) [m]."""
        self.odometer = odometer
        """Distance driven at the last step [m]; NaN before the first."""

    @classmethod
    def empty(cls) -> _Rows:
        return cls(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
                   np.zeros(0, dtype=bool), np.zeros(0), np.zeros(0), np.zeros(0))

    def select(self, keep: np.ndarray) -> _Rows:
        return _Rows(self.index[keep], self.movement[keep], self.is_hv[keep],
                     self.dist_at_depart[keep], self.exit_dist[keep], self.odometer[keep])

    def append(self, index: np.ndarray, movement: np.ndarray, is_hv: np.ndarray,
               dist_at_depart: np.ndarray, exit_dist: np.ndarray) -> _Rows:
        return _Rows(np.concatenate([self.index, index]),
                     np.concatenate([self.movement, movement]),
                     np.concatenate([self.is_hv, is_hv]),
                     np.concatenate([self.dist_at_depart, dist_at_depart]),
                     np.concatenate([self.exit_dist, exit_dist]),
                     np.concatenate([self.odometer, np.full(len(index), np.nan)]))
