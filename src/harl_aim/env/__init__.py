"""The PettingZoo face of the simulation, for other people's multi-agent learners."""

from harl_aim.env.hierarchical import HierarchicalCore, Outcome, RoleBatch
from harl_aim.env.parallel import IntersectionEnv, parallel_env

__all__ = ["HierarchicalCore", "IntersectionEnv", "Outcome", "RoleBatch", "parallel_env"]
