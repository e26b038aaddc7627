"""`fixed-time`: a pre-timed signal with a 120 s cycle (the paper's), run round-robin.

Two phase plans (docs/design.md says why the default is `two-phase`):
- `two-phase`: opposite approaches green together; straight and right turns have priority,
  left turns are permissive (SUMO's 'g': they yield to the opposing straight traffic, waiting
  inside the junction so the straight traffic behind them in the shared lane can go on);
- `split`: one approach at a time, all its movements protected; no two conflicting movements
  are ever green together, at the price of a quarter of the cycle per approach.
Every green ends with yellow, then all-red. Nets with other than 4 approaches use `split`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harl_aim.config import FieldError, check_fields, param
from harl_aim.control.base import NO_COMMAND, Command, Controller, register_controller
from harl_aim.scenario.build import Scenario
from harl_aim.scenario.netfile import NetFile
from harl_aim.sim.snapshot import Snapshot

PHASE_PLANS = ("two-phase", "split")


@dataclass(frozen=True)
class FixedTimeConfig:
    cycle: float = param(120.0, "cycle length, every phase once", "s", gt=0)
    yellow: float = param(3.0, "yellow after each green", "s", ge=0)
    all_red: float = param(2.0, "all-red clearance after each yellow", "s", ge=0)
    phase_plan: str = param("two-phase", "phase plan", allowed=", ".join(PHASE_PLANS))

    def __post_init__(self) -> None:
        check_fields(self)
        if self.phase_plan not in PHASE_PLANS:
            raise FieldError("phase_plan", f"must be one of {', '.join(PHASE_PLANS)} "
                             f"(got {self.phase_plan!r})")


def phase_states(net: NetFile, signal_links: np.ndarray, plan: str) -> list[tuple[str, str, str]]:
    """Per phase: its (green, yellow, red) link states; link l serves movement signal_links[l]
    (-1: no movement, always red)."""
    approach = np.array([net.incoming_edges.index(m.from_edge) for m in net.movements])
    is_left = np.array([m.is_left for m in net.movements])
    n = len(net.incoming_edges)
    if plan == "two-phase" and n == 4:
        groups, permissive = [(0, 2), (1, 3)], is_left
    else:
        groups, permissive = [(p,) for p in range(n)], np.zeros(len(is_left), dtype=bool)
    states = []
    for group in groups:
        on = np.isin(approach[signal_links], group) & (signal_links >= 0)
        green = "".join(("g" if permissive[m] else "G") if s else "r"
                        for s, m in zip(on, signal_links))
        yellow = "".join("y" if s else "r" for s in on)
        states.append((green, yellow, "r" * len(on)))
    return states


@register_controller("fixed-time")
class FixedTime(Controller):
    signalized = True
    settings_key, settings_class = "fixed_time", FixedTimeConfig

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        super().reset(scenario, signal_links)
        self.states = phase_states(scenario.net, signal_links, self.config.phase_plan)
        self.slot = self.config.cycle / len(self.states)
        self.green = self.slot - self.config.yellow - self.config.all_red
        if self.green <= 0:
            raise ValueError(f"a {self.config.cycle} s cycle leaves no green for "
                             f"{len(self.states)} phases")
        self._last: str | None = None

    def state_at(self, t: float) -> str:
        in_cycle = t % self.config.cycle
        phase = min(int(in_cycle // self.slot), len(self.states) - 1)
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
