"""What every decision step needs, built once from a snapshot: the reservation table, each
vehicle's zone, the CAVs that are agents (in the area or the junction) and their observations.
Shared by the PettingZoo environment and the hierarchical trainer's interface."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.reservation import UNASSIGNED, ReservationBuilder, ReservationTable
from harl_aim.rl.hierarchy import AREA, JUNCTION, zone_of
from harl_aim.rl.observations import ObservationBuilder, Observations
from harl_aim.scenario.build import Scenario
from harl_aim.sim.snapshot import Snapshot


@dataclass(frozen=True)
class DecisionState:
    table: ReservationTable
    """Rows are the snapshot's rows."""
    zone: np.ndarray
    """(N,) AREA, JUNCTION or OUTSIDE per snapshot row."""
    rows: np.ndarray
    """Snapshot rows of the CAVs in the area or the junction (the agents)."""
    obs: Observations
    """Observations of those CAVs, in the order of `rows`."""


def decision_state(snap: Snapshot, scenario: Scenario, tables: ReservationBuilder,
                   observer: ObservationBuilder, assigned: np.ndarray,
                   control_zone: float) -> DecisionState:
    """Build the state of one decision step; `assigned` (per vehicle index, updated here)
    remembers who was assigned at the previous step, for the table's HOLD rule."""
    table = tables.build(snap.movement, snap.dist_to_stop, snap.speed, scenario.vehicles.length,
                         assigned[snap.index])
    assigned[snap.index] = table.status != UNASSIGNED
    zone = zone_of(snap.dist_to_stop, scenario.net.path_lengths[snap.movement], control_zone)
    rows = np.flatnonzero(~snap.is_hv & np.isin(zone, (AREA, JUNCTION)))
    return DecisionState(table, zone, rows, observer.observe(snap, table, rows))
