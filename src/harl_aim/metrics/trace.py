"""Trajectories of every vehicle over a time window, step by step (time, vehicle, movement,
distance to the stop line, speed, HV or CAV), for time-space diagrams and the occupancy of the
conflict points. Kept apart from the Recorder: a trace is large, and only a few runs need one."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from harl_aim.io import atomic_write_text
from harl_aim.sim.snapshot import Snapshot

TRACE_COLUMNS = ("time_s", "vehicle", "movement", "dist_to_stop_m", "speed_m_s", "is_hv")


class Trace:
    def __init__(self, start: float, end: float) -> None:
        self.start, self.end = start, end
        self._parts: list[np.ndarray] = []

    def update(self, snap: Snapshot) -> None:
        if not self.start <= snap.time <= self.end or not len(snap.index):
            return
        self._parts.append(np.column_stack([
            np.full(len(snap.index), snap.time), snap.index, snap.movement, snap.dist_to_stop,
            snap.speed, snap.is_hv]))

    def rows(self) -> np.ndarray:
        return np.concatenate(self._parts) if self._parts else np.zeros((0, len(TRACE_COLUMNS)))

    def write(self, path: Path) -> Path:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(TRACE_COLUMNS)
        for t, k, m, d, v, hv in self.rows():
            w.writerow([f"{t:.1f}", int(k), int(m), f"{d:.2f}", f"{v:.2f}", int(hv)])
        atomic_write_text(path, buf.getvalue())
        return path


def read_trace(path: Path) -> np.ndarray:
    """(rows, 6) array in TRACE_COLUMNS order."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data.reshape(-1, len(TRACE_COLUMNS))
