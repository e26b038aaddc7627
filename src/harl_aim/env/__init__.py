"""The PettingZoo face of the simulation, for other people's multi-agent learners: a thin
adapter over the decision process and rollout driver of `harl_aim.rl`; and the same for RLlib
(`rllib_env`, with the optional extra `pip install -e '.[rllib]'`)."""

from harl_aim.env.parallel import IntersectionEnv, parallel_env

__all__ = ["IntersectionEnv", "RLlibIntersectionEnv", "parallel_env", "rllib_env"]


def __getattr__(name: str):
    # RLlib is optional: imported only when its environment is asked for
    if name in ("rllib_env", "RLlibIntersectionEnv"):
        from harl_aim.env import rllib

        return getattr(rllib, name)
    raise AttributeError(f"module 'harl_aim.env' has no attribute {name!r}")
