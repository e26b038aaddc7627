"""One step of the simulation as arrays: the only thing controllers and metrics read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Collision:
    """One collision event as SUMO reports it (each colliding pair once)."""

    time: float
    """Start of the step in which it happened (as in SUMO's collision output) [s]."""
    collider: int
    victim: int
    kind: str
    """SUMO's type: 'collision' (rear-end/lateral on a lane), 'junction', 'swap', ..."""
    lane: str
    pos: float


@dataclass(frozen=True)
class Snapshot:
    """All vehicles on the network after one step; row i of every array is the same vehicle."""

    time: float
    """Simulation time after the step [s]."""
    index: np.ndarray
    """(N,) vehicle index k (SUMO id `v{k}`), also the row in the demand arrays."""
    is_hv: np.ndarray
    """(N,) human-driven (True) or CAV (False)."""
    movement: np.ndarray
    """(N,) movement index of the vehicle's path."""
    xy: np.ndarray
    """(N, 2) front-bumper position [m]."""
    speed: np.ndarray
    """(N,) [m/s]."""
    angle: np.ndarray
    """(N,) heading, SUMO's convention: degrees clockwise from north."""
    lane: np.ndarray
    """(N,) lane code; `LaneTable.ids[code]` is SUMO's lane id."""
    dist_to_stop: np.ndarray
    """(N,) distance of the front to the stop line along the path [m]; negative past it."""
    fuel_rate: np.ndarray
    """(N,) fuel consumption over the last step [mg/s]; NaN where it was not read (outside
    the measurement window, unless the simulation reads fuel everywhere)."""
    departed: np.ndarray
    """Indices of vehicles inserted during this step."""
    arrived: np.ndarray
    """Indices of vehicles that completed their trip this step (collided ones excluded)."""
    collisions: tuple[Collision, ...]
    pending: int
    """Vehicles whose departure time has passed but that SUMO could not insert yet."""

    def __len__(self) -> int:
        return len(self.index)
