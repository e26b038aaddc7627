"""The expected reservation table over conflict points (the paper's Algorithm 1)."""

from harl_aim.reservation.table import (
    ASSIGNED,
    HOLD,
    UNASSIGNED,
    ReservationBuilder,
    ReservationConfig,
    ReservationTable,
)

__all__ = ["ASSIGNED", "HOLD", "UNASSIGNED", "ReservationBuilder", "ReservationConfig",
           "ReservationTable"]
