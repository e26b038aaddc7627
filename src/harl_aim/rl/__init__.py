"""Reinforcement learning: observations (issue 4); SAC, replay and the trainer follow."""
