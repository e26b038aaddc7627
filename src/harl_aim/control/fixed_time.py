"""`fixed-time`: a pre-timed signal with a 120 s cycle (the paper's), run round-robin.

Phase plans (docs/design.md says why `two-phase` is the generated junction's):
- `two-phase`: opposite approaches green together; straight and right turns have priority,
  left turns are permissive (SUMO's 'g': they yield to the opposing straight traffic, waiting
  inside the junction so the straight traffic behind them in the shared lane can go on);
- `split`: one approach at a time, all its movements protected; no two conflicting movements
  are ever green together, at the price of a quarter of the cycle per approach;
- `net`: the program of a user's traffic_light net, its phases and their durations as the
  file gives them (`cycle`, `yellow` and `all_red` then do not apply);
- `auto` (the default): `net` where the net brings a program of its own, else `two-phase`.
In `two-phase` and `split` every green ends with yellow, then all-red, and nets with other than
4 approaches use `split`.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from harl_aim.config import check_fields, param
from harl_aim.control.base import NO_COMMAND, Command, Controller, register_controller
from harl_aim.errors import UsageError
from harl_aim.scenario.build import Scenario
from harl_aim.scenario.netfile import NetFile
from harl_aim.sim.snapshot import Snapshot

PHASE_PLANS = ("auto", "two-phase", "split", "net")


@dataclass(frozen=True)
class FixedTimeConfig:
    cycle: float = param(120.0, "cycle length, every phase once", "s", gt=0)
    yellow: float = param(3.0, "yellow after each green", "s", ge=0)
    all_red: float = param(2.0, "all-red clearance after each yellow", "s", ge=0)
    phase_plan: str = param("auto", "phase plan: auto (the net's own program if it has one, "
                            "else two-phase), two-phase, split, or net (the net's own program)",
                            choices=PHASE_PLANS)

    def __post_init__(self) -> None:
        check_fields(self)


def resolve_plan(plan: str, scenario: Scenario) -> str:
    """The phase plan a run uses: `auto` made concrete; `net` on a net without a program of
    its own is refused in one line."""
    if plan == "auto":
        return "net" if scenario.signal_program else "two-phase"
    if plan == "net" and not scenario.signal_program:
        raise UsageError("phase plan 'net' needs a net whose junction is traffic_light with a "
                         "program of its own (--net); this one has none")
    return plan


def program_greens(program: tuple[tuple[float, str], ...]) -> list[tuple[str, str, str]]:
    """The green phases of a net's program (some link green, none yellow), each with its
    yellow (every green link yellow) and all-red, as `phase_states` gives them."""
    greens = [state for _, state in program if "y" not in state.lower()
              and any(c in "Gg" for c in state)]
    if not greens:
        raise UsageError("the net's traffic light program has no green phase")
    return [(g, "".join("y" if c in "Gg" else "r" for c in g), "r" * len(g)) for g in greens]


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
        cfg = self.config
        if resolve_plan(cfg.phase_plan, scenario) == "net":
            self.program = list(scenario.signal_program)
        else:
            states = phase_states(scenario.net, signal_links, cfg.phase_plan
                                  if cfg.phase_plan != "auto" else "two-phase")
            green = cfg.cycle / len(states) - cfg.yellow - cfg.all_red
            if green <= 0:
                raise ValueError(f"a {cfg.cycle} s cycle leaves no green for "
                                 f"{len(states)} phases")
            self.program = [(d, state) for phase in states
                            for d, state in zip((green, cfg.yellow, cfg.all_red), phase)]
        """The plan as (duration [s], state) in cycle order."""
        # phase ends within the cycle, as a list: bisect on it is cheaper per step than numpy
        self._ends: list[float] = np.cumsum([d for d, _ in self.program]).tolist()
        self._last: str | None = None

    def state_at(self, t: float) -> str:
        """The signal state at time `t` [s]: the program's phase then, round-robin."""
        k = bisect.bisect_right(self._ends, t % self._ends[-1])
        return self.program[min(k, len(self.program) - 1)][1]

    def act(self, snap: Snapshot) -> Command:
        state = self.state_at(snap.time)
        if state == self._last:
            return NO_COMMAND
        self._last = state
        return Command(signal=state)
