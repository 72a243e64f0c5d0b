"""A snapshot of a scenario with a work site frames all of it (workbench/app/snapshot.py: framing_camera): every point
of the bucket path, the machine and the truck's and trench's boxes projects inside the picture, and the framing
is not loose. The projection here is an independent pinhole (look-at basis, vertical field of view)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _core import robot

from workbench.app.snapshot import CAMERA, framing_camera, scene_points
from workbench.app.state import spatial_request
from workbench.app.view import plan_view
from workbench.model.robot import machine_of
from workbench.planner.pipeline import plan
from workbench.task.scenario import load_scenario


def project(camera: dict, points: np.ndarray, aspect: float) -> np.ndarray:
    """(P, 2) points in normalised image coordinates (−1…1 across the width and the height) seen by ``camera``."""
    eye, target = np.asarray(camera["position"]), np.asarray(camera["look_at"])
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, camera["up"])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = points - eye
    depth = rel @ forward
    assert np.all(depth > 0), "a point behind the camera"
    tan_v = math.tan(math.radians(camera["fov_deg"]) / 2)
    return np.column_stack([(rel @ right) / depth / (tan_v * aspect), (rel @ up) / depth / tan_v])


@pytest.mark.parametrize("aspect", [1.0, 840 / 900, 1.6])
def test_a_work_site_is_framed_whole_and_not_loosely(aspect):
    request = spatial_request(load_scenario("truck-loading-no-dig").updated(grid=100))
    out = plan(request, machine_of(robot()))
    assert out.ok, out.message
    points = scene_points(plan_view(out, machine_of(robot())), request.scene)
    assert len(points) > len(out.samples.t) + 8  # the path, the machine and the boxes' corners
    camera = framing_camera(points, CAMERA["fov_deg"], aspect)
    seen = project(camera, points, aspect)
    assert np.abs(seen).max() <= 1.0  # all in the picture
    assert np.abs(seen).max() >= 0.5  # and it fills at least half of it along one axis
