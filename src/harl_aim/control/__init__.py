"""Every controller behind one interface, looked up by name (`make_controller`)."""

from harl_aim.control import (  # noqa: F401  (each module registers its controller)
    fcfs_vtl,
    fcfs_vtl_platoon,
    fixed_time,
    learned,
    lqf,
    no_control,
    reservation,
    rllib_policy,
    shield,
    sumo_priority,
)
from harl_aim.control.base import (
    CONTROLLERS,
    NO_COMMAND,
    Command,
    Controller,
    check_method,
    check_settings,
    known_methods,
    learned_methods,
    make_controller,
    policy_method,
    policy_methods,
    register_controller,
)

__all__ = ["CONTROLLERS", "NO_COMMAND", "Command", "Controller", "check_method", "check_settings",
           "known_methods", "learned_methods", "make_controller", "policy_method",
           "policy_methods", "register_controller"]
