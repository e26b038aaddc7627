"""Reinforcement learning: the learned methods' decision processes (who decides, when, on which
observation, for which reward), the rollout driver that feeds them SUMO's snapshots, SAC,
replay memories, checkpoints and the trainer."""
