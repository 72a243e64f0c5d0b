"""The pipeline's per-path caches (workbench/planner/caches.py): a plan made from them is the plan
made without them, number for number; what a result depends on is in its key."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from _core import lift, robot

from workbench.model.robot import load_robot
from workbench.planner import caches as caches_module
from workbench.planner import pipeline
from workbench.planner.caches import PlanCaches
from workbench.task.curves import PathError
from workbench.task.scenario import load_scenario


def test_a_path_is_built_once_per_robot_and_waypoints_and_a_failure_is_not_kept():
    caches = PlanCaches()
    wps = lift().waypoints
    path = caches.joint_path(robot(), wps)
    assert caches.joint_path(robot(), wps) is path
    moved = ((wps[0][0] + 0.05,) + tuple(wps[0][1:]),) + wps[1:]
    other = caches.joint_path(robot(), moved)
    assert other is not path and not np.allclose(other.spline(0.0), path.spline(0.0))
    # An equal model (the same URDF read again) finds the entry; one with other joint ranges has its own.
    assert caches.joint_path(load_robot(), wps) is path
    narrower = replace(robot().limits, lower=robot().limits.lower + 1e-3)
    assert caches.joint_path(replace(robot(), limits=narrower), wps) is not path
    with pytest.raises(PathError, match="waypoint 1"):
        caches.joint_path(robot(), ((9.0, 0.0, 0.0),) + wps[1:])
    with pytest.raises(PathError, match="waypoint 1"):  # asked again, computed again
        caches.joint_path(robot(), ((9.0, 0.0, 0.0),) + wps[1:])


def test_the_grid_dynamics_are_per_payload_and_grid():
    caches = PlanCaches()
    wps = lift().waypoints
    light, heavy = caches.on_grid(robot(), wps, 100, 0.0), caches.on_grid(robot(), wps, 100, 70.0)
    assert caches.on_grid(robot(), wps, 100, 0.0) is light
    assert heavy is not light and np.all(np.abs(heavy.dynamics_mid.g[:, 0]) > np.abs(light.dynamics_mid.g[:, 0]))
    assert len(caches.on_grid(robot(), wps, 50, 0.0).s) == 51


@pytest.mark.parametrize("scenario", ["lift", "truck-loading-no-dig"])
def test_plans_from_the_caches_equal_plans_without_them(scenario, monkeypatch):
    """A session's replans (payload, η₁, then a moved waypoint) with everything kept equal the same
    requests planned with every cache emptied first, to rounding."""
    monkeypatch.setattr(caches_module, "CACHES", PlanCaches())
    base = load_scenario(scenario).updated(grid=120)
    wps = base.waypoints
    moved = wps[:1] + ((wps[1][0] + 0.04,) + tuple(wps[1][1:]),) + wps[2:]
    requests = [base, base.updated(payload_kg=20.0), base.updated(eta=0.8), base.updated(waypoints=moved), base]
    kept = [pipeline.plan(r, robot()) for r in requests]
    fresh = []
    for r in requests:
        caches_module.CACHES.clear()
        fresh.append(pipeline.plan(r, robot()))
    for a, b in zip(kept, fresh):
        assert a.ok and b.ok, (a.message, b.message)
        assert a.time_s == pytest.approx(b.time_s, rel=1e-12) and a.energy == pytest.approx(b.energy, rel=1e-12)
        np.testing.assert_allclose(a.samples.tau, b.samples.tau, rtol=0, atol=1e-9)
    assert kept[1].time_s != kept[0].time_s and kept[3].time_s != kept[0].time_s
