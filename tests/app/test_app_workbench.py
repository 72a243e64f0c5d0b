"""The workbench as a whole (workbench/app/workbench.py), in-process: a real viser server on a free port, no browser.

The tests call the workbench's own callback methods (what the GUI callbacks call)
and read back its state and the viser handles it writes.
"""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
from _app import TIMEOUT, fast, plot_data
from _core import wait_until

from workbench.app import drag as drag_module
from workbench.app.plots import MAX_POINTS, peak_decimate
from workbench.app.scene import FAULT_COLOR
from workbench.app.view import task_to_world
from workbench.planner.outcome import PlanStatus


def duration_in(markdown: str) -> float:
    return float(re.search(r"Duration: (\d+\.\d+) s", markdown).group(1))


def test_first_plan_is_on_screen_at_start(make_workbench, lift_request):
    wb = make_workbench(fast(lift_request))
    assert wb.view is not None and wb.fault is None
    assert wb.view.outcome.ok
    assert duration_in(wb.panels.readout.content) == pytest.approx(wb.view.duration, abs=0.006)
    assert "Verification: passed" in wb.panels.readout.content
    assert "jerk-loop iterations" in wb.panels.readout.content
    data = plot_data(wb)
    assert set(data) == {"velocity", "acceleration", "jerk", "effort"}
    shown = math.ceil(len(wb.view.t) / math.ceil(len(wb.view.t) / MAX_POINTS))  # every sample, or each bin's peak
    assert all(len(d) == 18 and len(d[0]) == shown for d in data.values())  # t, 4 + 4 joints, 8 limits, cursor
    assert wb.view.q.shape[1] == 4 and wb.state.request.spatial  # the lift planned on the machine, swing at 0
    assert not wb.panels.busy.visible
    assert "Ready" in wb.panels.status.content
    assert wb.panels.time.max == pytest.approx(round(wb.view.duration, 2))


def test_payload_change_replans_and_updates_plots_and_readout(make_workbench, lift_request):
    wb = make_workbench(fast(lift_request, payload_kg=70.0))
    before_readout, before_plots, before = wb.panels.readout.content, plot_data(wb), wb.view
    count = wb.published
    wb.set_option("payload_kg", 300.0)
    assert wb.wait_published(count + 1, TIMEOUT) and wb.wait_idle(TIMEOUT)
    assert wb.view is not before and wb.view.outcome.request.payload_kg == 300.0
    assert wb.view.duration > before.duration + 0.5  # the heavier load is slower under Table 3's torques
    assert duration_in(wb.panels.readout.content) == pytest.approx(wb.view.duration, abs=0.006)
    assert wb.panels.readout.content != before_readout and "payload 300 kg" in wb.panels.readout.content
    after = plot_data(wb)
    assert len(after["effort"][0]) != len(before_plots["effort"][0])  # a longer clock
    assert wb.panels.payload.value == 300.0  # the shared widget shows the shared state


def test_wait_idle_counts_an_edit_being_applied(make_workbench, lift_request):
    """An edit changes the request and then submits its plan, under the state's lock: ``wait_idle`` called
    in between (another thread reads the new request first) waits for that plan, not for the one before."""
    import threading

    wb = make_workbench(fast(lift_request, eta=0.5))
    assert wb.wait_idle(TIMEOUT)
    applying = threading.Event()

    def slow_edit() -> None:
        """What ``set_option`` does, with a tab's slow write-back of its widgets between the two steps."""
        with wb.state.lock:
            wb.state.apply(lambda r: r.updated(eta=1.0))
            applying.set()
            time.sleep(0.3)
            wb._submit(False, None, None)

    editor = threading.Thread(target=slow_edit)
    editor.start()
    assert applying.wait(TIMEOUT) and wb.state.request.eta == 1.0
    assert wb.wait_idle(TIMEOUT)
    assert wb.view.outcome.request.eta == 1.0
    editor.join(TIMEOUT)


def test_unreachable_waypoint_keeps_last_good_plan_and_marks_the_handle(make_workbench, lift_request):
    wb = make_workbench(fast(lift_request))
    good, readout, plots = wb.view, wb.panels.readout.content, plot_data(wb)
    count = wb.published
    wb.drag_waypoint(0, np.array([1.0, 0.0, -1.0]), "start")
    wb.drag_waypoint(0, np.array([3.5, 0.0, 0.0]), "update")
    wb.drag_waypoint(0, np.array([3.5, 0.0, 0.0]), "end")
    assert wb.wait_published(count + 1, TIMEOUT) and wb.wait_idle(TIMEOUT)
    assert wb.view is good  # the last good plan stays on screen ...
    assert wb.panels.readout.content == readout
    now = plot_data(wb)
    assert all(np.array_equal(a, b) for k in plots for a, b in zip(now[k][:-1], plots[k][:-1]))  # all but the cursor
    assert wb.player.clock.duration == pytest.approx(good.duration)  # ... and keeps playing
    fault = wb.fault
    assert fault is not None and fault.status == PlanStatus.UNREACHABLE.value
    assert "waypoint 1" in fault.message and "out of reach" in fault.message
    assert fault.waypoints == {0}
    assert fault.title in wb.panels.status.content and "last good plan" in wb.panels.status.content
    handle = wb.scene._handles[0]
    assert tuple(handle.dot.color) == FAULT_COLOR and handle.label.text.startswith("⚠")
    assert tuple(wb.scene._handles[1].dot.color) != FAULT_COLOR
    # The state holds what the user asked for; moving it back clears the fault.
    assert wb.state.request.waypoints[0][:3] == (3.5, 0.0, 0.0)
    count = wb.published
    x, z, _ = lift_request.waypoints[0]
    wb.drag_waypoint(0, task_to_world([[x, z, 0.0]])[0], "end")
    assert wb.wait_published(count + 1, TIMEOUT) and wb.wait_idle(TIMEOUT)
    assert wb.fault is None and wb.view is not good
    assert tuple(wb.scene._handles[0].dot.color) != FAULT_COLOR


def test_infeasible_payload_is_reported_and_the_plan_stays(make_workbench, lift_request):
    wb = make_workbench(fast(lift_request, gravity="included"))
    good, count = wb.view, wb.published
    wb.set_option("payload_kg", 1000.0)
    assert wb.wait_published(count + 1, TIMEOUT) and wb.wait_idle(TIMEOUT)
    assert wb.view is good
    assert wb.fault.status == PlanStatus.INFEASIBLE.value and "too heavy" in wb.fault.message
    assert "payload 1000" in wb.fault.body()
    assert "No plan: infeasible" in wb.panels.status.content  # the message itself: in the tab's notification


def test_preview_while_dragging_then_full_grid_on_release(make_workbench, lift_request):
    wb = make_workbench(lift_request.updated(grid=400, jerk=False))
    assert wb.view.outcome.request.grid == 400 and not wb.view.preview
    x, z, _ = lift_request.waypoints[1]
    count = wb.published
    wb.drag_waypoint(1, task_to_world([[x, z, 0]])[0], "start")
    wb.drag_waypoint(1, task_to_world([[x + 0.05, z, 0]])[0], "update")
    assert wb.wait_published(count + 1, TIMEOUT)
    assert wb.last_job.preview and wb.last_job.request.grid == 200
    assert wb.wait_idle(TIMEOUT)
    assert wb.view.preview and "(preview)" in wb.panels.readout.content
    wb.drag_waypoint(1, task_to_world([[x + 0.05, z, 0]])[0], "end")
    assert wb.wait_idle(TIMEOUT)
    assert not wb.view.preview and wb.view.outcome.request.grid == 400
    assert wb.view.outcome.request.waypoints[1][:3] == pytest.approx((x + 0.05, 0.0, z))


def test_reference_pins_the_plan_for_plots_and_deltas(make_workbench, lift_request):
    wb = make_workbench(fast(lift_request, jerk=False))
    wb.keep_reference()
    ref = wb.reference
    assert ref is wb.view and wb.panels.buttons["clear_reference"].visible
    wb.set_option("payload_kg", 300.0)
    assert wb.wait_idle(TIMEOUT)
    content = wb.panels.readout.content
    assert "vs reference" in content
    dt = float(re.search(r"ΔT ([+-]\d+\.\d+) s", content).group(1))
    assert dt == pytest.approx(wb.view.duration - ref.duration, abs=0.006)
    data = plot_data(wb)["velocity"]
    stride = round((data[0][1] - data[0][0]) * ref.rate_hz)  # samples per plotted point
    ghost = peak_decimate(ref.series["velocity"], stride)[:, 1]
    assert np.allclose(data[6][: len(ghost)], ghost)  # ghost traces of the reference (the boom's: after the swing)
    assert wb.plots.handles["velocity"].series[6]["show"] is True
    wb.clear_reference()
    assert wb.reference is None and "vs reference" not in wb.panels.readout.content


def test_while_dragging_only_previews_redraw_the_plots(make_workbench, lift_request, monkeypatch):
    """During playback the cursor redraws the plots 4 times a second, but not while a waypoint is
    dragged (each preview redraws them); after the release it moves again."""
    monkeypatch.setattr(drag_module, "DRAG_STALE_S", 60.0)  # a slow machine must not end the drag
    wb = make_workbench(fast(lift_request, jerk=False))
    if not wb.clock.playing:
        wb.toggle_play()
    before = wb.plots.updates
    assert wait_until(lambda: wb.plots.updates - before >= 2, TIMEOUT)  # the cursor moves
    x, _, z, _ = wb.state.request.waypoints[1]
    wb.drag_waypoint(1, task_to_world([[x, z, 0]])[0], "start")
    assert wb.wait_idle(TIMEOUT)
    before = wb.plots.updates
    wb.drag_waypoint(1, task_to_world([[x + 0.02, z, 0]])[0], "update")
    assert wb.wait_idle(TIMEOUT)
    assert wb.plots.updates == before + 1  # the preview, with the cursor where playback is
    frames = []
    set_frame = wb.scene.set_frame
    monkeypatch.setattr(wb.scene, "set_frame", lambda *a: (frames.append(1), set_frame(*a)))
    # Ten playback frames (at 10 fps, a second or more): the cursor would have redrawn the plots 4 times.
    assert wait_until(lambda: len(frames) >= 10, TIMEOUT)
    assert wb.plots.updates == before + 1 and wb.clock.playing
    wb.drag_waypoint(1, task_to_world([[x, z, 0]])[0], "end")
    assert wb.wait_idle(TIMEOUT)
    before = wb.plots.updates
    assert wait_until(lambda: wb.plots.updates - before >= 2, TIMEOUT)


def test_a_loading_cycle_is_shown_whole(make_workbench):
    """truck-loading-no-dig: the three legs' curves are drawn in their colours, one after the other; playback runs
    over the joined clock (the cycle time) and the readout has the cycle's time, t/h and energy per tonne."""
    from workbench.outputs.look import LEG_COLORS
    from workbench.task.scenario import load_scenario

    wb = make_workbench(load_scenario("truck-loading-no-dig").updated(grid=100))
    view = wb.view
    assert wb.fault is None and view is not None
    cycle = view.outcome.cycle
    assert cycle is not None and len(view.paths) == 3
    for a, b in zip(view.paths[:-1], view.paths[1:]):
        assert b[0] == pytest.approx(a[-1], abs=1e-6)  # each leg starts where the last one stopped
    wps = task_to_world(np.asarray(wb.state.request.waypoints))
    assert view.paths[1][0] == pytest.approx(wps[3], abs=1e-6) and view.paths[2][0] == pytest.approx(wps[4], abs=1e-6)
    assert view.duration == pytest.approx(cycle.cycle_time_s) == pytest.approx(sum(cycle.leg_times_s))
    assert view.t[-1] == pytest.approx(cycle.cycle_time_s, abs=0.031)  # each leg rounded up to its next sample
    assert wb.clock.duration == pytest.approx(view.duration) and wb.panels.time.max == pytest.approx(round(view.duration, 2))
    assert np.degrees(view.q[:, 0].max()) > 80.0  # it swings to the truck beside it
    colors = np.asarray(wb.scene.path.colors).reshape(-1, 2, 3)
    per_leg = [len(p) - 1 for p in view.paths]
    assert len(colors) == sum(per_leg)
    starts = np.cumsum([0, *per_leg[:-1]])
    assert [tuple(int(c) for c in colors[s, 0]) for s in starts] == [LEG_COLORS[n] for n in ("loaded", "dump", "return")]
    content = wb.panels.readout.content
    assert f"Cycle: {cycle.cycle_time_s:.2f} s" in content and f"{cycle.tonnes_per_hour:.2f} t/h" in content
    assert f"energy {cycle.energy_per_tonne:.3g} s/t" in content and "kJ/t" in content
    for leg, color in ((n, LEG_COLORS[n]) for n in ("loaded", "dump", "return")):  # the legend of the curves' colours
        assert f'<span style="color:rgb{color}">■</span> {leg}' in content
    assert duration_in(content) == pytest.approx(cycle.cycle_time_s, abs=0.006)
    wb.seek(view.duration - 1.0)  # in the return leg: the pose of the joined clock
    k = view.index_at(view.duration - 1.0)
    assert wait_until(lambda: np.allclose(wb.scene.tip.position, view.tip[k], atol=1e-6), TIMEOUT)
    wb.select_waypoint(3)
    wb.remove_waypoint()  # the dump waypoint: refused, nothing changes
    assert wb.state.request.dump_waypoint == 3 and len(wb.state.request.waypoints) == 8
