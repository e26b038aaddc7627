"""Maps SUMO lane ids to codes and a vehicle's lane position to its distance to the stop line."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.scenario.netfile import NetFile

INCOMING, INTERNAL, OUTGOING, OTHER = 0, 1, 2, 3


@dataclass(frozen=True)
class LaneTable:
    """Per lane code: kind, and the terms of dist = base - pos - exit_factor * path_length."""

    ids: tuple[str, ...]
    code: dict[str, int]
    kind: np.ndarray
    base: np.ndarray
    exit_factor: np.ndarray
    path_length: np.ndarray
    """(M,) path length of each movement [m]."""

    @classmethod
    def from_net(cls, net: NetFile) -> LaneTable:
        ids = tuple(net.lanes)
        code = {lane: i for i, lane in enumerate(ids)}
        kind = np.full(len(ids), OTHER)
        base = np.zeros(len(ids))
        exit_factor = np.zeros(len(ids))
        for m in net.movements:
            i = code[m.from_lane]
            kind[i], base[i] = INCOMING, net.lanes[m.from_lane].length
            offset = 0.0
            for lane in m.internal_lanes:
                i = code[lane]
                if kind[i] == INTERNAL and base[i] != -offset:
                    raise ValueError(f"internal lane {lane} lies on two movements' paths")
                kind[i], base[i] = INTERNAL, -offset
                offset += net.lanes[lane].length
            i = code[m.to_lane]
            kind[i], exit_factor[i] = OUTGOING, 1.0
        return cls(ids, code, kind, base, exit_factor, net.path_lengths)

    def dist_to_stop(self, lane: np.ndarray, pos: np.ndarray, movement: np.ndarray) -> np.ndarray:
        return self.base[lane] - pos - self.exit_factor[lane] * self.path_length[movement]
