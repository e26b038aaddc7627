"""The PettingZoo face of the simulation, for other people's multi-agent learners, and the
per-role interfaces our own trainers use."""

from harl_aim.env.hierarchical import HierarchicalCore, Outcome, RoleBatch
from harl_aim.env.parallel import IntersectionEnv, parallel_env
from harl_aim.env.single_level import SingleLevelCore

__all__ = ["HierarchicalCore", "IntersectionEnv", "Outcome", "RoleBatch", "SingleLevelCore",
           "parallel_env"]
