"""Where `reservation`'s time goes (docs/design.md, "Where `reservation`'s time goes"): one run
of the reservation core, then its own record of when each CAV first asked and when it was
granted, and the overlaps it counted. Prints t_cross, throughput, the lane fronts' mean wait
from first ask to grant and the share of them granted at their first ask.

    python scripts/aim_time_probe.py --hv-share 0 --flow 450 --seed 7 --set aim.margin=0
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from harl_aim.config import parse_settings
from harl_aim.control import make_controller
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.metrics import summarize
from harl_aim.scenario import ScenarioConfig, build_scenario


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--method", default="reservation")
    p.add_argument("--flow", type=float, default=450.0)
    p.add_argument("--hv-share", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--duration", type=float, default=900.0)
    p.add_argument("--warmup", type=float, default=120.0)
    p.add_argument("--set", action="append", default=[])
    args = p.parse_args()
    controller = make_controller(args.method, None, parse_settings(args.set))
    run = RunConfig(method=args.method, duration=args.duration, warmup=args.warmup,
                    seed=args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        scenario = build_scenario(ScenarioConfig(flow=args.flow, hv_share=args.hv_share),
                                  Path(tmp), end_time=run.end_time, seed=run.seed)
        rec = run_scenario(scenario, controller, run)
    s = summarize(rec, run.warmup, run.end_time)
    asked, granted = controller.first_asked, controller.granted_at
    both = ~np.isnan(asked) & ~np.isnan(granted)
    wait = granted[both] - asked[both]
    print(f"{args.method} {' '.join(args.set) or '(defaults)'} at {args.flow:g} veh/lane/h, "
          f"HV share {args.hv_share:g}, seed {args.seed}: t_cross {s.t_cross_mean:.2f} s, "
          f"throughput {s.throughput_veh_per_hour:.0f} veh/h, C {s.collisions_per_hour:.1f}/h, "
          f"wait first ask to grant {wait.mean():.2f} s, granted at first ask "
          f"{100 * np.mean(wait < 1e-9):.0f} %, overlaps {controller.overlaps}")


if __name__ == "__main__":
    main()
