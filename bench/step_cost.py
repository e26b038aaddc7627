"""Cost per simulation step of our work (snapshot + expected reservation table + the
observations of every CAV) against SUMO's own step, at 1200 veh/lane/h with every vehicle a
CAV, both timed in the same run; the last line is `ratio=<ours/bare>`.

The snapshot is built every step (the metrics need it); the table and the observations at
every lower decision (0.5 s, every 5th step), when the agents act and are rewarded, as the
environment does. Their cost is spread over the simulation steps: the total work per
simulated second is what counts.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from harl_aim.reservation import ReservationBuilder
from harl_aim.rl.hierarchy import LOWER_DT
from harl_aim.rl.observations import ObservationBuilder
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.sim.simulation import Simulation


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--warmup", type=float, default=300.0, help="untimed simulated time [s]")
    p.add_argument("--steps", type=int, default=3000, help="timed steps")
    args = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="step_cost_") as tmp:
        sc = build_scenario(ScenarioConfig(flow=1200.0, hv_share=0.0), Path(tmp),
                            end_time=args.warmup + args.steps * 0.1 + 1.0, seed=1)
        tables, observer = ReservationBuilder(sc.conflicts), ObservationBuilder(sc)
        sumo_s = ours_s = 0.0
        vehicles = []
        with Simulation(sc) as sim:
            native_step = sim._sumo.simulationStep
            spent = [0.0]

            def timed_step() -> None:  # SUMO's own step, timed apart from ours
                t = time.perf_counter()
                native_step()
                spent[0] += time.perf_counter() - t

            sim._sumo.simulationStep = timed_step
            try:
                for _ in range(round(args.warmup / 0.1)):
                    sim.step()
                every = round(LOWER_DT / sc.step_length)
                for i in range(args.steps):
                    spent[0] = 0.0
                    t0 = time.perf_counter()
                    snap = sim.step()
                    if i % every == 0:
                        table = tables.build(snap.movement, snap.dist_to_stop, snap.speed,
                                             sc.vehicles.length)
                        observer.observe(snap, table, np.flatnonzero(~snap.is_hv))
                    total = time.perf_counter() - t0
                    sumo_s += spent[0]
                    ours_s += total - spent[0]
                    vehicles.append(len(snap))
            finally:
                sim._sumo.simulationStep = native_step
    bare, ours = sumo_s / args.steps * 1e3, ours_s / args.steps * 1e3
    print(f"step cost at 1200 veh/lane/h, all CAVs, {args.steps} steps after "
          f"{args.warmup:g} s, mean {np.mean(vehicles):.0f} vehicles (all agents)")
    print(f"bare_sumo_ms_per_step={bare:.3f}")
    print(f"ours_ms_per_step={ours:.3f}  (snapshot every step, table and observations every "
          f"{LOWER_DT:g} s)")
    print(f"ratio={ours / bare:.2f}")


if __name__ == "__main__":
    main()
