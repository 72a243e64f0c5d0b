"""The workbench driven in a real headless browser (Debian chromium through Playwright).

One server and one page for the module (connecting costs seconds on 2 cores), and one
second tab for the two-tab tests at the end; the tests run in order and each saves a
screenshot to ``artifacts/``. The payload test
also refreshes ``docs/workbench.png`` for the README.

Run only these: ``pytest -m browser``; skip them: ``pytest -m "not browser"``.
"""

from __future__ import annotations

import io
import json
import time
from pathlib import Path

import numpy as np
import pytest
from _app import (
    DURATION,
    WAIT_S,
    client_of,
    close_notices,
    duration_text,
    project,
    scene_box,
    scene_canvas,
    served,
    skip_without_browser,
    wait_for,
    workbench_page,
)
from _core import wait_until

from workbench.app.snapshot import HIDE_3D_JS, colour_count
from workbench.outputs.export import FORMAT
from workbench.task.scenario import load_scenario

pytestmark = pytest.mark.browser
skip_without_browser()

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "artifacts"
DOCS_SHOT = ROOT / "docs" / "workbench.png"


@pytest.fixture(scope="module")
def app():
    # Table 3's torques on τ − g, so the payload changes the duration; grid 200 keeps each plan near a second.
    # Without the background analyses (served's default; their tab has its own browser test).
    request = load_scenario("lift").updated(grid=200, gravity="compensated")
    with served(request) as (server, workbench):
        yield server, workbench


@pytest.fixture(scope="module")
def page(app):
    server, _ = app
    ARTIFACTS.mkdir(exist_ok=True)
    with workbench_page(server.get_port(), accept_downloads=True) as page:
        yield page


def shot(page, name: str) -> None:
    page.screenshot(path=str(ARTIFACTS / f"browser_{name}.png"))


def test_page_connects_and_shows_the_first_plan(app, page):
    server, workbench = app
    client_of(server)
    page.get_by_text(DURATION).first.wait_for(timeout=WAIT_S * 1000)
    page.get_by_text("Connecting").wait_for(state="hidden", timeout=WAIT_S * 1000)
    wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006), what="the readout")
    close_notices(page)
    assert page.get_by_text("Verification: passed").count() >= 1
    t0 = workbench.clock.t
    wait_for(lambda: workbench.clock.t != t0, what="playback")  # the excavator moves from the start
    assert page.get_by_role("button", name="Pause", exact=True).count() == 1
    # Software rendering on 2 cores makes every screenshot of a moving scene slow: hold the
    # animation still (a mid-lift pose) from here on.
    workbench.seek(0.45 * workbench.view.duration)
    page.get_by_role("button", name="Play", exact=True).wait_for(timeout=WAIT_S * 1000)
    shot(page, "connected")


def test_3d_canvas_is_not_blank(app, page):
    from PIL import Image

    server, _ = app
    client_of(server)
    seen = {}

    def drawn() -> bool:
        """The canvas as now drawn: many colours, much of it off the background, the excavator's yellow."""
        image = np.asarray(Image.open(io.BytesIO(scene_canvas(page).screenshot())).convert("RGB")).astype(int)
        background = np.median(image.reshape(-1, 3), axis=0)
        seen.update(shape=image.shape, colours=colour_count(image),
                    differs=(np.abs(image - background).sum(axis=2) > 60).mean(),
                    yellow=((image[..., 0] > 150) & (image[..., 1] > 100) & (image[..., 2] < 90)).mean())
        return seen["colours"] > 50 and seen["differs"] > 0.05 and seen["yellow"] > 0.005

    wait_for(drawn, what="the scene to be drawn")  # software WebGL may not have drawn a frame yet
    h, w, _ = seen["shape"]
    assert h > 300 and w > 300
    shot(page, "canvas")


CHARTS_JS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(({chart}) => ({
    title: chart.root.querySelector('.u-title')?.textContent,
    points: chart.data[0].length,
    series: chart.data.length,
    ymin: chart.scales.y.min, ymax: chart.scales.y.max,
    xmax: chart.scales.x.max,
    width: chart.width, height: chart.height,
}))"""


def test_four_plots_are_drawn(app, page):
    _, workbench = app

    seen: list = []

    def drawn() -> bool:  # a data push re-ranges the scales; read them when settled
        seen[:] = page.evaluate(CHARTS_JS)
        return len(seen) == 4 and all(c["xmax"] is not None and c["ymax"] is not None and c["width"] > 200
                                      and c["height"] > 80 for c in seen)

    # The page's own wait (software WebGL beside a busy worker: a chart may be laid out after its data has
    # come), and what it last saw if it fails.
    assert wait_until(drawn, WAIT_S, interval=0.2), f"four plots with their scales and sizes: the page has {seen}"
    charts = page.evaluate(CHARTS_JS)
    assert len(charts) == 4, charts
    titles = sorted(c["title"] for c in charts)
    assert titles == sorted(
        ["Joint velocity (rad/s)", "Joint acceleration (rad/s²)", "Joint jerk (rad/s³)", "Joint torque τ − g (N·m)"]
    )
    for c in charts:
        assert c["points"] > 100 and c["series"] == 18  # t, 4 + 4 joints (the swing first), 8 limits, cursor
        assert c["ymin"] is not None and c["ymax"] is not None and c["ymax"] > c["ymin"]
        assert c["xmax"] == pytest.approx(workbench.view.t[-1], abs=0.05)
        assert c["width"] > 200 and c["height"] > 80
    shot(page, "plots")


def test_payload_slider_changes_the_duration(app, page):
    _, workbench = app
    close_notices(page)
    page.get_by_role("button", name="Keep as reference").click()
    wait_for(lambda: workbench.reference is not None, what="the reference")
    before = duration_text(page)
    slider = page.locator('[role="slider"][aria-valuemax="300"]').first
    slider.focus()
    page.keyboard.press("End")  # Table 3's torques: 300 kg is much slower than 70 kg
    wait_for(lambda: workbench.state.request.payload_kg == 300.0, what="the payload to arrive")
    assert workbench.wait_idle(WAIT_S)
    # The plan may be settled (replanned afresh) after the first one shows: wait for the final one.
    wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006), what="the readout")
    after = duration_text(page)
    assert after > before + 0.5
    # Every chart's clock follows the new plan (its x range is the plan's, not the first plan's).
    wait_for(lambda: all(c["xmax"] == pytest.approx(workbench.view.t[-1], abs=0.05) for c in page.evaluate(CHARTS_JS)),
             what="the charts' x range to follow the new plan")
    assert page.get_by_text("vs reference").count() >= 1
    page.evaluate("document.activeElement && document.activeElement.blur()")  # no slider tooltip in the picture
    page.locator(".mantine-Slider-label").first.wait_for(state="hidden", timeout=WAIT_S * 1000)  # until it fades
    close_notices(page)
    shot(page, "payload")
    DOCS_SHOT.parent.mkdir(exist_ok=True)
    page.screenshot(path=str(DOCS_SHOT))


def test_dragging_a_waypoint_replans(app, page):
    server, workbench = app
    client = client_of(server)
    k = 2  # above ground, clear of the arm
    start = np.array(workbench.state.request.waypoints[k])
    published = workbench.published
    box = scene_box(page)
    centre = np.array(workbench.scene.waypoint_positions()[k])
    x0, y0 = project(client, centre + np.array([0.0, 0.0, 0.6 * 0.32]), box)  # on the gizmo's z arrow
    page.mouse.move(x0, y0)
    page.mouse.down()
    for i in range(1, 13):
        page.mouse.move(x0, y0 - 3 * i)
        time.sleep(0.04)
    page.mouse.up()
    wait_for(lambda: workbench.state.request.waypoints[k][2] > start[2] + 0.05, what="the waypoint to move")
    assert workbench.wait_idle(WAIT_S)
    moved = workbench.state.request.waypoints[k]
    assert moved[:2] == pytest.approx(start[:2], abs=1e-6)  # the x and y arrows were not touched
    assert workbench.published > published
    assert workbench.fault is None and not workbench.view.preview
    assert workbench.view.outcome.request.waypoints[k] == pytest.approx(moved)  # the plan on screen is the new one
    wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006), what="the readout")
    shot(page, "drag")


def test_an_unreachable_waypoint_is_reported_to_the_tab(app, page):
    server, workbench = app
    client = client_of(server)
    good = workbench.view
    workbench.set_waypoint_field("x", 3.6, client)  # what the x field's callback does
    assert workbench.wait_idle(WAIT_S)
    page.get_by_text("No plan: unreachable").first.wait_for(timeout=WAIT_S * 1000)
    assert workbench.view is good
    shot(page, "unreachable")
    workbench.reset_waypoints(client)
    assert workbench.wait_idle(WAIT_S) and workbench.fault is None


def test_export_downloads_a_valid_trajectory(app, page):
    _, workbench = app
    close_notices(page)
    with page.expect_download(timeout=WAIT_S * 1000) as info:
        page.get_by_role("button", name="Download trajectory (JSON)").click()
    download = info.value
    assert download.suggested_filename == "trajectory.json"
    doc = json.loads(Path(download.path()).read_text())
    assert doc["format"] == FORMAT
    assert doc["duration_s"] == pytest.approx(workbench.view.duration)
    assert doc["metrics"]["verified"] is True
    t, q = np.array(doc["t"]), np.array(doc["q"])
    assert q.shape == (len(t), 4) and np.all(np.diff(t) > 0)  # the machine's joints: swing, boom, arm, bucket
    assert doc["request"]["waypoints"] == [list(w) for w in workbench.view.outcome.request.waypoints]
    shot(page, "export")


def test_eta_slider_from_1_to_a_quarter_lengthens_the_duration(app, page):
    """η₁ visibly trades time for energy: 1 → 0.25 makes the displayed plan > 20 % longer (at the
    lift's 70 kg: earlier tests of this module move the payload)."""
    _, workbench = app
    workbench.set_option("payload_kg", 70.0)
    assert workbench.wait_idle(WAIT_S)
    close_notices(page)
    slider = page.locator('[role="slider"][aria-valuemax="1"]').first
    slider.focus()
    page.keyboard.press("End")  # η₁ = 1: the time optimum
    wait_for(lambda: workbench.state.request.eta == 1.0, what="η₁ = 1 to arrive")
    assert workbench.wait_idle(WAIT_S)
    wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006), what="the η₁ = 1 plan")
    fastest = duration_text(page)
    for _ in range(15):  # steps of 0.05: 1 → 0.25
        page.keyboard.press("ArrowLeft")
    wait_for(lambda: abs(workbench.state.request.eta - 0.25) < 1e-9, what="η₁ = 0.25 to arrive")
    assert workbench.wait_idle(WAIT_S)
    wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006), what="the η₁ = 0.25 plan")
    slower = duration_text(page)
    assert slower > 1.2 * fastest, (fastest, slower)
    page.evaluate("document.activeElement && document.activeElement.blur()")
    shot(page, "eta")


CYLINDERS_JS = """(names) => {
    const refs = window.__viserMutable.nodeRefFromName, tree = window.__viserSceneTree.getState();
    return names.map((name) => {
        const frame = refs[`/cylinders/${name}`], rod = refs[`/cylinders/${name}/rod`];
        const barrel = tree[`/cylinders/${name}/barrel`];
        if (!frame || !rod || !barrel) return null;
        const at = (o) => o.getWorldPosition(o.position.clone()).toArray();
        return {base: at(frame), rod: at(rod), rod_height: tree[`/cylinders/${name}/rod`].message.props.height,
                color: barrel.message.props.color};
    });
}"""


def test_the_cylinders_are_drawn_and_move_with_playback(app, page):
    """At two moments of the plan, each cylinder the browser draws is as long as the cylinder model says
    for the arm's pose then (pin to pin, to 2 mm), and its barrel has the colour of its pressure."""
    from _core import robot

    from workbench.outputs.cylinder_look import pressure_color

    _, workbench = app
    assert workbench.wait_idle(WAIT_S)
    hydraulics = robot().hydraulics
    names = [c.name for c in hydraulics.cylinders]
    lengths = []
    for share in (0.15, 0.85):
        view = workbench.view
        t = share * view.duration
        workbench.seek(t)
        k = view.index_at(t)
        expected = hydraulics.lengths(view.q[k][None, 1:])[0]  # the arm's joints (after the swing)
        colors = [list(pressure_color(f)) for f in view.pressure_fraction[k, 1:]]  # the cylinders (after the motor)

        def drawn():
            got = page.evaluate(CYLINDERS_JS, names)
            if any(g is None for g in got):
                return None
            length = [np.linalg.norm(np.subtract(g["rod"], g["base"])) + 0.5 * g["rod_height"] for g in got]
            return length, [g["color"] for g in got]

        wait_for(lambda: (d := drawn()) is not None and np.allclose(d[0], expected, atol=2e-3) and d[1] == colors,
                 what=f"the cylinders at t = {t:.2f} s")
        lengths.append(drawn()[0])
    moved = np.abs(np.subtract(lengths[1], lengths[0]))
    assert moved.max() > 0.02, moved  # the lift extends or retracts a cylinder by centimetres
    shot(page, "cylinders")


# The tests with a second tab come last: its client gets every update from here on.


@pytest.fixture(scope="module")
def other(app, page):
    """A second tab of the same workbench, its 3D view hidden once it has connected, and the first tab's
    too: these last tests read both tabs' controls and readout, and SwiftShader drawing a scene takes a
    core from the other tab and the server (on a loaded machine the first tab's main thread was seen busy
    for over 5 s at a time, and a slider's focus in it timed out). (Hidden from the start, a page never
    connects.)"""
    server, _ = app
    tab = page.context.new_page()
    tab.goto(page.url)
    wait_for(lambda: len(server.get_clients()) >= 2, what="the second tab")
    tab.get_by_text(DURATION).first.wait_for(timeout=WAIT_S * 1000)
    tab.evaluate(HIDE_3D_JS)
    page.evaluate(HIDE_3D_JS)
    yield tab
    tab.close()


def test_a_second_tab_sees_and_edits_the_same_state(app, page, other):
    server, workbench = app
    assert duration_text(other) == pytest.approx(duration_text(page), abs=1e-9)
    slider = '[role="slider"][aria-valuemax="300"]'
    assert other.locator(slider).first.get_attribute("aria-valuenow") == page.locator(slider).first.get_attribute(
        "aria-valuenow"
    )
    before = duration_text(page)
    other.locator(slider).first.focus()
    other.keyboard.press("Home")  # 0 kg, from the second tab
    wait_for(lambda: workbench.state.request.payload_kg == 0.0, what="the edit from the second tab")
    assert workbench.wait_idle(WAIT_S)
    wait_for(lambda: duration_text(page) != before, what="the first tab to follow")
    wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006),
             what="the first tab to show the (settled) plan")
    wait_for(
        lambda: page.locator(slider).first.get_attribute("aria-valuenow") == "0", what="the first tab's slider"
    )
    close_notices(other)
    other.screenshot(path=str(ARTIFACTS / "browser_second_tab.png"))


def test_two_tabs_moving_the_payload_at_once_both_show_the_planned_value(app, page, other):
    """End in one tab and Home in the other, pressed together (8 trials): both sliders end at the planned payload."""
    server, workbench = app
    slider = '[role="slider"][aria-valuemax="300"]'
    close_notices(other)
    close_notices(page)

    def shown(tab) -> float:
        return float(tab.locator(slider).first.get_attribute("aria-valuenow"))

    for trial in range(8):
        first, second = (page, other) if trial % 2 == 0 else (other, page)
        first.locator(slider).first.focus()
        second.locator(slider).first.focus()
        first.keyboard.press("End")  # 300 kg ...
        second.keyboard.press("Home")  # ... and 0 kg, before either tab hears of the other
        wait_for(
            lambda: shown(page) == shown(other) == workbench.state.request.payload_kg,
            what=f"both tabs to show the planned payload (trial {trial})",
        )
        assert workbench.state.request.payload_kg in (0.0, 300.0)
        assert workbench.wait_idle(WAIT_S)
        assert workbench.view.outcome.request.payload_kg == workbench.state.request.payload_kg
    other.screenshot(path=str(ARTIFACTS / "browser_two_tabs.png"))
