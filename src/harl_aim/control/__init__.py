"""Every controller behind one interface, looked up by name (`make_controller`)."""

from harl_aim.control import fixed_time, lqf, no_control, sumo_priority  # noqa: F401  (registers)
from harl_aim.control.base import (
    CONTROLLERS,
    Command,
    Controller,
    make_controller,
    register_controller,
)

__all__ = ["CONTROLLERS", "Command", "Controller", "make_controller", "register_controller"]
