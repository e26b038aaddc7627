"""`lqf`: longest-queue-first signal (Wunderlich, Elhanany, Urbanik 2008).

Same phases as `fixed-time` (opposite approaches together, permissive lefts), or on a user's
traffic_light net the green phases of its own program (`phase_plan`). Once the current green
has run its minimum, the phase serving the longest queue (the queued vehicles of every movement
it gives green) gets the green: the current one keeps it while its queue is at least as long as
every other, otherwise yellow, all-red and the other phase follow. The controller sets every
signal state itself: SUMO never advances phases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.config import check_fields, param
from harl_aim.control.base import NO_COMMAND, Command, Controller, register_controller
from harl_aim.control.fixed_time import phase_states, program_greens, resolve_plan
from harl_aim.scenario.build import Scenario
from harl_aim.sim.snapshot import Snapshot

LQF_PLANS = ("auto", "two-phase", "net")


@dataclass(frozen=True)
class LQFConfig:
    min_green: float = param(10.0, "shortest green before the queues are compared", "s", gt=0)
    yellow: float = param(3.0, "yellow after each green", "s", ge=0)
    all_red: float = param(2.0, "all-red clearance after each yellow", "s", ge=0)
    queue_range: float = param(100.0, "a queued vehicle is at most this far from its stop line",
                               "m", gt=0)
    queue_speed: float = param(2.0, "a queued vehicle is slower than this", "m/s", gt=0)
    phase_plan: str = param("auto", "the phases to choose from: auto (the green phases of the "
                            "net's own program if it has one, else two-phase), two-phase, or net",
                            choices=LQF_PLANS)

    def __post_init__(self) -> None:
        check_fields(self)


def choose_phase(queues: np.ndarray, current: int) -> int:
    """The phase with the longest queue; the current phase wins ties (no needless switch)."""
    best = int(np.argmax(queues))
    return current if queues[current] >= queues[best] else best


def queue_lengths(snap: Snapshot, serves: np.ndarray, cfg: LQFConfig) -> np.ndarray:
    """Queued vehicles per phase, `serves` (phases x movements) saying which movements each
    phase gives green: before their stop line, within range, slower than the limit."""
    queued = ((snap.dist_to_stop > 0) & (snap.dist_to_stop <= cfg.queue_range)
              & (snap.speed < cfg.queue_speed))
    return serves.astype(np.int64) @ np.bincount(snap.movement[queued],
                                                 minlength=serves.shape[1])


@register_controller("lqf")
class LongestQueueFirst(Controller):
    signalized = True
    settings_key, settings_class = "lqf", LQFConfig

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        super().reset(scenario, signal_links)
        if resolve_plan(self.config.phase_plan, scenario) == "net":
            self.states = program_greens(scenario.signal_program)
        else:
            self.states = phase_states(scenario.net, signal_links, "two-phase")
        # phase x movement: the phase's green state gives that movement's link green
        self.serves = np.zeros((len(self.states), len(scenario.net.movements)), dtype=bool)
        for p, (green, _, _) in enumerate(self.states):
            for link, state in enumerate(green):
                if state in "Gg" and link < len(signal_links) and signal_links[link] >= 0:
                    self.serves[p, signal_links[link]] = True
        self.phase, self.next_phase = 0, 0
        self.stage, self.since = "green", 0.0
        self._sent: str | None = None

    def act(self, snap: Snapshot) -> Command:
        cfg, t = self.config, snap.time
        if self.stage == "green" and t - self.since >= cfg.min_green:
            queues = queue_lengths(snap, self.serves, cfg)
            self.next_phase = choose_phase(queues, self.phase)
            if self.next_phase != self.phase:
                self.stage, self.since = "yellow", t
        elif self.stage == "yellow" and t - self.since >= cfg.yellow:
            self.stage, self.since = "all_red", t
        elif self.stage == "all_red" and t - self.since >= cfg.all_red:
            self.phase, self.stage, self.since = self.next_phase, "green", t
        green, yellow, red = self.states[self.phase]
        state = {"green": green, "yellow": yellow, "all_red": red}[self.stage]
        if state == self._sent:
            return NO_COMMAND
        self._sent = state
        return Command(signal=state)
