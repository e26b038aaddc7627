"""HARL's rewards (the paper's equations for r'_t, r_t and the lower reward), per CAV, as
arrays, and the reward schemes a learned method can be trained with.

`paper`: the paper's rewards alone. They are table-based: "clashed" and "clash" come from the
expected reservation table, and SUMO's collision signal ends an agent's task without a cost, so
a collision is never dearer than a step in the zone. `safety` (beyond the paper; measured no
better in one training run, docs/design.md, "Reward schemes") adds two terms to the paper's:
- a collision costs `collision` in the step SUMO reports it, to every agent in charge of the CAV
  then (the lower agent of its zone and the upper agent whose decision runs);
- waiting is dear and grows dearer: a CAV slower than `wait_speed` in the zones pays, per step
  of 0.5 s, `wait_cost` times the seconds it has been slow so far (up to `wait_cap` per step),
  to the upper agent of its zone (the one that "lets the ego vehicle pass as fast as possible").
`slots` (beyond the paper) adds to `safety`'s terms the cost of a collision for a CAV that
crosses the stop line without a clear slot in the expected table (not ASSIGNED at the decision
before), to the area agents that brought it there (agents 1 and 2; for `sac`, its one agent).
Under the paper's rewards the area agents earn +50 for leaving their zone whatever follows, and
never see a collision in the junction, where another pair of agents is in charge.
`time` (beyond the paper; for training behind `harl-shield`'s safety layer, `train --shield 1`,
where the reservation core keeps the CAVs apart) drops the table's clash terms and leaves time:
the upper agents' -1 per step in the zone and +50 on leaving, `safety`'s collision and waiting
terms, and -1 per step in the zone to the lower agents too, which the paper rewards for clashes
alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

IN_ZONE, CLASHED, LEFT, AFTER = -1.0, -300.0, 50.0, 0.0
WOULD_CLASH = -50.0


def upper_step_reward(in_zone: np.ndarray, left_now: np.ndarray,
                      clashed: np.ndarray) -> np.ndarray:
    """r'_t of an upper agent for each CAV at one lower step: +50 in the step it leaves the
    agent's zone, -300 while another vehicle asks for its slots, -1 otherwise in the zone,
    0 before and after."""
    return np.where(left_now, LEFT,
                    np.where(in_zone, np.where(clashed, CLASHED, IN_ZONE), AFTER))


def lower_reward(in_zone: np.ndarray, clash: np.ndarray) -> np.ndarray:
    """-50 while the CAV would clash others in the table (asks for slots they hold), else 0."""
    return np.where(in_zone & clash, WOULD_CLASH, 0.0)


@dataclass(frozen=True)
class RewardScheme:
    """The terms a scheme adds to the paper's rewards (all 0: the paper's alone)."""

    name: str
    collision: float = 0.0
    """Cost of a collision, in the step SUMO reports it (a reward of -collision)."""
    wait_speed: float = 1.0
    """[m/s] below this speed a CAV in the zones is waiting."""
    wait_cost: float = 0.0
    """Cost per step per second waited so far."""
    wait_cap: float = 0.0
    """Largest waiting cost of one step."""
    table: bool = True
    """The expected table's clash terms (-300 while clashed, -50 while it would clash) count."""
    lower_step: float = 0.0
    """Cost per step in the zone to the lower agents."""
    unbooked_entry: float = 0.0
    """Cost of crossing the stop line without a clear slot in the table, to the area agents."""

    def collided(self, hit: np.ndarray) -> np.ndarray:
        """The collision term of each CAV (0 or -collision)."""
        return np.where(hit, -self.collision, 0.0)

    def entered(self, unbooked: np.ndarray) -> np.ndarray:
        """The stop-line term of each CAV (0 or -unbooked_entry)."""
        return np.where(unbooked, -self.unbooked_entry, 0.0)

    def waiting(self, waited_s: np.ndarray) -> np.ndarray:
        """The waiting term of each CAV, given the seconds it has been waiting so far."""
        return -np.minimum(self.wait_cost * waited_s, self.wait_cap)

    def upper_step(self, in_zone: np.ndarray, left_now: np.ndarray,
                   clashed: np.ndarray) -> np.ndarray:
        """`upper_step_reward` under this scheme."""
        return upper_step_reward(in_zone, left_now, clashed & self.table)

    def lower(self, in_zone: np.ndarray, clash: np.ndarray) -> np.ndarray:
        """`lower_reward` under this scheme."""
        return lower_reward(in_zone, clash & self.table) - np.where(in_zone, self.lower_step,
                                                                    0.0)


REWARD_SCHEMES = {
    "paper": RewardScheme("paper"),
    "safety": RewardScheme("safety", collision=1000.0, wait_speed=1.0, wait_cost=0.1,
                           wait_cap=5.0),
    "slots": RewardScheme("slots", collision=1000.0, wait_speed=1.0, wait_cost=0.1,
                          wait_cap=5.0, unbooked_entry=1000.0),
    "time": RewardScheme("time", collision=1000.0, wait_speed=1.0, wait_cost=0.1, wait_cap=5.0,
                         table=False, lower_step=1.0),
}
"""The reward schemes by name; `train --rewards` picks one."""
