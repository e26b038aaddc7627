"""One step of the simulation as arrays: the only thing controllers and metrics read."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

GEOMETRY = ("xy", "angle", "lane")
"""The fields a simulation's snapshot computes only when one of them is first read."""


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

    @classmethod
    def with_geometry(cls, geometry: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]],
                      **fields: Any) -> Snapshot:
        """A snapshot of `fields` whose xy, angle and lane `geometry()` gives when one of them
        is first read: a controller that never reads them (the signals, `sumo-priority`) does
        not pay for them."""
        snap = object.__new__(cls)
        # straight into the instance dict: a frozen dataclass refuses setattr
        snap.__dict__.update(fields, _geometry=geometry)
        return snap

    def __getattr__(self, name: str) -> Any:  # called only for attributes not set yet
        geometry = self.__dict__.get("_geometry")
        if name not in GEOMETRY or geometry is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        for key, value in zip(GEOMETRY, geometry()):
            object.__setattr__(self, key, value)
        object.__delattr__(self, "_geometry")  # frees what the computation held
        return self.__dict__[name]
