"""HARL's rewards (the paper's equations for r'_t, r_t and the lower reward), per CAV, as
arrays. Table-based: "clashed" and "clash" come from the expected reservation table; the
collision signal from SUMO is kept apart and never folded into these."""

from __future__ import annotations

import numpy as np

IN_ZONE, CLASHED, LEFT, AFTER = -1.0, -300.0, 50.0, 0.0
WOULD_CLASH = -50.0


def upper_step_reward(in_zone: np.ndarray, left_now: np.ndarray,
                      clashed: np.ndarray) -> np.ndarray:
    """r'_t of an upper agent for each CAV at one lower step: +50 in the step it leaves the
    agent's zone, -300 while another vehicle asks for its slots, -1 otherwise in the zone,
    0 before and after."""
    return np.where(left_now, LEFT,
                    np.where(in_zone, np.where(clashed, CLASHED, IN_ZONE), AFTER))


def lower_reward(in_zone: np.ndarray, clash: np.ndarray) -> np.ndarray:
    """-50 while the CAV would clash others in the table (asks for slots they hold), else 0."""
    return np.where(in_zone & clash, WOULD_CLASH, 0.0)

