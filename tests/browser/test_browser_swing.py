"""The workbench in 3D, driven in a real headless browser (Debian chromium through Playwright).

The loaded leg of ``truck-loading-no-dig`` (dig in the trench in front, lift while swinging 90° to the
truck beside the machine) as one motion: the truck and the ground are drawn, a waypoint dragged
sideways (its gizmo's y arrow) changes the swing's trace in the plots, and a waypoint moved into
the truck's side is refused with the clearance message while the last good plan stays on screen.

One server and one page for the module; the tests run in order and save screenshots to ``artifacts/``.
Run only these: ``pytest -m browser``.
"""

from __future__ import annotations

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
    served,
    skip_without_browser,
    wait_for,
    workbench_page,
)

from workbench.app.snapshot import CLOSE_NOTICES_JS
from workbench.app.view import task_to_world
from workbench.task.scenario import load_scenario

pytestmark = pytest.mark.browser
skip_without_browser()

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "artifacts"
GIZMO_SCALE = 0.32
"""The waypoint gizmos' scale (workbench/app/scene.py): their arrows are about this long (m)."""
SIDEWAYS = 2
"""The waypoint dragged sideways: the third, (1.1, 0.9, 0.9) m, halfway round to the truck."""


@pytest.fixture(scope="module")
def app():
    cycle = load_scenario("truck-loading-no-dig")
    request = cycle.updated(waypoints=cycle.waypoints[:4], dump_waypoint=None, grid=100)  # the loaded leg alone
    with served(request) as (server, workbench):
        assert workbench.fault is None, workbench.fault
        # A still scene: while it plays, the page redraws every frame (SwiftShader then takes more than a core).
        workbench.seek(0.4 * workbench.view.duration)
        yield server, workbench


@pytest.fixture(scope="module")
def page(app):
    server, _ = app
    ARTIFACTS.mkdir(exist_ok=True)
    with workbench_page(server.get_port()) as page:
        page.get_by_text(DURATION).first.wait_for(timeout=WAIT_S * 1000)
        page.get_by_text("Connecting").wait_for(state="hidden", timeout=WAIT_S * 1000)
        # Close every notification as it appears (the "software WebGL" one slows SwiftShader to ~1 frame/s)
        # until the clearance test, which reads its own.
        page.evaluate(CLOSE_NOTICES_JS)
        yield page


def shot(page, name: str) -> None:
    page.screenshot(path=str(ARTIFACTS / f"browser_swing_{name}.png"))


NODES_JS = """(names) => {  // position: in the parent node's frame (base_link's for these)
    const refs = window.__viserMutable.nodeRefFromName, tree = window.__viserSceneTree.getState();
    return names.map((name) => {
        const obj = refs[name], node = tree[name];
        if (!obj || !node) return null;
        let shown = true;
        for (let o = obj; o; o = o.parent) shown = shown && o.visible;
        return {position: obj.position.toArray(), shown, props: node.message.props};
    });
}"""

SWING_TRACE_JS = """() => {
    const charts = Object.values((window.__viserTestpoints || {}).uplots || {}).map(({chart}) => chart);
    const chart = charts.find((c) => c.root.querySelector('.u-title')?.textContent === 'Joint velocity (rad/s)');
    return chart ? [Array.from(chart.data[0]), Array.from(chart.data[1])] : null;
}"""
"""Time and the swing's velocity (the first joint trace) as the page's velocity plot holds them."""


def swing_trace(page) -> tuple[np.ndarray, np.ndarray] | None:
    got = page.evaluate(SWING_TRACE_JS)
    return None if got is None else (np.array(got[0], float), np.array(got[1], float))


def test_the_truck_and_the_ground_are_drawn(app, page):
    """Every box of the work site (the truck's bed, sides, walls and cab, the dig area) and the ground grid are
    in the page's 3D scene, shown, where the scenario puts them and of their size."""
    server, workbench = app
    client_of(server)
    close_notices(page)
    scene = workbench.state.request.scene
    boxes = [b for b in scene.boxes() if b.drawn]
    names = ["/ground", "/worksite/dig_area", *(f"/worksite/{b.group}_{k}" for k, b in enumerate(boxes))]

    def drawn():
        got = page.evaluate(NODES_JS, names)
        return got if all(g is not None for g in got) else None

    wait_for(lambda: drawn() is not None, what="the work site in the page")
    ground, dig, *trucks = drawn()
    assert ground["shown"] and ground["props"]["plane"] == "xy" and ground["props"]["width"] > 10.0
    assert dig["shown"] and dig["position"][:2] == pytest.approx([1.25, 0.0], abs=1e-6)
    assert len(trucks) == len(boxes) >= 5 and {b.group for b in boxes} == {"truck"}
    for node, box in zip(trucks, boxes):
        assert node["shown"] and node["position"] == pytest.approx(box.center, abs=1e-5)
        assert node["props"]["dimensions"] == pytest.approx(box.size, abs=1e-6)
    shot(page, "worksite")


def test_dragging_a_waypoint_sideways_changes_the_swing_trace(app, page):
    """A mouse drag on the gizmo's y arrow moves the waypoint in y only; the page's swing velocity trace is then
    the new plan's (and still integrates to the 90° swing from the trench to the truck)."""
    server, workbench = app
    client = client_of(server)
    close_notices(page)
    wait_for(lambda: swing_trace(page) is not None and len(swing_trace(page)[0]) > 100, what="the swing trace")
    before = swing_trace(page)
    start = np.array(workbench.state.request.waypoints[SIDEWAYS])
    box = scene_box(page)
    centre = task_to_world(start)[0]
    grip = np.array(project(client, centre + np.array([0.0, 0.6 * GIZMO_SCALE, 0.0]), box))  # on the y arrow
    ahead = np.array(project(client, centre + np.array([0.0, 1.0 * GIZMO_SCALE, 0.0]), box))
    step = (ahead - grip) * (0.25 / (0.4 * GIZMO_SCALE)) / 10  # 10 steps of the pixels for 2.5 cm along +y
    published = workbench.published
    page.mouse.move(*grip)
    page.mouse.down()
    for i in range(1, 11):
        page.mouse.move(*(grip + i * step))
        time.sleep(0.04)
    page.mouse.up()
    wait_for(lambda: workbench.state.request.waypoints[SIDEWAYS][1] > start[1] + 0.05, what="the waypoint to move in y")
    assert workbench.wait_idle(WAIT_S)
    moved = np.array(workbench.state.request.waypoints[SIDEWAYS])
    assert moved[[0, 2, 3]] == pytest.approx(start[[0, 2, 3]], abs=1e-6)  # x, z and pitch untouched
    assert workbench.published > published and workbench.fault is None and not workbench.view.preview
    assert workbench.view.outcome.request.waypoints[SIDEWAYS] == pytest.approx(tuple(moved))

    def shows_the_servers_plan() -> bool:
        # The server's trace as it is now: a settled plan may still replace the one shown at release.
        got, now = swing_trace(page), np.array(workbench.plots.handles["velocity"].data[1], float)
        return (got is not None and len(got[1]) == len(now) and np.allclose(got[1], now, atol=1e-6)
                and workbench.wait_idle(0.0))

    wait_for(shows_the_servers_plan, what="the page's swing trace to be the new plan's")
    view = workbench.view
    assert view.outcome.request.waypoints[SIDEWAYS] == pytest.approx(tuple(moved))
    t, omega = swing_trace(page)
    n = min(len(omega), len(before[1]))
    assert np.abs(omega[:n] - before[1][:n]).max() > 0.01 or len(omega) != len(before[1])  # the trace changed
    swing = np.trapezoid(omega, t)  # ∫ω dt: the swing from the first waypoint to the last
    assert swing == pytest.approx(view.q[-1, 0] - view.q[0, 0], rel=0.03) and np.degrees(swing) > 80.0
    wait_for(lambda: duration_text(page) == pytest.approx(view.duration, abs=0.006), what="the readout")
    shot(page, "drag_sideways")


def test_a_waypoint_in_the_trucks_side_shows_the_clearance_message_and_keeps_the_plan(app, page):
    """The last waypoint released inside the truck's near side: the tab is told the segment and the obstacle,
    the refused segment is drawn in red, and the plan on screen (and its duration readout) stay."""
    server, workbench = app
    client = client_of(server)
    page.evaluate("() => window.__snapshotObserver && window.__snapshotObserver.disconnect()")
    close_notices(page)
    assert workbench.wait_idle(WAIT_S)
    good = workbench.view
    wait_for(lambda: duration_text(page) == pytest.approx(good.duration, abs=0.006), what="the readout")
    shown = duration_text(page)
    last = len(workbench.state.request.waypoints) - 1
    workbench.drag_waypoint(last, np.array([0.0, 1.87, 0.75]), "start", client)  # what a gizmo drag sends
    workbench.drag_waypoint(last, np.array([0.0, 1.87, 0.75]), "end", client)  # released in the wall
    assert workbench.wait_idle(WAIT_S)
    fault = workbench.fault
    assert fault is not None and "truck's left side" in fault.message and workbench.view is good
    note = page.locator(".mantine-Notification-root", has_text="No plan: unreachable")  # the tab's notification
    note.filter(has_text="the bucket passes into the truck's left side").first.wait_for(timeout=WAIT_S * 1000)
    assert "last good plan stays on screen" in note.first.inner_text()
    page.get_by_text("⚠ No plan: unreachable").first.wait_for(timeout=WAIT_S * 1000)  # and the status line
    red = page.evaluate(NODES_JS, ["/fault_segment", "/planned_path"])
    wait_for(lambda: (got := page.evaluate(NODES_JS, ["/fault_segment"])[0]) is not None and got["shown"],
             what="the red segment")
    assert red[1] is not None and red[1]["shown"]  # the good plan's curve is still drawn
    assert duration_text(page) == shown  # the last good plan's readout, unchanged
    assert np.array(page.evaluate(SWING_TRACE_JS)[1]) == pytest.approx(
        np.array(workbench.plots.handles["velocity"].data[1], float), abs=1e-6)  # and its plots
    shot(page, "clearance")
