"""`parallel_env()`: a PettingZoo ParallelEnv over the SUMO intersection in which every CAV
inside the control zone or the junction is an agent. Agents appear as CAVs enter the zone and
leave (terminated) when they leave the junction or collide; all are truncated at the end.

One step is one lower decision (0.5 s). An agent's action is its speed change over the step
[m/s], within HARL's composed bounds [-5 dt, 2.5 dt]; it is not applied while the vehicle's
assignment holds after a clash in the reservation table (the paper's rule). The observation is
[x, G, R, zone one-hot] (see rl/observations.py); the reward is the upper step reward plus the
lower reward of the paper (rl/rewards.py); `info["collision"]` is SUMO's own collision signal.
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

from harl_aim.env.state import decision_state
from harl_aim.reservation import HOLD, ReservationBuilder
from harl_aim.rl.hierarchy import LOWER_DT, MAX_ACCEL, MAX_DECEL
from harl_aim.rl.observations import ObservationBuilder
from harl_aim.rl.rewards import lower_reward, upper_step_reward
from harl_aim.scenario import ScenarioConfig, build_scenario
from harl_aim.scenario.demand import vehicle_id
from harl_aim.sim.simulation import Simulation, libsumo_available


class IntersectionEnv(ParallelEnv):
    metadata: ClassVar[dict] = {"name": "harl_aim_intersection_v0", "render_modes": []}

    def __init__(self, flow: float = 900.0, hv_share: float = 0.8, episode_length: float = 300.0,
                 warmup: float = 30.0, control_zone: float = 150.0, seed: int = 1,
                 backend: str | None = None, **scenario_options: float) -> None:
        self.config = ScenarioConfig(flow=flow, hv_share=hv_share, **scenario_options)
        self.episode_length, self.warmup, self.control_zone = episode_length, warmup, control_zone
        self.default_seed = seed
        self.backend = backend
        self._folder = Path(tempfile.mkdtemp(prefix="harl-aim-env-"))
        self._sim: Simulation | None = None
        self.possible_agents: list[str] = []
        self.agents: list[str] = []
        self._build(seed)

    # -- spaces (one object per agent, cached) -------------------------------------------------
    @functools.cache  # noqa: B019  (the env lives as long as its spaces)
    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(self._obs_dim,), dtype=np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-MAX_DECEL * LOWER_DT, MAX_ACCEL * LOWER_DT, shape=(1,),
                          dtype=np.float32)

    # -- life cycle ---------------------------------------------------------------------------
    def _build(self, seed: int) -> None:
        self.scenario = build_scenario(self.config, self._folder / f"seed{seed}",
                                       end_time=self.warmup + self.episode_length + 1.0,
                                       seed=seed)
        self.obs_builder = ObservationBuilder(self.scenario)
        self.table_builder = ReservationBuilder(self.scenario.conflicts)
        n_c = len(self.scenario.net.movements)
        side = self.obs_builder.cfg.grid_size
        self._obs_dim = n_c * 6 + n_c * 54 + side * side * 3 + 2
        cavs = np.flatnonzero(~self.scenario.demand.is_hv)
        self.possible_agents = [vehicle_id(int(k)) for k in cavs]
        self._seed = seed

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.close_sim()
        seed = self.default_seed if seed is None else seed
        if seed != self._seed:
            self._build(seed)
        backend = self.backend or ("libsumo" if libsumo_available() else "traci")
        self._sim = Simulation(self.scenario, backend=backend)
        self._sim.start()
        self._steps_per_decision = round(LOWER_DT / self.scenario.step_length)
        for _ in range(round(self.warmup / self.scenario.step_length)):
            self._snap = self._sim.step()
        if self.warmup <= 0:
            self._snap = self._sim.step()
        self._t_end = self.warmup + self.episode_length
        self._assigned = np.zeros(len(self.scenario.demand), dtype=bool)
        self._seen: set[str] = set()
        self.agents = []
        obs, _, _, _, infos = self._observe(collided=set())
        return obs, infos

    def step(self, actions: dict[str, np.ndarray]):
        snap = self._snap
        if actions:
            rows = {vehicle_id(int(k)): j for j, k in enumerate(snap.index)}
            live = [a for a in self.agents if a in actions and a in rows]
            j = np.array([rows[a] for a in live], dtype=np.int64)
            if len(j):
                a = np.clip(np.array([float(np.asarray(actions[x]).ravel()[0]) for x in live]),
                            -MAX_DECEL * LOWER_DT, MAX_ACCEL * LOWER_DT)
                a = np.where(self._table.status[j] == HOLD, 0.0, a)
                target = np.clip(snap.speed[j] + a, 0.0, self.scenario.vehicles.max_speed)
                self._sim.apply_speeds(snap.index[j], target)
        collided: set[int] = set()
        for _ in range(self._steps_per_decision):
            self._snap = self._sim.step()
            for c in self._snap.collisions:
                collided |= {c.collider, c.victim}
        return self._observe(collided)

    def close_sim(self) -> None:
        if self._sim is not None:
            self._sim.close()
            self._sim.trip_time_loss()  # removes the run's scratch files
            self._sim = None

    def close(self) -> None:
        self.close_sim()
        shutil.rmtree(self._folder, ignore_errors=True)

    # -- observations and rewards -------------------------------------------------------------
    def _observe(self, collided: set[int]):
        snap = self._snap
        state = decision_state(snap, self.scenario, self.table_builder, self.obs_builder,
                               self._assigned, self.control_zone)
        self._table = table = state.table
        zone, rows, built = state.zone, state.rows, state.obs
        present = {vehicle_id(int(snap.index[r])): int(r) for r in rows}
        flat = built.flat_single(zone[rows]).astype(np.float32)
        obs = {a: flat[i] for i, a in enumerate(present)}
        rewards, terminations, truncations, infos = {}, {}, {}, {}
        truncate = snap.time >= self._t_end - 1e-9
        for a in self.agents:  # the agents of the last step each get their outcome
            k = int(a[1:])
            if a in present and k not in collided:
                r = present[a]
                rewards[a] = float(upper_step_reward(True, False, table.clashed[r])
                                   + lower_reward(True, table.clash[r]))
                terminations[a] = False
            else:  # left the junction, or collided (SUMO removed it)
                rewards[a] = float(upper_step_reward(False, k not in collided, False))
                terminations[a] = True
                obs.setdefault(a, np.zeros(self._obs_dim, dtype=np.float32))
            truncations[a] = truncate and not terminations[a]
            infos[a] = {"collision": k in collided}
        new = [a for a in present if a not in self._seen]
        self._seen.update(new)
        finished = {a for a in self.agents if terminations[a] or truncations[a]}
        self.agents = [] if truncate else [a for a in self.agents if a not in finished] + new
        for a in new if not truncate else []:  # joined this step: nothing happened to it yet
            rewards[a], terminations[a], truncations[a] = 0.0, False, False
            infos[a] = {"collision": False}
        return obs, rewards, terminations, truncations, infos


def parallel_env(**options) -> IntersectionEnv:
    """The environment with sensible defaults: `harl_aim.env.parallel_env()` needs nothing."""
    return IntersectionEnv(**options)
