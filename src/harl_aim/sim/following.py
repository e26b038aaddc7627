"""Following a vehicle of another movement from the same entrance lane into the junction.

Once a CAV's right-of-way checks are off, SUMO's car following sees no leader on another
internal lane, though two paths that leave one lane run side by side for some metres past the
line (`shared_stretches`). A CAV behind a vehicle that turned the other way then drives into
its rear where the two have not parted yet: a left-turner behind a straight HV creeping into
the junction, say. `LaneFollowing` finds those pairs in a snapshot and the fastest speed at
which each follower can still stop behind its vehicle; the reservation core (control/aim.py)
and the learned methods' decisions (rl/process.py, `DecisionConfig.follow_lanes`) cap their
CAVs' speeds by it.
"""

from __future__ import annotations

import numpy as np

from harl_aim.scenario.conflicts import shared_stretches
from harl_aim.scenario.netfile import NetFile
from harl_aim.sim.snapshot import Snapshot

_NO_ROWS = np.zeros(0, dtype=np.int64)


class LaneFollowing:
    """The shared stretches of one net's movements, and who follows whom in them."""

    def __init__(self, net: NetFile, clearance: float, length: float, decel: float) -> None:
        """`clearance`: two paths closer than this still share their stretch (a vehicle's
        width plus a gap) [m]; `length` [m] and `decel` [m/s^2]: the vehicles'."""
        self.shared = shared_stretches(net, clearance)
        """(M, M) how far past the line a vehicle of the second movement still follows one of
        the first, which left the same entrance lane [m]; NaN for movements of other lanes."""
        self.length, self.decel = length, decel

    def ahead(self, snap: Snapshot, gap: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each vehicle with each vehicle of another movement from its entrance lane that has
        crossed the line, whose rear is still within their shared stretch and less than `gap`
        [m] behind the first's front, if at all: (snapshot row, snapshot row of the one
        ahead, gap from the first's front to its rear [m])."""
        past = -snap.dist_to_stop
        inner = np.flatnonzero(past > 0)
        if len(inner) == 0:
            return _NO_ROWS, _NO_ROWS, np.zeros(0)
        m = snap.movement
        stretch = self.shared[m[inner][None, :], m[:, None]]  # NaN: another lane
        rear = past[inner][None, :] - self.length
        to_rear = rear - past[:, None]
        r, q = np.nonzero((to_rear > -gap) & (rear < stretch))
        return r, inner[q], to_rear[r, q]

    def allowed(self, snap: Snapshot, rows: np.ndarray,
                ahead: tuple[np.ndarray, np.ndarray, np.ndarray], gap: float,
                lag: float) -> np.ndarray:
        """For the vehicles in `rows`: the fastest speed [m/s] at which each can still stop
        `gap` [m] behind the vehicles `ahead` finds for it (inf where there is none), both
        braking at `decel`, when the speed set now acts `lag` [s] late."""
        out = np.full(len(snap), np.inf)
        r, q, to_rear = ahead
        if len(r):
            free = np.maximum(0.0, to_rear - gap - snap.speed[r] * lag)
            np.minimum.at(out, r, np.sqrt(snap.speed[q] ** 2 + 2 * self.decel * free))
        return out[rows]
