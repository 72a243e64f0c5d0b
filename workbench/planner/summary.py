"""A plan reduced to what the background analyses read, for planning in another process.

:func:`plan_summary` is what the analysis process (:mod:`workbench.app.analysis_process`) runs:
it lives outside :mod:`workbench.app` so that process imports the planner alone, not viser and
the app (a second off the start of every analysis process).
"""

from __future__ import annotations

from dataclasses import replace

from workbench.planner.pipeline import PlanOutcome, plan
from workbench.request import PlanRequest
from workbench.robot import RobotModel, load_robot

_ROBOT: list[RobotModel] = []
"""This process's robot model, loaded on its first plan."""


def plan_summary(request: PlanRequest, backend: str) -> PlanOutcome:
    """Plan on the bundled robot and keep only what the tabs read (no samples, path or problem)."""
    if not _ROBOT:
        _ROBOT.append(load_robot())
    out = plan(request, _ROBOT[0], backend=backend)
    return replace(out, path=None, problem=None, b=None, trajectory=None, samples=None)
