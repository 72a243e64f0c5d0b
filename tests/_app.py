"""Shared helpers for the app tests (imported by name; pytest puts tests/ on sys.path)."""

from __future__ import annotations

import numpy as np

from workbench.app.workbench import Workbench
from workbench.request import PlanRequest

TIMEOUT = 120.0
"""Seconds to wait for a plan, an analysis or a page: generous for two shared cores."""


def fast(request: PlanRequest, **changes) -> PlanRequest:
    """Small grid, torque limits that make the payload matter (Table 3's, on τ − g)."""
    return request.updated(**{"grid": 100, "gravity": "compensated", **changes})


def plot_data(wb: Workbench) -> dict[str, tuple[np.ndarray, ...]]:
    """Every joint plot's columns as the browser receives them, by plot kind."""
    return {kind: tuple(np.array(a) for a in handle.data) for kind, handle in wb.plots.handles.items()}


# -- browser tests (tests/test_browser*.py) ----------------------------------------------------


def close_notices(page) -> None:
    """Close the notifications (the "software WebGL" notice and ours) so they do not cover things.

    Clicked from a page script: while the software-rendering notice is up, SwiftShader draws about
    one frame a second and Playwright's own clicks time out (see workbench/snapshot.py).
    """
    page.evaluate("document.querySelectorAll('button.mantine-Notification-closeButton').forEach((b) => b.click())")


def scene_canvas(page):
    """The three.js canvas: the largest canvas on the page (the others are uPlot's)."""
    canvases = page.locator("canvas").all()

    def area(canvas) -> float:
        box = canvas.bounding_box()
        return box["width"] * box["height"] if box else 0.0

    return max(canvases, key=area)


def project(client, point, box) -> tuple[float, float]:
    """Page pixel of a world point (3,) (m), from the client's camera (OpenCV convention, vertical fov);
    ``box``: the canvas's bounding box."""
    from viser import transforms as tf

    cam = client.camera
    rot = tf.SO3(np.asarray(cam.wxyz)).as_matrix()
    p = rot.T @ (np.asarray(point, float) - np.asarray(cam.position))
    f = (box["height"] / 2) / np.tan(cam.fov / 2)
    return box["x"] + box["width"] / 2 + f * p[0] / p[2], box["y"] + box["height"] / 2 + f * p[1] / p[2]
