"""excavator-workbench: time–energy optimal, jerk-limited excavator trajectories.

The public API, imported on first use (``import workbench`` itself loads nothing heavy)::

    from workbench import load_robot, load_scenario, plan

    outcome = plan(load_scenario("lift").updated(payload_kg=53.0), load_robot())
    print(outcome.status, outcome.time_s, outcome.verification.ok)

- :func:`load_robot` → :class:`~workbench.model.robot.RobotModel` (URDF + joint_limits.yaml): the planar
  arm the planner plans; :func:`load_machine` the four-joint chain with the swing, whose
  :class:`SpatialDynamics` gives the torques of a swinging arm.
- :func:`load_scenario` → :class:`PlanRequest` (a built-in name or a scenario / trajectory file;
  the file's JSON Schema is ``workbench/task/scenario.schema.json``).
- :func:`plan` (or :class:`WarmPlanner` for a series of nearby requests) → :class:`PlanOutcome`,
  whose :class:`PlanStatus` says how it ended (a loading cycle's a :class:`CycleOutcome`, with its
  legs and metrics); bad input is :class:`RequestError`.
- :func:`ratio_names` labels the verification's peak ratios (joints, cylinders, pump).
- :func:`read_recording` → :class:`~workbench.scoring.recording.Recording` (an operator's run from a CSV,
  trajectory file or ROS 2 bag, checked); :func:`score_run` → :class:`~workbench.scoring.comparison.Score`,
  the run against the optimum on its own path (``Score.document()`` is the report).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_HOMES = {
    "load_robot": "workbench.model.robot",
    "load_machine": "workbench.model.robot",
    "SpatialDynamics": "workbench.model.spatial_dynamics",
    "RobotModel": "workbench.model.robot",
    "load_scenario": "workbench.task.scenario",
    "parse_scenario": "workbench.task.scenario",
    "PlanRequest": "workbench.task.request",
    "RequestError": "workbench.task.request",
    "plan": "workbench.planner.pipeline",
    "WarmPlanner": "workbench.planner.pipeline",
    "PlanOutcome": "workbench.planner.outcome",
    "CycleOutcome": "workbench.planner.outcome",
    "PlanStatus": "workbench.planner.outcome",
    "ratio_names": "workbench.planner.verify",
    "read_recording": "workbench.scoring.recording",
    "score_run": "workbench.scoring.comparison",
}

__all__ = [
    "CycleOutcome",
    "PlanOutcome",
    "PlanRequest",
    "PlanStatus",
    "RequestError",
    "RobotModel",
    "SpatialDynamics",
    "WarmPlanner",
    "load_machine",
    "load_robot",
    "load_scenario",
    "parse_scenario",
    "plan",
    "ratio_names",
    "read_recording",
    "score_run",
]

if TYPE_CHECKING:
    from workbench.model.robot import RobotModel, load_machine, load_robot
    from workbench.model.spatial_dynamics import SpatialDynamics
    from workbench.planner.outcome import CycleOutcome, PlanOutcome, PlanStatus
    from workbench.planner.pipeline import WarmPlanner, plan
    from workbench.planner.verify import ratio_names
    from workbench.scoring.comparison import score_run
    from workbench.scoring.recording import read_recording
    from workbench.task.request import PlanRequest, RequestError
    from workbench.task.scenario import load_scenario, parse_scenario


def __getattr__(name: str) -> Any:
    # Lazy, so `python -m workbench --help` and `import workbench.task.request` stay cheap.
    if name not in _HOMES:
        raise AttributeError(f"module 'workbench' has no attribute {name!r}")
    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
