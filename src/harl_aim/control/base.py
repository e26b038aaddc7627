"""The one interface every controller implements, and the registry that finds them by name."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from harl_aim.errors import UsageError
from harl_aim.scenario.build import Scenario
from harl_aim.sim.snapshot import Snapshot

_EMPTY_I = np.zeros(0, dtype=np.int64)
_EMPTY_F = np.zeros(0, dtype=float)


@dataclass(frozen=True)
class Command:
    """What a controller wants after one step. Speeds hold until changed or released."""

    vehicles: np.ndarray = field(default_factory=lambda: _EMPTY_I)
    """Indices of CAVs to drive."""
    speeds: np.ndarray = field(default_factory=lambda: _EMPTY_F)
    """Their target speeds for the next step [m/s]."""
    release: np.ndarray = field(default_factory=lambda: _EMPTY_I)
    """CAVs handed back to SUMO's own driver and right-of-way rules."""
    signal: str | None = None
    """New traffic-light state, one character per link index, or None to keep it."""


NO_COMMAND = Command()


class Controller(ABC):
    """Decides, after every simulation step, the speeds of CAVs and/or the signal state."""

    name: ClassVar[str]
    signalized: ClassVar[bool] = False
    """True if the controller needs the net with a traffic light on the junction."""

    def reset(self, scenario: Scenario, signal_links: np.ndarray | None) -> None:
        """Called once before the first step; signal_links maps link index -> movement."""
        self.scenario = scenario
        self.signal_links = signal_links

    @abstractmethod
    def act(self, snap: Snapshot) -> Command: ...


CONTROLLERS: dict[str, Callable[[], Controller]] = {}


def register_controller(name: str) -> Callable[[type[Controller]], type[Controller]]:
    """Class decorator: make a controller available to `make_controller` and the CLI by name."""

    def add(cls: type[Controller]) -> type[Controller]:
        if name in CONTROLLERS:
            raise ValueError(f"controller {name!r} is already registered")
        cls.name = name
        CONTROLLERS[name] = cls
        return cls

    return add


def check_method(name: str) -> None:
    """Fail in one line unless `name` is a registered controller."""
    if name not in CONTROLLERS:
        raise UsageError(f"unknown method {name!r}; known: {', '.join(sorted(CONTROLLERS))}")


def learned_methods() -> list[str]:
    """The methods driven by a trained policy (they take a checkpoint)."""
    return sorted(n for n, cls in CONTROLLERS.items() if getattr(cls, "learned", False))


def make_controller(name: str, checkpoint: str | None = None) -> Controller:
    """A fresh controller by name; `checkpoint` is the policy of a learned method."""
    check_method(name)
    if name in learned_methods():
        return CONTROLLERS[name](checkpoint=checkpoint)
    if checkpoint:
        raise UsageError(f"a checkpoint applies to the learned methods only "
                         f"({', '.join(learned_methods())}), not to {name!r}")
    return CONTROLLERS[name]()
