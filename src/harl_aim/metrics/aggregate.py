"""From per-vehicle records to the run's figures: the paper's C, t_cross, std_t, F, and
throughput, time loss and insertion backlog, all over the measured period only."""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, dataclass

import numpy as np

from harl_aim.metrics.recorder import Recorder
from harl_aim.scenario.demand import vehicle_id

#: Petrol density used to turn SUMO's fuel mass into volume [mg/ml] (EN 228: 720-775 kg/m^3).
PETROL_DENSITY_MG_PER_ML = 742.0


@dataclass(frozen=True)
class Summary:
    """Aggregates of one run; each is over vehicles or events of the measured period."""

    collisions_per_hour: float
    """C: collision events (each colliding pair once) per simulated hour."""
    t_cross_mean: float
    """Mean time from the front crossing the line 30 m before the stop line to the front
    leaving the junction, over vehicles that completed it [s]."""
    t_cross_std: float
    """std_t: population standard deviation of t_cross [s]."""
    fuel_ml_per_vehicle: float
    """F: mean fuel over the same window [ml/veh]."""
    throughput_veh_per_hour: float
    """Vehicles leaving the junction per hour, collided ones excluded [veh/h]."""
    time_loss_mean: float
    """Mean SUMO time loss over the whole trip of vehicles that arrived [s]."""
    backlog: int
    """Vehicles due to depart at the end that SUMO could not insert yet."""
    collisions: int
    vehicles_measured: int
    """Vehicles in t_cross and F."""
    vehicles_arrived: int
    deadlocked: int
    """1 if the run deadlocked in the measured period (docs/metrics.md, "Deadlock"), else 0."""
    deadlock_start_s: float
    """When the first such deadlock began: the first step of its stall [s]; NaN if none."""


def measured(rec: Recorder, warmup: float) -> np.ndarray:
    """Vehicles that entered the window after warm-up, completed it, and did not collide."""
    return (rec.t_enter >= warmup) & ~np.isnan(rec.t_exit) & ~rec.collided


def summarize(rec: Recorder, warmup: float, end_time: float) -> Summary:
    hours = (end_time - warmup) / 3600.0
    ok = measured(rec, warmup)
    t_cross = (rec.t_exit - rec.t_enter)[ok]
    fuel = rec.fuel_window_mg[ok] / PETROL_DENSITY_MG_PER_ML
    events = [c for c in rec.collisions if c.time >= warmup]
    left = (rec.t_exit >= warmup) & ~rec.collided
    arrived = rec.arrive >= warmup
    # a deadlock counts once it is recognized within the measured period or lasts into it
    deadlocks = [start for start, end in rec.stalls
                 if start + rec.deadlock_after <= end_time + 1e-9
                 and (np.isnan(end) or end >= warmup)]

    def mean(x: np.ndarray) -> float:
        return float(np.mean(x)) if len(x) else float("nan")

    return Summary(
        collisions_per_hour=len(events) / hours,
        t_cross_mean=mean(t_cross),
        t_cross_std=float(np.std(t_cross)) if len(t_cross) else float("nan"),
        fuel_ml_per_vehicle=mean(fuel),
        throughput_veh_per_hour=float(left.sum()) / hours,
        time_loss_mean=mean(rec.time_loss[arrived]),
        backlog=rec.pending,
        collisions=len(events),
        vehicles_measured=int(ok.sum()),
        vehicles_arrived=int(arrived.sum()),
        deadlocked=int(bool(deadlocks)),
        deadlock_start_s=deadlocks[0] if deadlocks else float("nan"),
    )


VEHICLE_COLUMNS = ("vehicle", "movement", "movement_name", "type", "depart_scheduled_s",
                   "depart_s", "t_enter_s",
                   "t_exit_s", "t_cross_s", "fuel_window_ml", "time_loss_s",
                   "arrive_s", "collided", "measured")


def vehicles_csv(rec: Recorder, movement: np.ndarray, is_hv: np.ndarray,
                 depart_scheduled: np.ndarray, warmup: float, names: list[str]) -> str:
    """Per-vehicle records as CSV text (empty cells for what did not happen); `names`: each
    movement's name."""
    ok = measured(rec, warmup)
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(VEHICLE_COLUMNS)

    def cell(x: float) -> str:
        return "" if np.isnan(x) else f"{x:.3f}"

    for k in range(len(movement)):
        w.writerow([vehicle_id(k), int(movement[k]), names[movement[k]],
                    "hv" if is_hv[k] else "cav",
                    cell(depart_scheduled[k]), cell(rec.depart[k]), cell(rec.t_enter[k]),
                    cell(rec.t_exit[k]), cell(rec.t_exit[k] - rec.t_enter[k]),
                    cell(rec.fuel_window_mg[k] / PETROL_DENSITY_MG_PER_ML),
                    cell(rec.time_loss[k]), cell(rec.arrive[k]), int(rec.collided[k]),
                    int(ok[k])])
    return out.getvalue()


def summary_dict(s: Summary) -> dict:
    return asdict(s)
