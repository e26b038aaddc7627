"""HARL's decision process over a real rollout: per-role batches, decision times, held upper
actions, period-summed rewards, outcomes."""

from contextlib import closing

import numpy as np
import pytest

from harl_aim.errors import UsageError
from harl_aim.reservation import ASSIGNED
from harl_aim.rl.hierarchy import AGENTS, AREA, JUNCTION, N_RATIO, speed_change_bounds
from harl_aim.rl.process import SINGLE, DecisionConfig, HierarchicalProcess, SingleLevelProcess
from harl_aim.rl.rollout import Rollout
from harl_aim.scenario import ScenarioConfig, build_scenario

pytestmark = pytest.mark.sumo


def test_roles_decision_times_and_outcomes(tmp_path):
    sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.3), tmp_path, end_time=120.0,
                        seed=4)
    core = HierarchicalProcess(sc, end_time=110.0)
    rollout = Rollout(core, start=20.0)
    rollout.reset()
    assert core.time == pytest.approx(20.0) and core.steps_per_decision == 5
    assert core.obs_dims() == {1: 16 * 60, 2: 16 * 60 + 1, 3: 16 * 6 + 675, 4: 16 * 6 + 676}
    rng = np.random.default_rng(0)
    n_c = len(sc.net.movements)
    dims = {1: n_c * 60, 2: n_c * 60 + 1, 3: n_c * 6 + 675, 4: n_c * 6 + 676}
    last_upper: dict[tuple[int, int], int] = {}
    held: dict[int, float] = {}
    left_area: set[int] = set()
    step = collisions = 0
    try:
        while not rollout.done:
            upper = core.batches()
            assert set(upper) == {1, 3}
            acts = {}
            for agent, batch in upper.items():
                assert batch.obs.shape == (len(batch.vehicles), dims[agent])
                spec = AGENTS[agent]
                acts[agent] = rng.uniform(spec.low, spec.high, len(batch.vehicles))
                for k, a in zip(batch.vehicles.tolist(), acts[agent]):
                    if (k, agent) in last_upper:  # the same zone: exactly N lower steps later
                        assert step - last_upper[(k, agent)] == N_RATIO
                    last_upper[(k, agent)] = step
                    held[k] = a
            assert core.take(acts) is None  # the lower level comes next
            lower = core.batches()
            assert set(lower) == {2, 4}
            in_zone = set(core.snap.index[core.rows].tolist())
            assert set(lower[2].vehicles.tolist()) | set(lower[4].vehicles.tolist()) == in_zone
            assert not set(lower[2].vehicles.tolist()) & set(lower[4].vehicles.tolist())
            for agent in (2, 4):
                b = lower[agent]
                assert b.obs.shape == (len(b.vehicles), dims[agent])
                # the lower agent sees the upper action held since its last decision
                np.testing.assert_allclose(b.obs[:, -1], [held[k] for k in b.vehicles.tolist()],
                                           rtol=1e-6)
            t_before = core.time
            out = rollout.step(*core.take({a: rng.uniform(AGENTS[a].low, AGENTS[a].high,
                                                          len(b.vehicles))
                                           for a, b in lower.items()}))
            assert core.time == pytest.approx(t_before + 0.5)
            for agent in (1, 3):
                o = out[agent]
                assert np.all(o.reward <= 50.0) and np.all(o.reward >= -300.0 * N_RATIO)
            left_area |= set(out[1].vehicles[out[1].done].tolist())
            # a CAV leaving the area ends agent 1's task with +50 in its last step, after at most
            # N - 1 steps of -1 (in the area) or -300 (clashed)
            possible = {50.0 - a - 300.0 * b for a in range(N_RATIO) for b in range(N_RATIO)
                        if a + b <= N_RATIO - 1}
            finished = out[1].done & ~out[1].collided
            assert set(out[1].reward[finished].tolist()) <= possible
            collisions += int(out[2].collided.sum() + out[4].collided.sum())
            step += 1
        assert left_area, "CAVs crossed from the area into the junction"
        print(f"random policy: {collisions} CAVs in collisions")
        assert out[1].truncated and out[2].truncated
        core.take({a: np.zeros(len(b.vehicles)) for a, b in core.batches().items()})
        with pytest.raises(ValueError, match="needs"):
            core.take({2: np.zeros(len(core.batches()[2].vehicles) + 1)})
    finally:
        rollout.close()


def _random_decision(core, twin, rng):
    """Both levels of one decision with random actions, taken by `core` and by its `twin` fed
    the same ones; core's command."""
    for _level in range(2):
        acts = {a: rng.uniform(AGENTS[a].low, AGENTS[a].high, len(b.vehicles))
                for a, b in core.batches().items()}
        assert twin.batches().keys() == acts.keys()
        command, shadow = core.take(acts), twin.take(acts)
    assert shadow is not None
    return command


def _step_both(rollout, twin, command):
    """Step the rollout and advance the twin on the same snapshot: (outcomes, twin's)."""
    out = rollout.step(*command)
    collided = {int(k) for o in out.values() for k in o.vehicles[o.collided]}
    return out, twin.advance(rollout.process.snap, collided)


def test_safety_rewards_add_collision_and_waiting_costs(tmp_path):
    """The `safety` scheme earns what `paper` earns on the same decisions, plus -1000 per
    collision and a waiting cost that grows with the time waited (upper agents only)."""
    sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.3), tmp_path, end_time=100.0,
                        seed=5)
    core = HierarchicalProcess(sc, end_time=90.0, rewards="safety")
    paper = HierarchicalProcess(sc, end_time=90.0)  # fed the same snapshots and actions
    scheme = core.rewards
    rollout = Rollout(core, start=20.0)
    rollout.reset()
    paper.begin(core.snap)
    rng = np.random.default_rng(1)
    waited = hits = 0
    try:
        while not rollout.done:
            out, ref = _step_both(rollout, paper, _random_decision(core, paper, rng))
            for agent, o in out.items():
                np.testing.assert_array_equal(o.vehicles, ref[agent].vehicles)
                extra = o.reward - ref[agent].reward
                if agent in (2, 4):  # lower agents: the collision cost alone
                    np.testing.assert_allclose(extra, np.where(o.collided, -1000.0, 0.0))
                else:
                    waiting = extra + np.where(o.collided, 1000.0, 0.0)
                    assert np.all(waiting <= 1e-9)
                    assert np.all(waiting >= -scheme.wait_cap * N_RATIO - 1e-9)
                    waited += int((waiting < 0).sum())
                hits += int(o.collided.sum())
        assert waited, "random actions stop some CAVs, and waiting costs"
        print(f"{waited} upper outcomes with a waiting cost, {hits} with a collision")
    finally:
        rollout.close()


def test_slots_rewards_charge_the_area_agents_for_an_unbooked_entry(tmp_path):
    """`slots` earns what `safety` earns on the same decisions, plus -1000 to agents 1 and 2
    for each CAV that crossed the stop line without a clear slot at the decision before."""
    sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.3), tmp_path, end_time=100.0,
                        seed=5)
    core = HierarchicalProcess(sc, end_time=90.0, rewards="slots")
    safety = HierarchicalProcess(sc, end_time=90.0, rewards="safety")
    rollout = Rollout(core, start=20.0)
    rollout.reset()
    safety.begin(core.snap)
    rng = np.random.default_rng(2)
    charged = booked_entries = 0
    try:
        while not rollout.done:
            command = _random_decision(core, safety, rng)
            in_area = core.snap.index[(core.zone == AREA) & ~core.snap.is_hv]
            clear = set(core.snap.index[core.table.status == ASSIGNED].tolist())
            out, ref = _step_both(rollout, safety, command)
            entered = set(core.snap.index[core.zone == JUNCTION].tolist()) & set(in_area.tolist())
            unbooked = entered - clear
            booked_entries += len(entered & clear)
            for agent, o in out.items():
                np.testing.assert_array_equal(o.vehicles, ref[agent].vehicles)
                due = np.isin(o.vehicles, list(unbooked)) if agent in (1, 2) else False
                np.testing.assert_allclose(o.reward - ref[agent].reward,
                                           np.where(due, -1000.0, 0.0))
                charged += int(np.sum(due))
        assert charged, "random actions take some CAVs over the line without a slot"
        print(f"{charged} outcomes charged for an unbooked entry, {booked_entries} booked entries")
    finally:
        rollout.close()


def test_an_evaluation_takes_mkls_compatible_path_whatever_the_processor(tmp_path):
    """The shipped policy's forward passes give the same bits on any x86 CPU only on MKL's
    COMPATIBLE path; `evaluate` pins it in a process that has run no product yet (MKL's own
    state, read through the symbol that torch's MKL exports)."""
    import ctypes
    import os
    import subprocess
    import sys

    import torch

    try:
        lib = ctypes.CDLL(os.path.join(os.path.dirname(torch.__file__), "lib",
                                       "libtorch_cpu.so"))
    except OSError:
        pytest.skip("no libtorch_cpu.so to ask")
    if not hasattr(lib, "mkl_serv_cbwr_get"):
        pytest.skip("this torch has no MKL")
    probe = f"""
import ctypes, os, torch
from pathlib import Path
from harl_aim.evaluate import RunConfig, evaluate
from harl_aim.scenario import ScenarioConfig
evaluate(RunConfig(method="harl", duration=10.0, warmup=5.0, seed=1),
         ScenarioConfig(flow=900.0, hv_share=0.5), Path({str(tmp_path / "run")!r}))
lib = ctypes.CDLL(os.path.join(os.path.dirname(torch.__file__), "lib", "libtorch_cpu.so"))
print(lib.mkl_serv_cbwr_get(1))  # MKL_CBWR_BRANCH: 1 off, 3 COMPATIBLE
"""
    env = {k: v for k, v in os.environ.items() if k != "MKL_CBWR"}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == "3"
    assert (tmp_path / "run" / "vehicles.csv").is_file()


def test_table_3s_decision_period_decides_every_0_2_s_within_its_speed_changes(tmp_path):
    """With `decision_period` 0.2 s (Table 3's t_action) a decision comes every 2 SUMO steps,
    an upper agent decides every N of them (0.8 s), the composed speed change of one decision
    stays within what the vehicles can do in 0.2 s, and the single-level agent's bounds are
    those; a period SUMO's step does not divide is one line."""
    sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=0.3), tmp_path, end_time=60.0,
                        seed=4)
    fast = DecisionConfig(decision_period=0.2)
    core = HierarchicalProcess(sc, fast, end_time=50.0)
    assert core.steps_per_decision == 2
    low, high = speed_change_bounds(sc.vehicles, 0.2)
    assert SingleLevelProcess(sc, fast).action_bounds(SINGLE) == (low, high) == (-1.0, 0.5)
    rollout = Rollout(core, start=20.0)
    rollout.reset()
    rng = np.random.default_rng(3)
    last_upper: dict[int, int] = {}
    step = driven = 0
    try:
        while not rollout.done:
            for k in core.batches()[3].vehicles.tolist():  # agent 3: in the junction
                assert k not in last_upper or step - last_upper[k] == N_RATIO
                last_upper[k] = step
            acts = {a: rng.uniform(AGENTS[a].low, AGENTS[a].high, len(b.vehicles))
                    for a, b in core.batches().items()}
            core.take(acts)
            acts = {a: rng.uniform(AGENTS[a].low, AGENTS[a].high, len(b.vehicles))
                    for a, b in core.batches().items()}
            vehicles, speeds = core.take(acts)
            now = dict(zip(core.snap.index.tolist(), core.snap.speed.tolist()))
            change = speeds - np.array([now[k] for k in vehicles.tolist()])
            assert np.all(change >= low - 1e-9) and np.all(change <= high + 1e-9)
            driven += len(vehicles)
            t_before = core.time
            rollout.step(vehicles, speeds)
            assert core.time == pytest.approx(t_before + 0.2)
            step += 1
        assert driven and len(last_upper) > 0, "CAVs were driven, some in the junction"
    finally:
        rollout.close()
    with pytest.raises(UsageError, match=r"every 0\.25 s, which needs a SUMO step"):
        HierarchicalProcess(sc, DecisionConfig(decision_period=0.25))


def _flat_out(tmp_path, config: DecisionConfig, hv_share: float = 0.3, seconds: float = 60.0,
              rule: str | None = None):
    """`seconds` (60) of 900 veh/lane/h at `hv_share` (0.3; seed 4) with every agent asking
    for its strongest acceleration, or acting by the table's `rule`: at each decision, the
    process, the snapshot rows of the acting CAVs (the area's, then the junction's) and their
    commanded speeds, before the step. Use it under `contextlib.closing`, so that a failed
    assertion closes SUMO at once."""
    sc = build_scenario(ScenarioConfig(flow=900.0, hv_share=hv_share), tmp_path,
                        end_time=seconds + 30.0, seed=4)
    core = HierarchicalProcess(sc, config, end_time=seconds + 20.0)
    rollout = Rollout(core, start=20.0)
    rollout.reset()
    try:
        while not rollout.done:
            for _ in range(2):  # the upper level, then the lower one
                command = core.take({a: np.full(len(b.vehicles), AGENTS[a].high)
                                     if rule is None else core.table_rule(b, rule)
                                     for a, b in core.batches().items()})
            vehicles, speeds = command
            rows = np.concatenate([core.rows[core.zone[core.rows] == zone]
                                   for zone in (AREA, JUNCTION)])
            assert list(vehicles) == list(core.snap.index[rows])
            yield core, rows, speeds
            rollout.step(vehicles, speeds)
    finally:
        rollout.close()


def test_the_line_guard_holds_a_clashing_cav_to_the_speed_it_can_stop_at_its_line(tmp_path):
    """With `line_guard`, every agent asking for its strongest acceleration, a CAV that the
    table says clashes before its line is commanded no faster than the `roll` rule's speed
    (it can still stop 1 m before its line, a period on); CAVs that do not clash go faster
    than that."""
    guarded = passed = 0
    with closing(_flat_out(tmp_path, DecisionConfig(line_guard=1))) as decisions:
        for core, rows, speeds in decisions:
            roll = core._stopping(rows)[1]
            before = core.snap.dist_to_stop[rows] > 0
            held = core.table.clash[rows] & before
            assert np.all(speeds[held] <= roll[held] + 1e-9)
            guarded += int(np.sum(held & (roll < core.snap.speed[rows])))
            passed += int(np.sum(~held & before & (speeds > roll + 1e-6)))
    assert guarded and passed, "the guard held some CAVs and let others go"


def test_waiting_credit_counts_the_time_each_vehicle_has_stood_before_its_line(tmp_path):
    """With `waiting_credit`, the process counts a decision period for every decision at which
    a vehicle (CAV or HV) stands before its line, and the table ranks with it: at some
    decision the order differs from the one without the credit."""
    from harl_aim.reservation import ReservationConfig

    table = ReservationConfig(arrival="window", order_by="time", waiting_credit=1.0)
    decisions_stood: dict[int, int] = {}
    reordered = 0
    with closing(_flat_out(tmp_path, DecisionConfig(reservation=table))) as decisions:
        for core, _rows, _speeds in decisions:
            snap = core.snap
            standing = (snap.speed < table.stopped_speed) & (snap.dist_to_stop > 0)
            for k in snap.index[standing].tolist():
                decisions_stood[k] = decisions_stood.get(k, 0) + 1
            expected = np.array([decisions_stood.get(k, 0) for k in snap.index.tolist()])
            np.testing.assert_allclose(core._stood[snap.index], expected * core.period)
            plain = core._tables.build(snap.movement, snap.dist_to_stop, snap.speed,
                                       core.scenario.vehicles.length, None, snap.is_hv,
                                       np.zeros(len(snap.index)))
            reordered += int(not np.array_equal(plain.rank, core.table.rank))
    assert any(n > 1 for n in decisions_stood.values()) and reordered


def test_with_wait_inside_a_clashing_cav_is_held_short_of_its_wait_line_past_its_line(
        tmp_path):
    """With the table's `wait_inside` and `line_guard`, every agent acting by the `roll`
    rule: a CAV must be able to stop at its wait line (the main road's left turns',
    past their stop line) or short of the first point it clashes at, and one that clashes
    before its wait line is commanded no faster than the `roll` rule's speed for that place;
    some are held so past their stop line, inside the junction."""
    from harl_aim.reservation import ReservationConfig

    # the table of the shipped `harl` policy, with wait_inside
    table = ReservationConfig(arrival="window-yielding-hvs", clearance=2.3, order="committed",
                              order_by="time", claim="go-now", hv_right_of_way=1,
                              turn_speeds=1, queues=1, standing_hvs=1, hvs_give_way=1,
                              follow_own=1, wait_inside=1)
    config = DecisionConfig(reservation=table, hold_rule=0, decision_period=0.2,
                            follow_lanes=1, line_guard=1)
    inside = 0
    with closing(_flat_out(tmp_path, config, seconds=150.0, rule="roll")) as decisions:
        for core, rows, speeds in decisions:
            d = core.snap.dist_to_stop[rows]
            to_wait = d + core._tables.wait_line[core.snap.movement[rows]]
            stop_at, roll = core._stopping(rows)
            waits = to_wait > 0
            assert np.all(stop_at[waits] <= to_wait[waits] + 1e-9)
            assert np.all(stop_at[waits] <= core.table.clash_at[rows][waits] + 1e-9)
            held = core.table.clash[rows] & waits
            assert np.all(speeds[held] <= roll[held] + 1e-9)
            inside += int(np.sum(held & (d <= 0)))
    assert core._tables.wait_line.any() and inside, "some CAVs were held inside the junction"


@pytest.mark.parametrize("follow_lanes", [1, 0])
def test_follow_lanes_caps_a_cav_behind_a_vehicle_of_another_movement_from_its_lane(
        tmp_path, follow_lanes):
    """With `follow_lanes`, every agent asking for its strongest acceleration, each CAV is
    commanded no faster than it can still stop `FOLLOW_GAP_M` behind a vehicle of another
    movement from its lane, a period on (sim/following.py), which holds some below the speed
    they asked for; without it nothing holds them, and some go faster than that."""
    from harl_aim.rl.process import FOLLOW_GAP_M, FOLLOW_LATERAL_GAP_M
    from harl_aim.sim.following import LaneFollowing

    held = over = 0
    follow = None
    with closing(_flat_out(tmp_path, DecisionConfig(follow_lanes=follow_lanes))) as decisions:
        for core, rows, speeds in decisions:
            vs = core.scenario.vehicles
            follow = follow or LaneFollowing(core.scenario.net,
                                             vs.width + FOLLOW_LATERAL_GAP_M, vs.length,
                                             vs.decel)
            cap = follow.allowed(core.snap, rows, follow.ahead(core.snap, FOLLOW_GAP_M),
                                 FOLLOW_GAP_M, core.period)
            asked = np.minimum(core.snap.speed[rows] + vs.accel * core.period, vs.max_speed)
            held += int(np.sum(cap < asked - 1e-6))
            over += int(np.sum(speeds > cap + 1e-6))
    if follow_lanes:
        assert over == 0 and held, "the cap held some CAVs and none went faster than it"
    else:
        assert over, "without the cap some CAVs went faster than it"
