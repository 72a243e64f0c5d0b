"""Shared helpers for the planner-core tests (imported by name; pytest puts tests/ on sys.path)."""

from __future__ import annotations

import functools

import numpy as np

from workbench.config import load_scenario
from workbench.robot import load_robot


@functools.lru_cache(maxsize=1)
def robot():
    return load_robot()


def lift():
    return load_scenario("lift")


def random_waypoints(rng: np.random.Generator, count: int = 4, spread: float = 0.08) -> np.ndarray:
    """The lift waypoints, each moved by up to ``spread`` m (and rad), reachable ones only."""
    from workbench.kinematics import inverse_kinematics

    base = np.array(lift().waypoints)
    while True:
        wp = base + rng.uniform(-spread, spread, base.shape)
        if inverse_kinematics(robot(), wp).ok.all():
            return wp
