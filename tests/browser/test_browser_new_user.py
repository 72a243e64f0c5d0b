"""Typing into the workbench's number boxes in a real headless browser, key by key as a user does.

A value is the user's once they have finished typing it (a pause of their key presses): the half-typed
prefixes on the way (``0`` of ``0.25``, ``2`` of ``250``) are never planned nor refused, and a
finished value that is refused puts the last accepted value back in the box while the plan on
screen stays the last accepted one.

One server and one page for the module; the tests run in order. Every plan the workbench asks for
goes through a recorder, so a test can list the requests planned while it typed.
Run only these: ``pytest -m browser``.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from _app import (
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

from workbench.model.robot import load_robot, machine_of
from workbench.planner.pipeline import WarmPlanner
from workbench.task.scenario import load_scenario

pytestmark = pytest.mark.browser
skip_without_browser()

KEY_DELAY_MS = 80
"""Between two key presses (ms): a quick typist."""
TYPING_PAUSE_S = 3.0
"""The workbench's pause that finishes a typed value, in these tests (s)."""


class Recorder:
    """The workbench's planner, recording every request it is asked to plan."""

    def __init__(self) -> None:
        self.planner = WarmPlanner(machine_of(load_robot()))
        self.requests: list = []
        self._lock = threading.Lock()

    def __call__(self, request, backend):
        with self._lock:
            self.requests.append(request)
        return self.planner(request, backend)

    def since(self, count: int) -> list:
        with self._lock:
            return self.requests[count:]


@pytest.fixture(scope="module")
def app():
    # The lift as it comes (gravity included): η₁ = 0 is ill-posed (refused), and 250 kg is more than the arm holds.
    # Grid 500: a drag's previews are coarser (grid 200).
    request = load_scenario("lift").updated(grid=500)
    recorder = Recorder()
    # A longer pause than a user's: on two shared cores the page was seen holding key presses for over 0.6 s.
    with served(request, plan_fn=recorder, typing_pause_s=TYPING_PAUSE_S) as (server, workbench):
        yield server, workbench, recorder


@pytest.fixture(scope="module")
def page(app):
    server, workbench, _ = app
    with workbench_page(server.get_port(), accept_downloads=True) as page:
        client_of(server)
        page.get_by_text("Connecting").wait_for(state="hidden", timeout=WAIT_S * 1000)
        workbench.seek(0.0)  # a still scene: SwiftShader redrawing a moving one takes a core
        close_notices(page)
        yield page


THREE_D_JS = """(shown) => {
  for (const c of document.querySelectorAll("canvas")) if (!c.closest(".uplot")) c.parentElement.style.display = shown ? "" : "none";
}"""


def three_d(page, shown: bool) -> None:
    """Show or hide the 3D view. Hidden, viser draws no frames: on two shared cores software WebGL can hold the
    page's main thread for seconds, longer than the pause that finishes a typed value."""
    page.evaluate(THREE_D_JS, shown)


def box(page, handle):
    """The text box of a number field, or the box beside a slider's track (Mantine: the slider's root has the id)."""
    own = page.locator(f'[id="{handle._impl.uuid}"]')
    if handle._impl.uuid and own.evaluate("(e) => e.tagName") == "INPUT":
        return own
    return own.locator("xpath=following-sibling::*//input")


def type_into(page, handle, text: str) -> None:
    """Click the box, select what it holds and type ``text`` key by key (the 3D view hidden while typing)."""
    three_d(page, False)
    field = box(page, handle)
    field.click()
    page.keyboard.press("Control+A")
    page.keyboard.type(text, delay=KEY_DELAY_MS)


def settled(workbench, check, what: str) -> None:
    """Wait until ``check()`` holds and nothing is being planned (failing with what the workbench holds)."""
    try:
        wait_for(lambda: check() and workbench.wait_idle(0.0), what=what)
    except AssertionError:
        r, view = workbench.state.request, workbench.view
        raise AssertionError(f"{what}: request payload {r.payload_kg} kg, η₁ {r.eta}, fault {workbench.fault}, "
                             f"refusals {workbench.refusals}, plan on screen {view.outcome.request.payload_kg} kg, "
                             f"preview {view.preview}") from None
    assert workbench.wait_idle(WAIT_S)


def boom_velocity(request) -> float | None:
    """The request's own velocity limit of the boom (rad/s), None if it keeps the robot's."""
    return request.limits.get("velocity", {}).get("boom_joint")


def notices(page, title: str) -> int:
    return page.locator(".mantine-Notification-root", has_text=title).count()


def test_typing_eta_plans_only_the_finished_value(app, page):
    """``0.25`` typed into η₁'s box: ``0`` (ill-posed with the default energy measure) is neither refused nor planned."""
    _, workbench, recorder = app
    planned, refusals = len(recorder.requests), workbench.refusals
    type_into(page, workbench.panels.eta, "0.25")
    settled(workbench, lambda: workbench.state.request.eta == 0.25, "η₁ = 0.25 to be planned")
    assert workbench.refusals == refusals and notices(page, "Value refused") == 0
    assert {r.eta for r in recorder.since(planned)} == {0.25}
    assert workbench.view.outcome.request.eta == 0.25 and workbench.fault is None
    assert box(page, workbench.panels.eta).input_value() == "0.25"


def test_a_payload_the_arm_cannot_hold_keeps_the_last_accepted_plan(app, page):
    """At 150 kg, ``250`` typed (the arm holds about 240 kg on this path): no 2 or 25 kg plan on the way;
    250 kg is refused, naming it, and the 150 kg plan stays on screen (and in the box, if the box refused it)."""
    _, workbench, recorder = app
    planned = len(recorder.requests)
    type_into(page, workbench.panels.payload, "150")
    try:
        settled(workbench, lambda: workbench.state.request.payload_kg == 150.0, "150 kg to be planned")
    except AssertionError as exc:
        texts = page.locator(".mantine-Notification-root").all_inner_texts()
        raise AssertionError(f"{exc}; notices {texts}; box {box(page, workbench.panels.payload).input_value()!r}, "
                             f"slider top {workbench.panels.payload.max}") from None
    assert {r.payload_kg for r in recorder.since(planned)} == {150.0}
    good, planned, refusals, published = workbench.view, len(recorder.requests), workbench.refusals, workbench.published
    type_into(page, workbench.panels.payload, "250")
    wait_for(lambda: workbench.refusals > refusals or workbench.published > published, what="250 kg to be refused")
    assert workbench.wait_idle(WAIT_S)
    page.locator(".mantine-Notification-root", has_text="250").first.wait_for(timeout=WAIT_S * 1000)
    later = [(r.payload_kg, r.eta, r.grid) for r in recorder.since(planned)]
    assert all(kg == 250.0 for kg, _, _ in later), later  # nothing of a prefix
    assert workbench.view is good and workbench.view.outcome.request.payload_kg == 150.0
    if workbench.refusals > refusals:  # refused as a value: the box shows the accepted one again
        assert workbench.refusals == refusals + 1 and workbench.state.request.payload_kg == 150.0
        wait_for(lambda: box(page, workbench.panels.payload).input_value() == "150", what="150 back in the box")
    else:  # planned and found too heavy: the plan on screen says so
        assert workbench.fault is not None and "too heavy" in workbench.fault.message
    close_notices(page)
    type_into(page, workbench.panels.payload, "70")
    settled(workbench, lambda: workbench.view.outcome.request.payload_kg == 70.0, "70 kg to be planned")


def _open_velocity_limits(page, handle) -> None:
    """Unfold "Joint limits" and its "Velocity (rad/s)" folder (both start folded)."""
    for folder in ("Joint limits", "Velocity (rad/s)"):
        if not box(page, handle).is_visible():
            page.get_by_text(folder, exact=True).click()
    box(page, handle).wait_for(state="visible", timeout=WAIT_S * 1000)


def test_typing_a_velocity_limit_plans_the_finished_value_and_a_refused_one_is_put_back(app, page):
    _, workbench, recorder = app
    handle = workbench.panels.limits["velocity"]["boom_joint"]
    _open_velocity_limits(page, handle)
    planned, refusals = len(recorder.requests), workbench.refusals
    type_into(page, handle, "0.05")
    settled(workbench, lambda: boom_velocity(workbench.state.request) == 0.05,
            "the boom's velocity limit 0.05 to be planned")
    assert workbench.refusals == refusals and notices(page, "Value refused") == 0
    assert {boom_velocity(r) for r in recorder.since(planned)} == {0.05}
    good, planned = workbench.view, len(recorder.requests)
    type_into(page, handle, "1000000000")
    wait_for(lambda: workbench.refusals > refusals, what="1e9 rad/s to be refused")
    assert workbench.wait_idle(WAIT_S) and workbench.refusals == refusals + 1
    page.locator(".mantine-Notification-root", has_text="boom").first.wait_for(timeout=WAIT_S * 1000)
    assert recorder.since(planned) == [] and workbench.view is good
    assert boom_velocity(workbench.state.request) == 0.05
    wait_for(lambda: box(page, handle).input_value() == "0.05", what="0.05 back in the box")
    close_notices(page)


def test_typing_a_waypoint_coordinate_plans_the_finished_value(app, page):
    _, workbench, recorder = app
    x0 = workbench.state.request.waypoints[0][0]
    target = round(x0 + 0.15, 2)
    planned, refusals = len(recorder.requests), workbench.refusals
    type_into(page, workbench.panels.wp_x, f"{target:.2f}")
    settled(workbench, lambda: workbench.state.request.waypoints[0][0] == target, "the typed x to be planned")
    assert workbench.refusals == refusals
    assert {r.waypoints[0][0] for r in recorder.since(planned)} == {target}
    assert workbench.view.outcome.request.waypoints[0][0] == target


AXES_JS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(({chart}) => {
    const axis = chart.axes[1], ctx = document.createElement('canvas').getContext('2d');
    ctx.font = Array.isArray(axis.font) ? axis.font[0] : axis.font;
    const labels = (axis._values || []).filter((v) => v != null).map(String);
    return {title: chart.root.querySelector('.u-title')?.textContent, labels, size: axis._size,
            widest: Math.max(0, ...labels.map((v) => ctx.measureText(v).width)),
            ticks: axis.ticks.show ? axis.ticks.size : 0, gap: axis.gap};
})"""


def test_every_plot_has_room_for_its_tick_labels_minus_signs_included(app, page):
    """uPlot draws the axes on the canvas: its formatted ticks (``_values``), measured in the axis's font, fit the
    width it gave the axis (``_size``), and the torque axis shows its negative ticks with their minus sign."""
    _, workbench, _ = app
    seen: list = []

    def drawn() -> bool:
        seen[:] = page.evaluate(AXES_JS)
        return len(seen) >= 4 and all(len(a["labels"]) >= 3 for a in seen if a["title"] and "Joint" in a["title"])

    wait_for(drawn, what="the plots' axes")
    for axis in seen:
        if not axis["labels"]:
            continue  # a plot on a hidden tab is laid out when shown
        assert axis["widest"] + axis["ticks"] + axis["gap"] <= axis["size"], axis
    (torque,) = [a for a in seen if a["title"] and "torque" in a["title"]]
    negative = [v for v in torque["labels"] if v[0] in "-−"]
    assert negative, torque  # the plan's torques go both ways
    assert max(abs(float(v.replace("−", "-").replace(",", ""))) for v in negative) >= 1000, torque


LABELS_JS = """() => Object.entries(window.__viserSceneTree.getState())
    .filter(([name, node]) => name.startsWith('/waypoints/') && name.endsWith('/label'))
    .map(([name, node]) => node.message.props.text)"""


def test_a_payload_fault_marks_no_waypoint_when_a_waypoint_is_edited_next(app, page, tmp_path):
    """A scenario with 300 kg loaded (too heavy for the arm), then waypoint 1's x typed: the plan still fails for
    the payload, and the page marks no waypoint with ⚠ (the message blames the payload)."""
    import json

    _, workbench, _ = app
    heavy = workbench.state.request.to_dict()
    heavy["payload_kg"] = 300.0
    file = tmp_path / "heavy.json"
    file.write_text(json.dumps(heavy))
    published = workbench.published
    page.locator('input[type="file"]').first.set_input_files(str(file))
    settled(workbench, lambda: workbench.published > published and workbench.fault is not None, "300 kg to fail")
    assert "too heavy" in workbench.fault.message
    x0 = workbench.state.request.waypoints[0][0]
    published = workbench.published
    type_into(page, workbench.panels.wp_x, f"{x0 - 0.05:.2f}")
    settled(workbench, lambda: workbench.published > published, "the moved waypoint to be planned")
    assert workbench.fault is not None and "too heavy" in workbench.fault.message
    assert workbench.fault.waypoints == frozenset()
    wait_for(lambda: len(page.evaluate(LABELS_JS)) == len(workbench.state.request.waypoints), what="the labels")
    assert not any("⚠" in text for text in page.evaluate(LABELS_JS)), page.evaluate(LABELS_JS)
    close_notices(page)
    type_into(page, workbench.panels.payload, "70")
    settled(workbench, lambda: workbench.fault is None and workbench.view.outcome.request.payload_kg == 70.0,
            "70 kg to be planned")
    page.get_by_role("button", name="Reset to scenario").click()
    settled(workbench, lambda: workbench.state.request.waypoints[0][0] == x0, "the scenario's waypoints back")


def test_the_sliders_offer_what_can_be_planned(app, page):
    """η₁ starts at 0.05 (0 is refused under the default measure); the payload slider's hint names the heaviest
    payload the arm holds on this path (whole kg): that payload plans, 1 kg more is too heavy."""
    from workbench.model.dynamics import holdable_payload_kg
    from workbench.planner.pipeline import plan

    _, workbench, _ = app
    assert workbench.wait_idle(WAIT_S)
    eta = page.locator(f'[id="{workbench.panels.eta._impl.uuid}"] [role="slider"]')
    assert float(eta.get_attribute("aria-valuemin")) == 0.05
    out = workbench.full_view.outcome
    top = int(holdable_payload_kg(out.robot, out.samples.q, out.limits.effort))
    assert 150 < top < 300
    wait_for(lambda: f"holds up to {top} kg" in (workbench.panels.payload.hint or ""), what="the payload's hint")
    request = out.request
    assert plan(request.updated(payload_kg=float(top)), workbench.robot).ok
    assert "too heavy" in plan(request.updated(payload_kg=float(top + 1)), workbench.robot).message


GIZMO_SCALE = 0.32
"""The waypoint gizmos' scale (workbench/app/scene.py): their arrows are about this long (m)."""


def test_a_drag_out_of_reach_leaves_the_last_full_plan_on_screen(app, page):
    """Waypoint 3's z arrow dragged up a little (held until a coarse preview shows), then far out of reach and
    released: the refused drag leaves the last good full-grid plan on screen, not the drag's coarse preview."""
    server, workbench, _ = app
    client = client_of(server)
    three_d(page, True)
    close_notices(page)
    k = 2
    box_ = scene_box(page)
    centre = np.array(workbench.scene.waypoint_positions()[k])
    grab = project(client, centre + np.array([0.0, 0.0, 0.6 * GIZMO_SCALE]), box_)
    near = project(client, centre + np.array([0.0, 0.0, 0.6 * GIZMO_SCALE + 0.05]), box_)
    far = project(client, centre + np.array([0.0, 0.0, 0.6 * GIZMO_SCALE + 3.0]), box_)
    assert workbench.wait_idle(WAIT_S) and not workbench.view.preview
    page.mouse.move(*grab)
    page.mouse.down()
    page.mouse.move(*near, steps=5)
    wait_for(lambda: workbench.view.preview, what="a coarse preview while dragging")
    page.mouse.move(*far, steps=20)
    page.mouse.up()
    wait_for(lambda: not workbench.drag.active and workbench.fault is not None, what="the drag to be refused")
    assert workbench.wait_idle(WAIT_S)
    assert workbench.fault is not None
    assert not workbench.view.preview and workbench.view.outcome.request.grid == 500
    wait_for(lambda: page.get_by_text("(preview)").count() == 0, what="the preview to leave the readout")
    wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006), what="the readout")
    close_notices(page)
    page.get_by_role("button", name="Reset to scenario").click()
    settled(workbench, lambda: workbench.fault is None, "the scenario's waypoints to be planned")


def test_a_refused_limit_is_worded_as_the_scenario_files_with_its_range(app, page):
    """0 and 1e9 rad/s typed into the boom's velocity limit: each refusal reads as the scenario file's for that value
    (one table of ranges, 0.01 to 100 rad/s), and the accepted value comes back into the box."""
    import json

    from workbench.app.state import scenario_from_json
    from workbench.task.request import RequestError

    _, workbench, _ = app
    handle = workbench.panels.limits["velocity"]["boom_joint"]
    _open_velocity_limits(page, handle)
    close_notices(page)
    shown = box(page, handle).input_value()
    for typed in ("0", "1000000000"):
        scenario = workbench.state.request.to_dict()
        scenario["limits"] = {"velocity": {"boom_joint": float(typed)}}
        with pytest.raises(RequestError) as file_error:
            scenario_from_json(json.dumps(scenario).encode(), where="scenario.json")
        expected = str(file_error.value).removeprefix("scenario.json: ")
        assert "from 0.01 to 100 rad/s" in expected
        refusals = workbench.refusals
        type_into(page, handle, typed)
        wait_for(lambda: workbench.refusals > refusals, what=f"{typed} rad/s to be refused")
        note = page.locator(".mantine-Notification-root", has_text="limits.velocity.boom_joint").first
        note.wait_for(timeout=WAIT_S * 1000)
        assert expected in note.inner_text()
        wait_for(lambda: box(page, handle).input_value() == shown, what="the accepted limit back in the box")
        close_notices(page)


def test_a_scenario_saved_after_a_drag_holds_what_the_user_sees(app, page):
    """Waypoint 3 dragged up its z arrow with the mouse, then "Save scenario": the file's coordinates are to 0.1 mm
    and its pitches to 1e-4 rad (under 0.01°), the dragged waypoint's y is 0 (it was 1.97e-31), and the file loads
    back to the waypoints planned (to 0.05 mm)."""
    import json
    from pathlib import Path

    from workbench.app.state import scenario_from_json

    server, workbench, _ = app
    client = client_of(server)
    three_d(page, True)
    close_notices(page)
    k = 2
    before = workbench.state.request.waypoints[k]
    box_ = scene_box(page)
    centre = np.array(workbench.scene.waypoint_positions()[k])
    grab = project(client, centre + np.array([0.0, 0.0, 0.6 * GIZMO_SCALE]), box_)
    up = project(client, centre + np.array([0.0, 0.0, 0.6 * GIZMO_SCALE + 0.08]), box_)
    page.mouse.move(*grab)
    page.mouse.down()
    page.mouse.move(*up, steps=10)
    page.mouse.up()
    settled(workbench, lambda: not workbench.drag.active and workbench.state.request.waypoints[k][2] > before[2] + 0.02,
            "the drag to be planned")
    assert workbench.fault is None
    with page.expect_download(timeout=WAIT_S * 1000) as info:
        page.get_by_role("button", name="Save scenario").click()
    text = Path(info.value.path()).read_text()
    waypoints = json.loads(text)["waypoints"]
    for w in waypoints:
        assert all(round(v, 4) == v for v in w), w
    assert waypoints[k][1] == 0.0
    loaded = scenario_from_json(text, where="scenario.json")
    assert np.allclose(np.array(loaded.waypoints), np.array(workbench.state.request.waypoints), atol=5e-5)
    page.get_by_role("button", name="Reset to scenario").click()
    settled(workbench, lambda: workbench.state.request.waypoints[k] == before, "the scenario's waypoints back")


LABELS_OF_PLOTS_JS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(({chart}) => ({
    title: chart.root.querySelector('.u-title')?.textContent, x: chart.axes[0].label}))"""


def test_the_plots_say_what_their_axes_and_lines_are(app, page):
    """Every plot's time axis is titled "t (s)"; "dashed: reference" is in the legend only while a reference is
    kept; the Hydraulics legend names the actuator of each colour."""
    _, workbench, _ = app
    three_d(page, False)
    close_notices(page)
    wait_for(lambda: len(page.evaluate(LABELS_OF_PLOTS_JS)) >= 4, what="the plots")
    for chart in page.evaluate(LABELS_OF_PLOTS_JS):
        assert chart["x"] == "t (s)", chart
    legend = page.get_by_text("grey line: playback time")
    assert "dashed: reference" not in legend.first.inner_text()
    page.get_by_role("button", name="Keep as reference").click()
    wait_for(lambda: "dashed: reference" in legend.first.inner_text(), what="the reference in the legend")
    page.get_by_role("button", name="Clear reference").click()
    wait_for(lambda: "dashed: reference" not in legend.first.inner_text(), what="the reference out of the legend")
    page.get_by_role("tab", name="Hydraulics").click()
    hydraulics = page.get_by_text("pressure (% of relief)").first
    hydraulics.wait_for(timeout=WAIT_S * 1000)
    text = hydraulics.inner_text()
    assert all(name in text for name in ("swing motor", "boom cylinder", "arm cylinder", "bucket cylinder")), text
    page.get_by_role("tab", name="Plan").click()


IN_PANEL_JS = """(e) => {
    let p = e.parentElement;
    while (p && !(p.scrollHeight > p.clientHeight && getComputedStyle(p).overflowY !== 'visible')) p = p.parentElement;
    return e.getBoundingClientRect().top - (p ? p.getBoundingClientRect().top - p.scrollTop : 0);
}"""
"""An element's top within its scrolling panel (px): where it sits in the panel's content, however it is scrolled."""


def test_a_fault_does_not_move_the_controls(app, page):
    """Waypoint 1 typed out of reach: the status line says so and the controls below it stay where they were
    (the message is in the notification)."""
    _, workbench, _ = app
    three_d(page, False)
    close_notices(page)
    payload = box(page, workbench.panels.payload)
    before = payload.evaluate(IN_PANEL_JS)
    x0 = workbench.state.request.waypoints[0][0]
    type_into(page, workbench.panels.wp_x, "3.6")
    settled(workbench, lambda: workbench.fault is not None, "the unreachable waypoint to be refused")
    page.get_by_text(workbench.fault.title).first.wait_for(timeout=WAIT_S * 1000)
    assert payload.evaluate(IN_PANEL_JS) == pytest.approx(before, abs=0.5)
    close_notices(page)
    page.get_by_role("button", name="Reset to scenario").click()
    settled(workbench, lambda: workbench.fault is None and workbench.state.request.waypoints[0][0] == x0,
            "the scenario's waypoints back")
    assert payload.evaluate(IN_PANEL_JS) == pytest.approx(before, abs=0.5)


def test_undo_and_redo_take_back_and_make_again_the_typed_edits(app, page):
    """Payload typed to 120, then η₁ to 0.75: Undo plans η₁'s old value again, a second Undo the old payload, and
    Redo brings the 120 kg back; each box shows the value planned."""
    _, workbench, _ = app
    three_d(page, False)
    close_notices(page)
    start = workbench.state.request
    type_into(page, workbench.panels.payload, "120")
    settled(workbench, lambda: workbench.view.outcome.request.payload_kg == 120.0, "120 kg")
    type_into(page, workbench.panels.eta, "0.75")
    settled(workbench, lambda: workbench.view.outcome.request.eta == 0.75, "η₁ = 0.75")
    undo, redo = page.get_by_role("button", name="Undo"), page.get_by_role("button", name="Redo")
    undo.click()
    settled(workbench, lambda: workbench.view.outcome.request.eta == start.eta
            and workbench.view.outcome.request.payload_kg == 120.0, "the η₁ edit undone")
    wait_for(lambda: box(page, workbench.panels.eta).input_value() == f"{start.eta:g}", what="η₁'s box")
    undo.click()
    settled(workbench, lambda: workbench.view.outcome.request.payload_kg == start.payload_kg, "the payload undone")
    assert workbench.state.request == start
    redo.click()
    settled(workbench, lambda: workbench.view.outcome.request.payload_kg == 120.0, "the payload redone")
    wait_for(lambda: box(page, workbench.panels.payload).input_value() == "120", what="the payload's box")
    assert workbench.state.request.eta == start.eta
    undo.click()
    settled(workbench, lambda: workbench.state.request == start, "back to the start")
