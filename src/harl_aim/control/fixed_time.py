"""`fixed-time`: a pre-timed signal with a 120 s cycle (the paper's), one approach green at a time.

Split phasing: each incoming road gets its own green for all its movements in turn, then yellow
and all-red. With lanes shared by straight and turning traffic no protected-left phase exists,
and permissive lefts would leave left-turners blocking the straight traffic behind them in the
shared lane; split phasing has no conflicting movement green together at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.config import check_fields, param
from harl_aim.control.base import NO_COMMAND, Command, Controller, register_controller
from harl_aim.scenario.build import Scenario
from harl_aim.sim.snapshot import Snapshot


@dataclass(frozen=True)
class FixedTimeConfig:
    cycle: float = param(120.0, "cycle length, all approaches once", "s", gt=0)
    yellow: float = param(3.0, "yellow after each green", "s", ge=0)
    all_red: float = param(2.0, "all-red clearance after each yellow", "s", ge=0)

    def __post_init__(self) -> None:
        check_fields(self)


def phase_states(approach_of_link: np.ndarray, n_approaches: int) -> list[str]:
    """Per approach p: the green, yellow and red states of the phase that serves p."""
    states = []
    for p in range(n_approaches):
        serves = approach_of_link == p
        states.append(["".join(c if s else "r" for s in serves) for c in ("G", "y", "r")])
    return states


@register_controller("fixed-time")
class FixedTime(Controller):
    signalized = True

    def __init__(self, config: FixedTimeConfig | None = None) -> None:
        self.config = config or FixedTimeConfig()

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        super().reset(scenario, signal_links)
        net = scenario.net
        approach = np.array([net.incoming_edges.index(m.from_edge) for m in net.movements])
        self.n_phases = len(net.incoming_edges)
        self.slot = self.config.cycle / self.n_phases
        self.green = self.slot - self.config.yellow - self.config.all_red
        if self.green <= 0:
            raise ValueError(f"cycle {self.config.cycle} s leaves no green for "
                             f"{self.n_phases} phases")
        self.states = phase_states(approach[signal_links], self.n_phases)
        self._last: str | None = None

    def state_at(self, t: float) -> str:
        in_cycle = t % self.config.cycle
        phase = min(int(in_cycle // self.slot), self.n_phases - 1)
        in_phase = in_cycle - phase * self.slot
        color = 0 if in_phase < self.green else 1 if in_phase < self.green + self.config.yellow \
            else 2
        return self.states[phase][color]

    def act(self, snap: Snapshot) -> Command:
        state = self.state_at(snap.time)
        if state == self._last:
            return NO_COMMAND
        self._last = state
        return Command(signal=state)
