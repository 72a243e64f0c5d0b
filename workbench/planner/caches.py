"""What the pipeline keeps between plans: the results that depend on the path, not its timing.

A replanning session asks again and again for one path: a payload or η₁ slider moves the timing,
and a drag moves one leg of a loading cycle, not the others. :class:`PlanCaches` keeps, per robot
and waypoints, the joint path (IK), its clearance against the scene, its rows' raw material on the
grid (:class:`~workbench.planner.problem.PathOnGrid`, per payload too) and the task's references.

Entries are keyed by the robot's key (:attr:`~workbench.model.robot.RobotModel.key`) and the waypoints
(a path is a function of the two), with what else each result depends on (:mod:`workbench.model.memo`). A
path and its grid data are a few hundred kB each, so few are kept (a session's last few paths and payloads);
a clearance report or a reference is small.
"""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np

from workbench.model.memo import LruCache
from workbench.model.robot import RobotModel
from workbench.model.soil import SoilCut
from workbench.planner.objective import REFERENCE_GRID, Reference
from workbench.planner.problem import PathOnGrid, path_on_grid
from workbench.task.clearance import ClearanceReport, path_clearance
from workbench.task.curves import JointPath
from workbench.task.path import joint_path
from workbench.task.request import PlanRequest
from workbench.task.worksite import Scene


class PlanCaches:
    """The per-path results of recent plans: ``paths`` joint paths and as many paths on a grid, ``small``
    clearance reports and references. Thread-safe."""

    def __init__(self, paths: int = 16, small: int = 64) -> None:
        self._paths: LruCache[JointPath] = LruCache(paths)
        self._grids: LruCache[PathOnGrid] = LruCache(paths)
        self._clearances: LruCache[ClearanceReport] = LruCache(small)
        self._references: LruCache[Reference] = LruCache(small)

    def joint_path(self, robot: RobotModel, waypoints: tuple) -> JointPath:
        """:func:`~workbench.task.path.joint_path` of the waypoints (a :class:`PathError` is not kept)."""
        return self._paths.get((robot.key, waypoints), lambda: joint_path(robot, np.array(waypoints)))

    def clearance(self, robot: RobotModel, scene: Scene | None, waypoints: tuple) -> ClearanceReport:
        """:func:`~workbench.task.clearance.path_clearance` of the joint path of ``waypoints`` in the scene."""
        return self._clearances.get((robot.key, scene, waypoints),
                                    lambda: path_clearance(robot, scene, self.joint_path(robot, waypoints)))

    def on_grid(self, robot: RobotModel, waypoints: tuple, grid: int, payload_kg: float,
                load: SoilCut | None = None) -> PathOnGrid:
        """:func:`~workbench.planner.problem.path_on_grid` of the joint path of ``waypoints`` with the payload (kg)
        and the soil cut."""
        return self._grids.get((robot.key, waypoints, grid, payload_kg, load),
                               lambda: path_on_grid(robot, self.joint_path(robot, waypoints), grid, payload_kg, load))

    def reference(self, robot: RobotModel, request: PlanRequest, compute: Callable[[], Reference]) -> Reference:
        """The task's references, from ``compute()`` on a miss: they depend on the path, the limits and
        the settings, not on the payload, η₁ or the pump's power."""
        d = request.to_dict()
        keep = ("waypoints", "limits", "limit_set", "gravity", "ignore_torque", "energy", "hydraulics", "soil")
        task = json.dumps({k: d.get(k) for k in keep}, sort_keys=True)
        return self._references.get((robot.key, task, request.soil_cut, min(request.grid, REFERENCE_GRID)), compute)

    def clear(self) -> None:
        """Forget everything (a cold start)."""
        for cache in (self._paths, self._clearances, self._grids, self._references):
            cache.clear()


CACHES = PlanCaches()
"""The planner's per-path results, shared by every plan of the process."""
