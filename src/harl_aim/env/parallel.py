"""`parallel_env()`: a PettingZoo ParallelEnv over the SUMO intersection in which every CAV
inside the control zone or the junction is an agent. Agents appear as CAVs enter the zone and
leave (terminated) when they leave the junction or collide; all are truncated at the end.

A thin adapter, with dicts keyed by agent, over the decision process of the single-level method
(rl/process.py, `SingleLevelProcess`) and the rollout driver the trainer uses: one step is one
lower decision (0.5 s by default, `decision_period`); an agent's action is its speed change over
the step [m/s], within HARL's composed bounds [-decel dt, accel dt], not applied while the
vehicle's assignment holds after a clash in the reservation table (the paper's rule); a live
agent given no action keeps its speed. The observation is [x, G, R, zone one-hot]
(rl/observations.py); the reward is the upper step reward plus the lower reward of the paper
(rl/rewards.py; `rewards="safety"` adds a cost of collisions and of waiting);
`info["collision"]` is SUMO's own collision signal.
"""

from __future__ import annotations

import functools
import shutil
import tempfile
from pathlib import Path
from typing import ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from harl_aim.errors import UsageError
from harl_aim.rl.hierarchy import LOWER_DT
from harl_aim.rl.process import (
    SINGLE,
    DecisionConfig,
    Outcome,
    SingleLevelProcess,
    reward_scheme,
)
from harl_aim.rl.rollout import Rollout
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.scenario.config import CONTROL_ZONE_M
from harl_aim.scenario.demand import vehicle_id, vehicle_index
from harl_aim.sim.simulation import check_gui


class IntersectionEnv(ParallelEnv):
    metadata: ClassVar[dict] = {"name": "harl_aim_intersection_v0", "render_modes": ["human"]}

    def __init__(self, flow: float = 900.0, hv_share: float = 0.8, episode_length: float = 300.0,
                 warmup: float = 30.0, control_zone: float = CONTROL_ZONE_M, seed: int = 1,
                 backend: str | None = None, net: str | Path | None = None,
                 demand: str | Path | None = None, rewards: str = "paper",
                 render_mode: str | None = None, decision_period: float = LOWER_DT,
                 **scenario_options: float) -> None:
        """`rewards`: the reward scheme (rl/rewards.py: `paper`, or `safety`, which adds a cost
        of collisions and of waiting); `render_mode="human"`: every episode runs in sumo-gui
        (TraCI; a display is needed), which draws it as it goes; `decision_period`: seconds
        per step (0.5, Table 1's; 0.2 is Table 3's t_action), a multiple of SUMO's step."""
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise UsageError(f"render_mode must be None or 'human' (got {render_mode!r})")
        if render_mode == "human":
            # no display or no sumo-gui: one line now, not a hang at reset
            check_gui("render_mode='human'")
        self.render_mode = render_mode
        self._closed = False
        self.config = ScenarioConfig(flow=flow, hv_share=hv_share, **scenario_options)
        self.net_file = Path(net) if net is not None else None
        self.demand_file = Path(demand) if demand is not None else None
        self.decision = DecisionConfig(control_zone=control_zone,
                                       decision_period=decision_period)
        self.rewards = rewards
        reward_scheme(rewards)  # an unknown name fails here, in one line
        self.episode_length, self.warmup = episode_length, warmup
        self.default_seed = seed
        self.backend = backend
        self._folder = Path(tempfile.mkdtemp(prefix="harl-aim-env-"))
        self._rollout: Rollout | None = None
        self.possible_agents: list[str] = []
        self.agents: list[str] = []
        self._build(seed)

    # -- spaces (one object per agent, cached) -------------------------------------------------
    @functools.cache  # noqa: B019  (the env lives as long as its spaces)
    def observation_space(self, agent: str) -> spaces.Box:
        return self._seeded(spaces.Box(-1.0, 1.0, shape=(self._obs_dim,), dtype=np.float32),
                            agent)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        low, high = self._bounds
        return self._seeded(spaces.Box(low, high, shape=(1,), dtype=np.float32), agent)

    @functools.cached_property
    def state_space(self) -> spaces.Box:
        """The space of `state()`: the global state of the junction."""
        return spaces.Box(-1.0, 1.0, shape=(self.process.state_dim(),), dtype=np.float32)

    def _seeded(self, space: spaces.Box, agent: str) -> spaces.Box:
        # agents join mid-episode, after a learner has seeded the spaces of the agents it saw:
        # a space seeded from the env's seed and the vehicle makes their samples reproducible
        space.seed(self.default_seed * 1_000_003 + vehicle_index(agent))
        return space

    # -- life cycle ---------------------------------------------------------------------------
    def _build(self, seed: int) -> None:
        end = self.warmup + self.episode_length
        scenario = build_scenario(self.config, self._folder / f"seed{seed}", end_time=end + 1.0,
                                  seed=seed, net_file=self.net_file,
                                  demand_file=self.demand_file)
        self.process = SingleLevelProcess(scenario, self.decision, end_time=end,
                                          rewards=self.rewards)
        self._obs_dim = self.process.obs_dims()[SINGLE]
        self._bounds = self.process.action_bounds(SINGLE)
        self.possible_agents = [vehicle_id(int(k)) for k in np.flatnonzero(~scenario.demand.is_hv)]
        self._seed = seed

    def _check_open(self, started: bool = True) -> None:
        if self._closed:
            raise RuntimeError("this environment is closed; make a new one with "
                               "harl_aim.env.parallel_env()")
        if started and self._rollout is None:
            raise RuntimeError("call reset() before step() or state()")

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._check_open(started=False)
        self.close_sim()
        seed = self.default_seed if seed is None else seed
        if seed != self._seed:
            self._build(seed)
        self._rollout = Rollout(self.process, start=self.warmup, backend=self.backend,
                                gui=self.render_mode == "human")
        self._rollout.reset()
        self._seen: set[str] = set()
        self.agents = []
        obs, _, _, _, infos = self._observe(None)
        return obs, infos

    def step(self, actions: dict[str, np.ndarray]):
        self._check_open()
        batch = self.process.batches()[SINGLE]
        a = np.zeros(len(batch.vehicles))
        for j, k in enumerate(batch.vehicles.tolist()):
            given = actions.get(vehicle_id(k))
            if given is not None:
                a[j] = float(np.asarray(given).ravel()[0])
        vehicles, speeds = self.process.take({SINGLE: a})
        return self._observe(self._rollout.step(vehicles, speeds)[SINGLE])

    def close_sim(self) -> None:
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None

    def state(self) -> np.ndarray:
        """The global state at the current step (`state_space`): per connection the nine
        vehicles nearest the junction, then the expected reservation table."""
        self._check_open()
        return self.process.state()

    def render(self) -> None:
        """Nothing to do: with `render_mode="human"` sumo-gui draws every step itself; without
        a render mode there is nothing to draw (PettingZoo's convention)."""
        self._check_open(started=False)

    def close(self) -> None:
        self.close_sim()
        self._closed = True
        shutil.rmtree(self._folder, ignore_errors=True)

    # -- observations and rewards -------------------------------------------------------------
    def _observe(self, outcome: Outcome | None):
        """The dicts of one step: every agent of the last step gets its outcome; CAVs that
        entered the control zone join with a zero reward."""
        batch = self.process.batches()[SINGLE]
        present = [vehicle_id(k) for k in batch.vehicles.tolist()]
        obs = dict(zip(present, batch.obs))
        rewards, terminations, truncations, infos = {}, {}, {}, {}
        truncate = self.process.truncated
        if outcome is not None:
            for j, k in enumerate(outcome.vehicles.tolist()):
                a = vehicle_id(k)
                rewards[a] = float(outcome.reward[j])
                terminations[a] = bool(outcome.done[j])
                truncations[a] = truncate and not terminations[a]
                infos[a] = {"collision": bool(outcome.collided[j])}
                if terminations[a]:  # left the junction, or collided (SUMO removed it)
                    obs.setdefault(a, np.zeros(self._obs_dim, dtype=np.float32))
        new = [a for a in present if a not in self._seen]
        self._seen.update(new)
        finished = {a for a in self.agents if terminations[a] or truncations[a]}
        self.agents = [] if truncate else [a for a in self.agents if a not in finished] + new
        for a in new if not truncate else []:  # joined this step: nothing happened to it yet
            rewards[a], terminations[a], truncations[a] = 0.0, False, False
            infos[a] = {"collision": False}
        obs = {a: o for a, o in obs.items() if a in rewards}  # never to an agent already gone
        return obs, rewards, terminations, truncations, infos


def parallel_env(**options) -> IntersectionEnv:
    """The environment with sensible defaults: `harl_aim.env.parallel_env()` needs nothing."""
    return IntersectionEnv(**options)
