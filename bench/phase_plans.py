"""Fixed-time signal: the `two-phase` plan (permissive lefts) against `split` (one approach at
a time), same demand and seed; prints the metrics table and the t_cross ratio split/two-phase."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from harl_aim.control.fixed_time import PHASE_PLANS, FixedTime, FixedTimeConfig
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.metrics import summarize
from harl_aim.report.table import markdown_table
from harl_aim.scenario import ScenarioConfig, build_scenario


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--flow", type=float, default=450.0, help="[veh/lane/h]")
    p.add_argument("--duration", type=float, default=900.0, help="measured time [s]")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    run = RunConfig(duration=args.duration, seed=args.seed)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        sc = build_scenario(ScenarioConfig(flow=args.flow), Path(tmp), end_time=run.end_time,
                            seed=run.seed)
        for plan in PHASE_PLANS:
            rec = run_scenario(sc, FixedTime(FixedTimeConfig(phase_plan=plan)), run)
            rows.append((plan, summarize(rec, run.warmup, run.end_time)))
    print(f"fixed-time at {args.flow:g} veh/lane/h, {args.duration:g} s measured, seed {run.seed}")
    print(markdown_table(rows))
    by_plan = dict(rows)
    ratio = by_plan["split"].t_cross_mean / by_plan["two-phase"].t_cross_mean
    print(f"t_cross_split_over_two_phase={ratio:.2f}")


if __name__ == "__main__":
    main()
