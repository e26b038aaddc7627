"""Steps/s of bare SUMO (libsumo, nothing but simulationStep) against the same high-flow run
through our layer (Simulation snapshots + Recorder metrics + the fixed-time controller), both
timed over the same simulated interval after a warm-up; the last line is `ratio=<ours/bare>`.

The bare run gets the fixed-time controller's plan as a native SUMO program, so both carry
the same traffic. The machine is shared and its speed drifts between runs, so the kinds
alternate and the ratio is the median over repeats of ours/bare, each pair run back to back.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from harl_aim.scenario import FLOW_LEVELS, Scenario, ScenarioConfig, build_scenario

FLOW = FLOW_LEVELS["high"]
STEP_LENGTH = 0.1
WARMUP = 300.0  # s; long enough at high flow for the approaches to fill up before timing
SEED = 1
METHOD = "fixed-time"
# the bare loop reads the vehicle count only this often, so the probe stays out of its cost
COUNT_EVERY = 50


@dataclass(frozen=True)
class Result:
    seconds: float
    """Wall time of the timed steps [s]."""
    steps: int
    mean_vehicles: float

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.seconds


def warmup_steps() -> int:
    return round(WARMUP / STEP_LENGTH)


def native_fixed_time_program(libsumo, scenario: Scenario) -> None:
    """Give SUMO the fixed-time controller's own plan as a native program, so that the bare
    run carries the same traffic as ours without any Python per step."""
    import numpy as np

    from harl_aim.control.fixed_time import FixedTime

    net = scenario.net_signalized
    tls = net.junction_id
    by_lanes = {(m.from_lane, m.to_lane): m.index for m in net.movements}
    links = np.array([by_lanes[(link[0][0], link[0][1])]
                      for link in libsumo.trafficlight.getControlledLinks(tls)])
    plan = FixedTime()
    plan.reset(scenario, links)
    phases = [libsumo.trafficlight.Phase(duration, state) for duration, state in plan.program]
    libsumo.trafficlight.setProgramLogic(tls, libsumo.trafficlight.Logic("bench", 0, 0, phases))
    libsumo.trafficlight.setProgram(tls, "bench")


def run_bare(scenario: Scenario, steps: int) -> Result:
    """libsumo alone on the signalized config, running the fixed-time plan natively."""
    import libsumo

    from harl_aim.scenario.tools import binary

    libsumo.start([binary("sumo"), "-c", str(scenario.sumocfg_signalized)])
    try:
        native_fixed_time_program(libsumo, scenario)
        for _ in range(warmup_steps()):
            libsumo.simulationStep()
        counts: list[int] = []
        t0 = time.perf_counter()
        for i in range(steps):
            libsumo.simulationStep()
            if i % COUNT_EVERY == 0:
                counts.append(libsumo.vehicle.getIDCount())
        seconds = time.perf_counter() - t0
    finally:
        libsumo.close()
    return Result(seconds, steps, statistics.fmean(counts))


def run_ours(scenario: Scenario, steps: int) -> Result:
    """The per-step body of `harl_aim.evaluate.run_scenario`, with a timer after the warm-up."""
    from harl_aim.control import make_controller
    from harl_aim.evaluate import RunConfig, control_step
    from harl_aim.metrics import Recorder
    from harl_aim.sim.simulation import Simulation

    run = RunConfig(method=METHOD, warmup=WARMUP, duration=steps * STEP_LENGTH,
                    step_length=STEP_LENGTH, seed=SEED)
    controller = make_controller(run.method)
    rec = Recorder(len(scenario.demand), scenario.net.path_lengths, run.step_length,
                   run.window_start)
    n_vehicles = 0
    with Simulation(scenario, signalized=controller.signalized) as sim:
        controller.reset(scenario, sim.signal_links)
        n_warm = warmup_steps()
        t0 = 0.0
        for i in range(n_warm + steps):
            if i == n_warm:
                t0 = time.perf_counter()
            snap = control_step(sim, controller, rec)
            if i >= n_warm:
                n_vehicles += len(snap.index)
        seconds = time.perf_counter() - t0
    return Result(seconds, steps, n_vehicles / steps)


def _child(kind: str, scenario: Scenario, steps: int, queue: mp.Queue) -> None:
    queue.put(run_bare(scenario, steps) if kind == "bare" else run_ours(scenario, steps))


def measure(ctx: mp.context.SpawnContext, kind: str, scenario: Scenario, steps: int) -> Result:
    """One run in a fresh process: libsumo holds one simulation per process."""
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(kind, scenario, steps, queue))
    proc.start()
    result = queue.get()  # before join: a child blocks on exit until its queue is drained
    proc.join()
    if proc.exitcode != 0:
        raise RuntimeError(f"{kind} run exited with code {proc.exitcode}")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5, help="runs of each kind (default 5)")
    parser.add_argument("--steps", type=int, default=6000,
                        help="timed steps after the warm-up (default 6000)")
    args = parser.parse_args()
    if args.repeats < 1 or args.steps < 1:
        parser.error("--repeats and --steps must be at least 1")

    started = time.perf_counter()
    end_time = WARMUP + args.steps * STEP_LENGTH
    with tempfile.TemporaryDirectory(prefix="sim_speed_") as tmp:
        scenario = build_scenario(ScenarioConfig(flow=FLOW), Path(tmp), end_time=end_time,
                                  seed=SEED, step_length=STEP_LENGTH)
        print(f"sim speed: bare libsumo vs Simulation+Recorder+{METHOD}, flow={FLOW:g} veh/lane/h,"
              f" step={STEP_LENGTH} s, warm-up {WARMUP:g} s untimed, timed {args.steps} steps"
              f" ({args.steps * STEP_LENGTH:g} s), {args.repeats} repeats")
        ctx = mp.get_context("spawn")
        results: dict[str, list[Result]] = {"bare": [], "ours": []}
        # alternate the kinds so that a slow phase of the shared machine hits both alike
        for rep in range(1, args.repeats + 1):
            for kind in ("bare", "ours"):
                r = measure(ctx, kind, scenario, args.steps)
                results[kind].append(r)
                print(f"repeat {rep}/{args.repeats} {kind}: {r.steps_per_s:.1f} steps/s "
                      f"({r.seconds:.2f} s, mean vehicles {r.mean_vehicles:.1f})", flush=True)

    bare = statistics.median(r.steps_per_s for r in results["bare"])
    ours = statistics.median(r.steps_per_s for r in results["ours"])
    pairs = list(zip(results["ours"], results["bare"]))
    ratio = statistics.median(o.steps_per_s / b.steps_per_s for o, b in pairs)
    bare_veh = statistics.fmean(r.mean_vehicles for r in results["bare"])
    ours_veh = statistics.fmean(r.mean_vehicles for r in results["ours"])
    print(f"bare_steps_per_s={bare:.1f}")
    print(f"ours_steps_per_s={ours:.1f}")
    print(f"mean_vehicles bare={bare_veh:.1f} ours={ours_veh:.1f}")
    print(f"total_wall_s={time.perf_counter() - started:.1f}")
    print(f"ratio={ratio:.2f}")


if __name__ == "__main__":
    main()
