"""One decision process for all: for the same scenario, seed and policy, the trainer's rollout,
the evaluation controller and the PettingZoo environment decide at the same times on the same
observations, act the same, and earn the same rewards and outcomes, step for step."""

import numpy as np
import pytest

from harl_aim.control import CONTROLLERS
from harl_aim.control.base import NO_COMMAND
from harl_aim.evaluate import RunConfig, run_scenario
from harl_aim.rl import checkpoint
from harl_aim.rl.config import SACConfig
from harl_aim.rl.process import LEARNED_METHODS, SINGLE, RoleBatch
from harl_aim.rl.rollout import Rollout, run_episode
from harl_aim.rl.sac import SAC
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.scenario.demand import vehicle_id

pytestmark = pytest.mark.sumo

FLOW, HV_SHARE, SEED, LENGTH = 900.0, 0.5, 3, 40.0


def _policy(method, scenario, path):
    """A small untrained policy: deterministic, and its actions depend on the observations."""
    process = LEARNED_METHODS[method](scenario)
    dims = process.obs_dims()
    actors = {a: SAC(dims[a], np.array([process.action_bounds(a)[0]]),
                     np.array([process.action_bounds(a)[1]]), SACConfig(hidden=32),
                     seed=a).export_actor() for a in process.agents}
    checkpoint.save(path, checkpoint.policy_data(process, actors, 32, {}))
    return checkpoint.load_policy(path, method)


class Log:
    def __init__(self):
        self.decisions, self.outcomes = [], []

    def act(self, policy, time):
        """`policy` (a batch's actions) with every decision recorded at `time()`."""
        def act(batch: RoleBatch) -> np.ndarray:
            actions = policy(batch)
            self.decisions.append((round(time(), 3), batch.agent, batch.vehicles.tolist(),
                                   batch.obs.copy(), actions.copy()))
            return actions
        return act

    def outcome(self, outcomes):
        self.outcomes.append({a: (o.vehicles.tolist(), o.reward.tolist(), o.done.tolist(),
                                  o.collided.tolist()) for a, o in outcomes.items()})


def _same(a: Log, b: Log, at_least: int) -> None:
    n = min(len(a.decisions), len(b.decisions))
    assert n >= at_least and abs(len(a.decisions) - len(b.decisions)) <= len(a.decisions[0])
    for x, y in zip(a.decisions[:n], b.decisions[:n]):
        assert x[:3] == y[:3]
        np.testing.assert_array_equal(x[3], y[3])
        np.testing.assert_array_equal(x[4], y[4])
    m = min(len(a.outcomes), len(b.outcomes))
    assert m >= at_least // 4 and a.outcomes[:m] == b.outcomes[:m]


def _rollout_log(method, scenario, policy, warmup):
    log = Log()
    process = LEARNED_METHODS[method](scenario, end_time=warmup + LENGTH)
    run_episode(Rollout(process, start=warmup), log.act(policy.act, lambda: process.time),
                log.outcome)
    return log


def _controller_log(method, scenario, path):
    log = Log()

    class Recording(CONTROLLERS[method]):
        def act(self, snap):
            command = super().act(snap)
            if command is not NO_COMMAND:  # a decision: what the last one earned
                log.outcome(self.outcomes)
            return command

    recording = Recording(str(path))
    recording.policy.act = log.act(recording.policy.act, lambda: recording.process.time)
    run_scenario(scenario, recording, RunConfig(method=method, duration=LENGTH, warmup=0.0))
    log.outcomes = log.outcomes[1:]  # the first decision has earned nothing yet ({})
    return log


def _env_log(policy, warmup):
    from harl_aim.env import parallel_env

    log = Log()
    env = parallel_env(flow=FLOW, hv_share=HV_SHARE, episode_length=LENGTH, warmup=warmup,
                       seed=SEED)
    try:
        obs, _ = env.reset(seed=SEED)
        while not env.process.truncated:  # also through moments without any agent
            live = [a for a in obs if a in env.agents]  # the decision process's order
            batch = RoleBatch(SINGLE, np.array([int(a[1:]) for a in live], dtype=np.int64),
                              np.stack([obs[a] for a in live]) if live else
                              np.zeros((0, env.observation_space("v0").shape[0]), np.float32))
            actions = log.act(policy.act, lambda: env.process.time)(batch)
            before = list(env.agents)
            obs, rewards, terms, _, infos = env.step(
                {a: actions[j:j + 1] for j, a in enumerate(live)})
            # the env's dicts, as the process's outcome of agent 0 (the last step's agents)
            vehicles = [k for k in batch.vehicles.tolist() if vehicle_id(k) in before]
            log.outcomes.append({SINGLE: (
                vehicles, [rewards[vehicle_id(k)] for k in vehicles],
                [terms[vehicle_id(k)] for k in vehicles],
                [infos[vehicle_id(k)]["collision"] for k in vehicles])})
    finally:
        env.close()
    return log


@pytest.mark.parametrize("method", sorted(LEARNED_METHODS))
def test_trainer_rollout_controller_and_env_decide_alike(tmp_path, method):
    scenario = build_scenario(ScenarioConfig(flow=FLOW, hv_share=HV_SHARE), tmp_path / "sc",
                              end_time=LENGTH + 1.0, seed=SEED)
    policy = _policy(method, scenario, tmp_path / "policy.pt")
    rollout = _rollout_log(method, scenario, policy, warmup=0.0)
    assert rollout.decisions[0][0] == pytest.approx(scenario.step_length)  # the first step
    assert any(len(d[2]) for d in rollout.decisions), "CAVs were driven"
    _same(rollout, _controller_log(method, scenario, tmp_path / "policy.pt"), at_least=40)
    if method == "sac":  # the environment is the single-level process keyed by agent
        _same(rollout, _env_log(policy, warmup=0.0), at_least=40)


def test_env_and_rollout_after_a_warmup(tmp_path):
    """With a warm-up both take their first decision at the same time (it was 10.0 s in the
    environment and 10.1 s in the trainer's core before they shared the driver)."""
    warmup = 10.0
    scenario = build_scenario(ScenarioConfig(flow=FLOW, hv_share=HV_SHARE), tmp_path / "sc",
                              end_time=warmup + LENGTH + 1.0, seed=SEED)
    policy = _policy("sac", scenario, tmp_path / "policy.pt")
    rollout = _rollout_log("sac", scenario, policy, warmup)
    env = _env_log(policy, warmup)
    assert rollout.decisions[0][0] == env.decisions[0][0] == pytest.approx(warmup)
    _same(rollout, env, at_least=40)
