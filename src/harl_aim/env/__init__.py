"""The PettingZoo face of the simulation, for other people's multi-agent learners."""

from harl_aim.env.parallel import IntersectionEnv, parallel_env

__all__ = ["IntersectionEnv", "parallel_env"]
