"""Look inside the expected reservation table while `examples/table_rule.py` drives (the
figures of docs/results-learning.md, "The table's own rule"):

    python scripts/table_probe.py POLICY --flow 450 --hv-share 0.2 --at 1300
        the vehicles within 40 m of their stop line at the first decision from that time on,
        in assignment order, with their speed, clash flags and status (what a locked junction
        holds);
    python scripts/table_probe.py POLICY --flow 900 --hv-share 0.2 --until 900 --every 10
        at the first decision from 300 s on and every 10 s after: the CAVs in the control
        zone, how many clash, and the
        vehicles whose claim on some point runs to the horizon's end (their count, median
        speed and HV share), averaged over the samples.

POLICY is a `harl` policy file; its decision settings (table, HOLD rule, period) are used and
its networks are not, unless `--learned` has them drive instead of the rule (what a learned
policy's locked junction holds). Seed 1, the default net, no warm-up; the arrivals are those of a
`harl-aim evaluate` run at seed 1 with the default warm-up and duration (they depend on where
the demand ends), so `--at` looks inside that run. Run from the repository's root.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # `examples` imports from the repository's root

from harl_aim.control.base import make_controller  # noqa: E402
from harl_aim.evaluate import RunConfig, run_scenario  # noqa: E402
from harl_aim.scenario import ScenarioConfig, build_scenario  # noqa: E402
from harl_aim.sim.snapshot import Snapshot  # noqa: E402

RULE = "examples.table_rule:TableRule"
SAMPLES_FROM_S = 300.0
MAX_PERIOD_S = 2.0
"""The longest decision period a policy may have (`DecisionConfig.decision_period`)."""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("policy", type=Path, help="a harl policy file (its decision settings)")
    p.add_argument("--flow", type=float, default=900.0, help="[veh/lane/h]")
    p.add_argument("--hv-share", type=float, default=0.2)
    p.add_argument("--at", type=float, help="list the vehicles near the line at this time [s]")
    p.add_argument("--near", type=float, default=40.0,
                   help="--at lists the vehicles this close to their line [m]")
    p.add_argument("--until", type=float, default=900.0, help="simulate this long [s]")
    p.add_argument("--every", type=float, default=10.0, help="sample period [s]")
    p.add_argument("--learned", action="store_true",
                   help="the policy's networks drive (harl), not the table's rule")
    args = p.parse_args(argv)
    if not args.policy.is_file():
        print(f"table_probe: {args.policy} is not a policy file", file=sys.stderr)
        return 2
    if (args.at is not None and args.at <= 0) or args.until <= SAMPLES_FROM_S or args.every <= 0 \
            or args.near <= 0:
        print(f"table_probe: --at must be > 0, --until > {SAMPLES_FROM_S:g} s, --every > 0 and "
              "--near > 0", file=sys.stderr)
        return 2
    method = "harl" if args.learned else RULE
    controller = make_controller(method, str(args.policy))
    end = args.at + MAX_PERIOD_S if args.at is not None else args.until  # a decision comes
    run = RunConfig(method=method, duration=end, warmup=0.0, seed=1)
    demand_end = max(run.end_time, RunConfig(method=method).end_time)  # evaluate's arrivals
    with tempfile.TemporaryDirectory() as tmp:
        scenario = build_scenario(ScenarioConfig(flow=args.flow, hv_share=args.hv_share),
                                  Path(tmp) / "scenario", end_time=demand_end, seed=1,
                                  step_length=run.step_length)
        names = [m.name for m in scenario.net.movements]
        samples: list[tuple[float, ...]] = []
        due = [args.at if args.at is not None else SAMPLES_FROM_S]

        def watch(snap: Snapshot) -> None:
            process = getattr(controller, "process", None)
            if process is None or process.snap is not snap or snap.time < due[0]:
                return  # the table is built at decisions only: look at the one due
            if args.at is not None:
                _list_near(process.table, snap, names, args.near)
                due[0] = np.inf
            else:
                samples.append(_claims(process.table, snap, process.config.control_zone))
                due[0] += args.every

        run_scenario(scenario, controller, run, watch=watch)
    if args.at is None:
        a = np.array(samples)
        print(f"{len(a)} samples: {a[:, 0].mean():.1f} CAVs in the control zone, "
              f"{a[:, 1].mean():.1f} of them clashing; {a[:, 2].mean():.1f} vehicles hold a "
              f"point's last slot, median speed {np.nanmedian(a[:, 3]):.2f} m/s, "
              f"{100 * np.nanmean(a[:, 4]):.0f} % of them HVs")
    return 0


def _list_near(table, snap: Snapshot, names: list[str], near_m: float) -> None:
    near = np.flatnonzero(snap.dist_to_stop < near_m)
    print(f"t = {snap.time:.1f} s, the vehicles within {near_m:g} m of their line, in "
          "assignment order:")
    for r in near[np.argsort(table.rank[near])]:
        print(f"  {'HV ' if snap.is_hv[r] else 'CAV'} {names[snap.movement[r]]:28s} "
              f"d = {snap.dist_to_stop[r]:6.1f} m  v = {snap.speed[r]:5.2f} m/s  "
              f"rank {table.rank[r]}  clash {bool(table.clash[r])}  "
              f"clashed {bool(table.clashed[r])}  status {int(table.status[r])}")


def _claims(table, snap: Snapshot, zone: float) -> tuple[float, ...]:
    to_end = np.unique(table.holder[:, -1][table.holder[:, -1] >= 0])
    in_zone = ~snap.is_hv & (snap.dist_to_stop > 0) & (snap.dist_to_stop <= zone)
    return (in_zone.sum(), (table.clash & in_zone).sum(), len(to_end),
            np.median(snap.speed[to_end]) if len(to_end) else np.nan,
            snap.is_hv[to_end].mean() if len(to_end) else np.nan)


if __name__ == "__main__":
    sys.exit(main())
