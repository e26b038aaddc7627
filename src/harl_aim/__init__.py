"""harl-aim: autonomous intersection management (HARL and its baselines) on Eclipse SUMO."""

__version__ = "0.1.0"
