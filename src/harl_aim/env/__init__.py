"""The PettingZoo face of the simulation, for other people's multi-agent learners: a thin
adapter over the decision process and rollout driver of `harl_aim.rl`."""

from harl_aim.env.parallel import IntersectionEnv, parallel_env

__all__ = ["IntersectionEnv", "parallel_env"]
