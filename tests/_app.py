"""Shared helpers for the app tests (imported by name; pytest puts tests/ on sys.path)."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator

import numpy as np
from _core import wait_until

from workbench.app.snapshot import LARGEST_CANVAS_JS, find_chromium
from workbench.app.workbench import Workbench
from workbench.task.request import PlanRequest

TIMEOUT = 120.0
"""Seconds to wait for a plan, an analysis or a page: generous for two shared cores."""


def fast(request: PlanRequest, **changes) -> PlanRequest:
    """Small grid, torque limits that make the payload matter (Table 3's, on τ − g)."""
    return request.updated(**{"grid": 100, "gravity": "compensated", **changes})


def plot_data(wb: Workbench) -> dict[str, tuple[np.ndarray, ...]]:
    """Every joint plot's columns as the browser receives them, by plot kind."""
    return {kind: tuple(np.array(a) for a in handle.data) for kind, handle in wb.plots.handles.items()}


# -- browser tests (tests/test_browser*.py) ----------------------------------------------------

WAIT_S = 90.0
"""Seconds a browser test waits for the page (software WebGL on two shared cores)."""
DURATION = re.compile(r"Duration: (\d+\.\d+) s")
"""The readout's duration line."""


def wait_for(predicate, timeout: float = WAIT_S, what: str = "condition") -> None:
    """Poll ``predicate()`` until it is true; fail naming ``what`` after ``timeout`` seconds."""
    assert wait_until(predicate, timeout, interval=0.1), f"timed out waiting for {what}"


@contextlib.contextmanager
def served(request: PlanRequest, **options) -> Iterator[tuple]:
    """(server, workbench) of a workbench serving ``request`` on a free port, without the background analyses
    (after every plan they would take the second core from the page) unless ``options`` say otherwise, its
    first plan published and the planner idle; closed and stopped afterwards."""
    from workbench.app.server import start_workbench

    server, workbench = start_workbench(request, port=0, **{"analysis": False, **options})
    try:
        assert workbench.wait_published(1, WAIT_S) and workbench.wait_idle(WAIT_S)
        yield server, workbench
    finally:
        workbench.close()
        server.stop()


def client_of(server):
    """The viser client of the one page connected to ``server``, once it has connected."""
    wait_for(lambda: bool(server.get_clients()), what="the page to connect")
    return next(iter(server.get_clients().values()))


def duration_text(page) -> float:
    """The duration (s) the page's readout shows."""
    return float(DURATION.search(page.get_by_text(DURATION).first.inner_text()).group(1))


VIEWPORT = {"width": 1366, "height": 820}
"""The browser tests' window (CSS pixels; the page is loaded at device pixel ratio 1)."""


@contextlib.contextmanager
def workbench_page(port: int, accept_downloads: bool = False) -> Iterator:
    """A page of the workbench served on ``port`` in headless Chromium: Debian's ``chromium`` on the PATH,
    driven by Playwright (never a downloaded browser), with the snapshot module's launch arguments."""
    from playwright.sync_api import sync_playwright

    from workbench.app.snapshot import LAUNCH_ARGS, find_chromium

    executable = find_chromium()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable, headless=True, args=list(LAUNCH_ARGS))
        context = browser.new_context(viewport=VIEWPORT, accept_downloads=accept_downloads)
        try:
            page = context.new_page()
            page.goto(f"http://127.0.0.1:{port}/?fixedDpr=1")
            yield page
        finally:
            context.close()
            browser.close()


def close_notices(page) -> None:
    """Close the notifications (the "software WebGL" notice and ours) so they do not cover things.

    Clicked from a page script: while the software-rendering notice is up, SwiftShader draws about
    one frame a second and Playwright's own clicks time out (see workbench/app/snapshot.py).
    """
    page.evaluate("document.querySelectorAll('button.mantine-Notification-closeButton').forEach((b) => b.click())")


def scene_canvas(page):
    """The three.js canvas: the largest canvas on the page (the others are uPlot's)."""
    return page.locator("canvas").nth(page.evaluate(LARGEST_CANVAS_JS)["index"])


def dropdown(page, label: str):
    """The dropdown labelled ``label``, once the page shows it, with the page's notices closed (they cover the
    panel), as a user finds it."""
    box = page.get_by_label(label, exact=True)
    box.wait_for(timeout=WAIT_S * 1000)
    close_notices(page)
    return box


def choose(page, label: str, option: str) -> None:
    """Open the dropdown labelled ``label`` with a click and click its ``option``, as a user does."""
    page.get_by_label(label, exact=True).click()
    page.get_by_role("option", name=option, exact=True).click()


def scene_box(page) -> dict[str, float]:
    """The three.js canvas's box on the page (x, y, width, height in px)."""
    return page.evaluate(LARGEST_CANVAS_JS)["box"]


def project(client, point, box) -> tuple[float, float]:
    """Page pixel of a world point (3,) (m), from the client's camera (OpenCV convention, vertical fov);
    ``box``: the canvas's bounding box."""
    from viser import transforms as tf

    cam = client.camera
    rot = tf.SO3(np.asarray(cam.wxyz)).as_matrix()
    p = rot.T @ (np.asarray(point, float) - np.asarray(cam.position))
    f = (box["height"] / 2) / np.tan(cam.fov / 2)
    return box["x"] + box["width"] / 2 + f * p[0] / p[2], box["y"] + box["height"] / 2 + f * p[1] / p[2]


def skip_without_browser() -> None:
    """Skip the calling browser-test module, at its import, unless Playwright's Python package and a chromium
    (Debian's, on PATH) are here to drive a real page."""
    import pytest

    pytest.importorskip("playwright.sync_api")
    if find_chromium() is None:
        pytest.skip("no chromium on PATH", allow_module_level=True)
