"""LQF's minimum green: t_cross and the other metrics for 10, 20 and 30 s at one flow, same
demand and seed (the measurement behind the choice in docs/design.md).

    python scripts/lqf_min_green.py 450
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from harl_aim.control.lqf import LongestQueueFirst, LQFConfig
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.metrics import summarize
from harl_aim.report.table import markdown_table
from harl_aim.scenario import ScenarioConfig, build_scenario


def main(flow: float) -> None:
    run = RunConfig(duration=900.0, seed=1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        sc = build_scenario(ScenarioConfig(flow=flow), Path(tmp), end_time=run.end_time,
                            seed=run.seed)
        for min_green in (10.0, 20.0, 30.0):
            rec = run_scenario(sc, LongestQueueFirst(LQFConfig(min_green=min_green)), run)
            rows.append((f"lqf min green {min_green:g} s",
                         summarize(rec, run.warmup, run.end_time)))
    print(f"flow {flow:g} veh/lane/h, 900 s measured, seed 1")
    print(markdown_table(rows))


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 450.0)
