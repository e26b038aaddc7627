"""Seeded demand: Poisson arrivals on every incoming lane, a movement and a type per vehicle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.scenario.netfile import NetFile


@dataclass(frozen=True)
class Demand:
    """Every vehicle of a run, sorted by departure; vehicle k has SUMO id `vehicle_id(k)`."""

    depart: np.ndarray
    """(V,) scheduled departure [s]."""
    movement: np.ndarray
    """(V,) movement index."""
    is_hv: np.ndarray
    """(V,) True for a human-driven vehicle, False for a CAV."""

    def __len__(self) -> int:
        return len(self.depart)


def vehicle_id(k: int) -> str:
    return f"v{k}"


def vehicle_index(vid: str) -> int:
    """Inverse of `vehicle_id`, cheap enough for the per-step path."""
    return int(vid[1:])


def lane_choices(net: NetFile, turn_share: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per incoming lane: its movements and the probability of each.

    Turning movements share `turn_share` equally, straight ones the rest; a lane that has only
    one kind sends all its vehicles there.
    """
    out = {}
    for lane in sorted({m.from_lane for m in net.movements}):
        ms = [m for m in net.movements if m.from_lane == lane]
        straight = np.array([m.direction == "s" for m in ms])
        n_s, n_t = int(straight.sum()), int((~straight).sum())
        if n_s == 0 or n_t == 0:
            p = np.full(len(ms), 1.0 / len(ms))
        else:
            p = np.where(straight, (1 - turn_share) / n_s, turn_share / n_t)
        out[lane] = (np.array([m.index for m in ms]), p)
    return out


def poisson_demand(net: NetFile, flow: float, hv_share: float, turn_share: float,
                   end_time: float, seed: int) -> Demand:
    """Arrivals with exponential gaps of mean 3600/flow s on each incoming lane until end_time."""
    rng = np.random.default_rng(seed)
    rate = flow / 3600.0
    departs, moves = [], []
    for _lane, (movements, p) in lane_choices(net, turn_share).items():
        # draw enough gaps in one go; the expected count plus a wide margin
        n = int(rate * end_time + 10 * np.sqrt(rate * end_time + 1) + 10)
        times = np.cumsum(rng.exponential(1.0 / rate, size=n))
        times = times[times < end_time]
        departs.append(times)
        moves.append(rng.choice(movements, size=len(times), p=p))
    depart = np.concatenate(departs)
    movement = np.concatenate(moves)
    order = np.argsort(depart, kind="stable")
    is_hv = rng.random(len(depart)) < hv_share
    return Demand(depart[order], movement[order], is_hv)
