"""Headless snapshots of the browser workbench: ``snapshot(request, out)`` writes a PNG of the page.

The workbench runs in-process on 127.0.0.1 (a free port); once the full plan (and,
for the Trade-off and Jerk tabs, their background analyses) is done, playback is
paused at the requested time, headless Chromium (Debian's ``chromium`` through Playwright) opens the page at a
fixed size with ``?fixedDpr=1``, the "Software WebGL rendering detected" notice
is closed, and the picture is taken when the 3D canvas and the four plots are
drawn and two consecutive screenshots agree. The camera is set explicitly
(:data:`CAMERA`; with a work site, :func:`framing_camera` of the path, the machine
and the site's boxes), so the same request and time give the same picture up to the
solver-time figure in the readout and rasterisation noise.

``workbench snapshot`` (:mod:`workbench.cli`) is a thin wrapper; tests call
:func:`snapshot` directly.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import math
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.task.request import PlanRequest, RequestError
from workbench.task.request_errors import shorten
from workbench.task.work_bounds import MAX_PLAN_DURATION_S
from workbench.task.worksite import Scene

if TYPE_CHECKING:
    from workbench.app.view import PlanView
    from workbench.app.workbench import Workbench

DEFAULT_SIZE = (1600, 900)
MIN_SIZE = (320, 240)
MAX_SIZE = (7680, 4320)
MAX_TIME_S = MAX_PLAN_DURATION_S
"""Largest ``--time`` (s): no plan lasts longer (:mod:`workbench.task.work_bounds`)."""
DEFAULT_FRACTION = 0.4
"""Default snapshot time, as a fraction of the plan's duration (mid-motion)."""
CAMERA: dict[str, Any] = {
    "position": (0.8, -4.4, 1.0), "look_at": (0.8, 0.0, 0.55), "up": (0.0, 0.0, 1.0), "fov_deg": 75.0
}
"""The initial camera of a snapshot without a work site (base frame, m): looking along +y at the arm's plane."""
FRAMED_VIEW = (4.0, -4.1, 2.6)
"""With a work site, the camera looks from this direction (base frame; the workbench's own view, from the front
right and above) at the middle of everything drawn, far enough off to frame it (:func:`framing_camera`)."""
MACHINE_EXTENT = ((-1.2, -0.8, 0.0), (1.2, 0.8, 2.2))
"""A box (m, base frame) about the machine's carrier and cab, framed with the rest (an assumption from the URDF's
drawn size: the tracks and cab sit within about 1.2 m of the swing axis and 2.2 m of the ground)."""


def scene_points(view: PlanView, scene: Scene | None) -> np.ndarray:
    """(P, 3) points (m, base frame) a snapshot frames: the bucket path, the machine, each box's corners."""
    points = [view.tip, np.array(list(itertools.product(*zip(*MACHINE_EXTENT))), float)]
    if scene is not None:
        for box in scene.boxes():
            if box.drawn:
                half = 0.5 * np.array(list(itertools.product((-1, 1), repeat=3)), float) * box.size
                c, s = math.cos(box.yaw), math.sin(box.yaw)
                turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
                points.append(half @ turn.T + np.asarray(box.center, float))
    return np.concatenate(points)


def framing_camera(points: np.ndarray, fov_deg: float, aspect: float, view_dir=FRAMED_VIEW,
                   margin: float = 1.1) -> dict[str, Any]:
    """A camera looking along ``-view_dir`` at the middle of ``points`` (P, 3) that shows all of them in a view
    of vertical field ``fov_deg`` and ``aspect`` (width / height), with ``margin`` to spare.

    The points' bounding sphere (about their box's middle) must fit the narrower of the two fields: it is seen
    from ``radius / sin(half field)`` away."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(points - centre, axis=1).max())
    half_v = math.radians(fov_deg) / 2
    half = min(half_v, math.atan(math.tan(half_v) * aspect))
    direction = np.asarray(view_dir, float) / np.linalg.norm(view_dir)
    distance = margin * radius / math.sin(half)
    return {"position": tuple(centre + distance * direction), "look_at": tuple(centre), "up": (0.0, 0.0, 1.0),
            "fov_deg": fov_deg}
LAUNCH_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-default-apps",
    "--disable-extensions",
    "--disable-sync",
    "--no-first-run",
    "--mute-audio",
    "--hide-scrollbars",
    "--font-render-hinting=none",
)
TABS = ("Plan", "Hydraulics", "Trade-off", "Jerk", "Score")
NOTICE_WAIT_S = 5.0
"""How long after the readout shows to wait for the "Software WebGL rendering detected" notice."""
SIZE = re.compile(r"^\s*(\d{1,6})\s*[xX×]\s*(\d{1,6})\s*$")

HIDE_3D_JS = """() => {
  for (const c of document.querySelectorAll("canvas")) if (!c.closest(".uplot")) c.parentElement.style.display = "none";
}"""
"""Hide the 3D view (viser then draws no frames): pages without the cost of software WebGL
(the soak test's tabs, ``bench_browser_drag.py --hide-3d``)."""
CLOSE_NOTICES_JS = """() => {
    const close = () => document.querySelectorAll('button.mantine-Notification-closeButton').forEach((b) => {
        if (b.closest('.mantine-Notification-root')?.textContent.includes('Software WebGL')) window.__softwareNotice = true;
        b.click();
    });
    close();
    if (!window.__snapshotObserver) {
        window.__snapshotObserver = new MutationObserver(close);
        window.__snapshotObserver.observe(document, {subtree: true, childList: true});
    }
}"""
"""Close every notification now and as soon as one appears. The "Software WebGL rendering detected"
notice comes a moment after connecting; while it is shown, SwiftShader draws about one frame a
second (measured: 1 fps with it, 50 fps without), so Playwright clicks on it time out."""

CHARTS_JS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(({chart}) => ({
    title: chart.root.querySelector('.u-title')?.textContent,
    points: chart.data[0].length,
    xmax: chart.scales.x.max, ymax: chart.scales.y.max,
    cursor: chart.data[chart.data.length - 1].some((v) => v !== null && Number.isFinite(v)),
    width: chart.width, height: chart.height,
}))"""


class SnapshotError(Exception):
    """A snapshot could not be taken; ``exit_code`` is what ``workbench snapshot`` returns.

    2: bad input (size, time, scenario) or a plan the planner refuses (infeasible, unreachable);
    1: anything else (no browser, the page never drew, solver failure).
    """

    def __init__(self, message: str, exit_code: int = 1):
        super().__init__(message)
        self.exit_code = exit_code


@dataclass(frozen=True)
class Snapshot:
    """What :func:`snapshot` wrote.

    Attributes:
        path: the PNG file.
        size: (width, height) in pixels.
        time_s: the playback time shown (s).
        duration_s: the plan's duration (s).
        elapsed_s: wall time of the whole snapshot (s).
    """

    path: Path
    size: tuple[int, int]
    time_s: float
    duration_s: float
    elapsed_s: float


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` → (W, H) in pixels; :class:`RequestError` if malformed or out of range."""
    m = SIZE.match(text or "")
    if not m:
        raise RequestError(f"--size: expected WIDTHxHEIGHT in pixels (e.g. 1600x900), got {shorten(text)}")
    w, h = int(m.group(1)), int(m.group(2))
    if not (MIN_SIZE[0] <= w <= MAX_SIZE[0] and MIN_SIZE[1] <= h <= MAX_SIZE[1]):
        raise RequestError(
            f"--size: {w}x{h} is out of range ({MIN_SIZE[0]}x{MIN_SIZE[1]} to {MAX_SIZE[0]}x{MAX_SIZE[1]})"
        )
    return w, h


def find_chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def snapshot(
    request: PlanRequest,
    out: str | Path,
    time_s: float | None = None,
    size: tuple[int, int] = DEFAULT_SIZE,
    backend: str | None = None,
    tab: str = "Plan",
    timeout: float = 120.0,
    chromium: str | None = None,
) -> Snapshot:
    """Plan ``request`` in a headless workbench and write a PNG of the page to ``out``.

    Args:
        request: the scenario (planned at its own grid; a coarse plan comes first, as in the app).
        out: the PNG to write (its folder must exist).
        time_s: playback time to pause at (s), clipped to the plan; None: 40 % of the duration.
        size: browser viewport (width, height) in pixels; the PNG has this size.
        backend: planner back end (None: the planner's default).
        tab: the right panel's tab to show (one of :data:`TABS`).
        timeout: seconds allowed for each wait (plan, analyses, page).
        chromium: the browser executable (default: ``chromium`` on PATH).

    Raises:
        SnapshotError: with ``exit_code`` 2 for bad input or a refused plan, 1 otherwise.
    """
    began = time.perf_counter()
    out = Path(out)
    try:
        request = request.validate()
    except RequestError as exc:
        raise SnapshotError(str(exc), 2) from None
    if time_s is not None and (isinstance(time_s, bool) or not isinstance(time_s, (int, float))
                               or not (math.isfinite(time_s) and 0 <= time_s <= MAX_TIME_S)):
        raise SnapshotError(f"--time: must be a number from 0 to {MAX_TIME_S:g} (s), got {shorten(time_s)}", 2)
    if not (isinstance(tab, str) and tab in TABS):
        raise SnapshotError(f"--tab: expected one of {TABS}, got {shorten(tab)}", 2)
    if out.is_dir():
        raise SnapshotError(f"--out {shorten(str(out))}: is a directory, expected a PNG file name", 2)
    if not out.parent.is_dir():
        raise SnapshotError(f"--out {shorten(str(out))}: no such directory {shorten(str(out.parent))}", 2)

    from workbench.app.server import start_workbench
    from workbench.app.summary import plan_summary

    try:
        with contextlib.redirect_stdout(io.StringIO()):  # no viser banner: nobody visits this server by hand
            # The analyses show on their own tabs only: a picture of the Plan tab does without them. Nobody
            # drags here, so they plan in this process: no second one to start (seconds of imports).
            server, workbench = start_workbench(request, "127.0.0.1", 0, backend, analysis=tab != "Plan",
                                                analysis_fn=plan_summary)
    except OSError as exc:
        raise SnapshotError(f"cannot start the workbench on 127.0.0.1: {exc}", 1) from None
    try:
        view = _wait_for_plan(workbench, timeout)
        duration = view.duration
        camera = CAMERA
        if request.scene is not None:  # the truck, the trench and the swing's arc: frame them all
            camera = framing_camera(scene_points(view, request.scene), CAMERA["fov_deg"], _scene_aspect(size))
        _set_camera(server, camera)
        if not workbench.wait_analysis(timeout):
            raise SnapshotError("the trade-off and jerk analyses did not finish in time", 1)
        t = duration * DEFAULT_FRACTION if time_s is None else min(float(time_s), duration)
        workbench.seek(t)
        _wait(lambda: abs(workbench.panels.time.value - round(t, 2)) < 1e-9, timeout, "the paused frame")
        chromium = chromium or find_chromium()
        if chromium is None:
            raise SnapshotError("no chromium on PATH (install Debian's chromium)", 1)
        _browser_shot(f"http://127.0.0.1:{server.get_port()}/?fixedDpr=1", out, size, tab, chromium, timeout, server)
    finally:
        workbench.close()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    return Snapshot(out, size, t, duration, time.perf_counter() - began)


def _scene_aspect(size: tuple[int, int]) -> float:
    """Width / height of the 3D view in a page of ``size`` (px): the page less the two side panels (an estimate
    from the workbench's layout: about 330 px of controls and 430 px of plots)."""
    width, height = size
    return max(width - 760, 200) / max(height, 1)


def _set_camera(server, camera: dict[str, Any] = CAMERA) -> None:
    """The initial camera (before any browser connects)."""
    cam = server.initial_camera
    cam.position = camera["position"]
    cam.look_at = camera["look_at"]
    cam.up = camera["up"]
    cam.fov = math.radians(camera["fov_deg"])


def _wait(predicate, timeout: float, what: str, period: float = 0.05) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise SnapshotError(f"timed out waiting for {what}", 1)
        time.sleep(period)


def _wait_for_plan(workbench: Workbench, timeout: float) -> PlanView:
    """Block until the full plan is on screen; a failed plan is a :class:`SnapshotError`."""
    if not workbench.wait_idle(timeout):
        raise SnapshotError(f"the plan did not finish within {timeout:g} s", 1)
    fault = workbench.fault
    if fault is not None:
        from workbench.planner.outcome import PlanStatus

        code = PlanStatus(fault.status).exit_code
        raise SnapshotError(f"{fault.status}: {fault.message}", code)
    view = workbench.view
    if view is None or view.preview:
        raise SnapshotError("no full plan on screen", 1)
    return view


def _browser_shot(url: str, out: Path, size: tuple[int, int], tab: str, chromium: str, timeout: float, server) -> None:
    """Open ``url`` in headless Chromium and write the settled page to ``out``."""
    try:
        from playwright.sync_api import Error as PlaywrightError
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        raise SnapshotError(f"Playwright is not installed ({exc}); pip install playwright", 1) from None
    ms = timeout * 1000
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True, args=list(LAUNCH_ARGS))
            try:
                context = browser.new_context(
                    viewport={"width": size[0], "height": size[1]}, device_scale_factor=1, reduced_motion="reduce"
                )
                page = context.new_page()
                page.add_init_script(f"({CLOSE_NOTICES_JS})()")
                page.goto(url)
                _wait(lambda: len(server.get_clients()) > 0, timeout, "the page to connect")
                page.get_by_text("Connecting").wait_for(state="hidden", timeout=ms)
                page.get_by_text(re.compile(r"Duration: \d")).first.wait_for(timeout=ms)
                with contextlib.suppress(SnapshotError):  # hardware WebGL shows no notice
                    _wait(lambda: page.evaluate("() => !!window.__softwareNotice"), NOTICE_WAIT_S, "the notice")
                _close_notices(page, timeout)
                if tab != "Plan":
                    page.get_by_role("tab", name=tab).click()
                page.evaluate("document.activeElement && document.activeElement.blur()")
                page.mouse.move(0, size[1] - 1)  # no hover effects anywhere that matters
                _wait(lambda: _plots_drawn(page), timeout, "the four plots")
                _wait(lambda: _canvas_drawn(page), timeout, "the 3D canvas")
                png = _settled_screenshot(page, timeout)
                out.write_bytes(png)
            finally:
                browser.close()
    except PlaywrightError as exc:
        raise SnapshotError(f"the browser failed: {exc}".splitlines()[0], 1) from None


def _close_notices(page, timeout: float) -> None:
    """Wait until no notification is left (:data:`CLOSE_NOTICES_JS` clicks their close buttons)."""
    page.evaluate(CLOSE_NOTICES_JS)
    _wait(lambda: page.locator(".mantine-Notification-root").count() == 0, timeout, "the notifications to close")


def _plots_drawn(page) -> bool:
    """The four joint plots (by their titles: the Trade-off tab has uPlot charts too) are drawn with the cursor."""
    charts = [c for c in page.evaluate(CHARTS_JS) if (c["title"] or "").startswith("Joint ")]
    return len(charts) == 4 and all(
        c["points"] > 1 and c["xmax"] is not None and c["ymax"] is not None and c["cursor"] for c in charts
    )


LARGEST_CANVAS_JS = """() => {
    const boxes = Array.from(document.querySelectorAll('canvas'), (c) => c.getBoundingClientRect());
    if (!boxes.length) return null;
    const areas = boxes.map((b) => b.width * b.height);
    const i = areas.indexOf(Math.max(...areas));
    const b = boxes[i];
    return {index: i, box: {x: b.x, y: b.y, width: b.width, height: b.height}};
}"""
"""Index and page box of the largest canvas, the three.js one (None: no canvas), in one page script: a
bounding box per canvas from Playwright is a round trip each, seconds in all while software WebGL draws."""


def _canvas_drawn(page) -> bool:
    """The three.js canvas (the largest canvas) shows the scene: many colours, not one flat background.

    Its part of a page screenshot: an element's own screenshot first waits for it to be stable over
    animation frames, seconds while software WebGL draws."""
    from PIL import Image

    largest = page.evaluate(LARGEST_CANVAS_JS)
    box = None if largest is None else largest["box"]
    if box is None or box["width"] < 1 or box["height"] < 1:
        return False
    return colour_count(np.asarray(Image.open(io.BytesIO(page.screenshot(clip=box))).convert("RGB"))) > 50


def colour_count(image: np.ndarray) -> int:
    """How many colours an (H, W, 3) uint8 image has, each channel in steps of 8 (a drawn scene has
    hundreds, a blank canvas one or two). Each colour packed in one integer: ``np.unique(axis=0)`` over
    the rows of a 1600×900 picture takes seconds."""
    q = np.asarray(image, np.int32) // 8
    return len(np.unique((q[..., 0] << 10) | (q[..., 1] << 5) | q[..., 2]))


def _settled_screenshot(page, timeout: float, tries: int = 20) -> bytes:
    """Screenshots until two in a row are the same (animations and late redraws have settled)."""
    deadline = time.monotonic() + timeout
    last = page.screenshot(animations="disabled", caret="hide")
    for _ in range(tries):
        time.sleep(0.3)
        shot = page.screenshot(animations="disabled", caret="hide")
        if shot == last or time.monotonic() > deadline:
            return shot
        last = shot
    return last

