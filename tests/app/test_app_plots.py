"""The plots (workbench/app/plots.py): joint plot arrays, decimation, and the hydraulic plot with the readout."""

from __future__ import annotations

import numpy as np
import pytest
from _app import TIMEOUT, fast, plot_data
from _core import wait_until

from workbench.app.plots import plot_arrays
from workbench.app.state import spatial_request
from workbench.app.view import plan_view, task_to_world, world_to_task
from workbench.planner.pipeline import plan
from workbench.task.scenario import load_scenario


def test_coordinates_and_plot_arrays(robot):
    assert world_to_task(task_to_world([[1.5, 0.4, -0.3, 2.0]])[0]) == (1.5, 0.4, -0.3)
    assert world_to_task(task_to_world([[1.5, -0.3, 2.0]])[0]) == (1.5, 0.0, -0.3)  # (x, z, pitch): y = 0
    outcome = plan(spatial_request(fast(load_scenario("lift"), jerk=False)), robot)
    view = plan_view(outcome, robot)
    assert view.q.shape[1] == 4 and view.paths[0].shape[1] == 3
    data = plot_arrays("velocity", view, None, cursor_t=2.0, max_points=200)
    assert len(data) == 18 and all(len(a) == len(data[0]) for a in data)  # t, 4 + 4 joints, 8 limits, cursor
    assert len(data[0]) <= 200
    assert np.all(np.isfinite(np.concatenate(data[:-1])))  # NaN only in the cursor column
    # decimation keeps each joint's peak
    for j in range(4):
        assert np.abs(data[1 + j]).max() == pytest.approx(np.abs(view.series["velocity"][:, j]).max())
    assert np.abs(data[1]).max() < 1e-9  # the lift does not swing
    assert data[9][0] == pytest.approx(view.limits["velocity"][0]) and data[10][0] == -data[9][0]  # ± swing
    longer = plot_arrays("velocity", view, view, max_points=10_000)
    assert np.array_equal(longer[1], longer[5]) and np.array_equal(longer[4], longer[8])


def test_hydraulic_plot_readout_energies_and_binding_limits(make_workbench, lift_request):
    from workbench.app.plots import hydraulic_arrays
    from workbench.app.view import binding_shares, binding_text

    wb = make_workbench(fast(lift_request, jerk=False, eta=1.0, pump_power_kw=1.25))
    view = wb.view
    data = tuple(np.array(a) for a in wb.plots.hydraulic.data)
    assert len(data) == 9 and np.all(data[7] == 100.0)  # t, 4 pressures (swing motor first), flow, power, limit, cursor
    assert data[6].max() == pytest.approx(100.0 * view.outcome.verification.ratios["pump_power"][0], rel=0.02)
    for a in range(4):
        assert data[1 + a].max() == pytest.approx(100.0 * view.outcome.verification.ratios["pressure"][a], rel=0.02,
                                                  abs=1e-9)
    assert view.actuator_names[0] == "swing_motor" and data[1].max() < 1e-6  # the lift holds the swing still
    wb.seek(1.0)

    def cursor_at() -> float | None:
        x, cursor = np.array(wb.plots.hydraulic.data[0]), np.array(wb.plots.hydraulic.data[-1])
        hits = x[np.isfinite(cursor)]
        return float(hits[0]) if len(hits) == 2 else None

    assert wait_until(lambda: cursor_at() is not None and abs(cursor_at() - 1.0) <= 0.02, TIMEOUT)
    jerk_x, jerk_cursor = plot_data(wb)["jerk"][0], plot_data(wb)["jerk"][-1]
    assert jerk_x[np.isfinite(jerk_cursor)][0] == pytest.approx(cursor_at())  # the same cursor as the joint plots
    content = wb.panels.readout.content
    e = view.outcome.energies
    assert f"effort {e['effort']:.3f} s" in content and f"torque² {e['torque']:.3f} s" in content
    assert f"hydraulic {e['hydraulic_j'] / 1e3:.2f} kJ" in content and "optimised: dynamic effort" in content
    shares = dict(binding_shares(view.ratios))
    assert shares.get("pump power", 0.0) > 0.05  # 1.25 kW: the pump's power binds
    assert binding_text(binding_shares(view.ratios)) in content and "pump power" in content.split("binding:")[1]
    empty = hydraulic_arrays(view, None, max_points=50)
    assert len(empty[0]) <= 50 and np.isnan(empty[-1]).all()


def test_every_plot_s_x_range_is_its_plan_s_clock_and_is_sent_only_when_a_plan_changes_it(make_workbench, lift_request):
    wb = make_workbench(fast(lift_request, payload_kg=70.0))
    plots = wb.plots
    charts = [*plots.handles.values(), *([plots.hydraulic] if plots.hydraulic is not None else [])]

    def ends() -> list[float]:
        return [c.scales["x"]["range"][1] for c in charts]

    def last_times() -> list[float]:
        return [float(np.asarray(c.data[0])[-1]) for c in charts]

    assert ends() == pytest.approx(last_times()) and ends()[0] == pytest.approx(wb.view.t[-1], abs=0.05)
    first = [c.scales for c in charts]
    plots.set_cursor(0.5 * wb.view.duration)  # a push of the same plan: the same scale objects stay
    assert all(c.scales is s for c, s in zip(charts, first))
    before, count = wb.view.duration, wb.published
    wb.set_option("payload_kg", 300.0)  # Table 3's torques on τ − g: a heavier payload is slower
    assert wb.wait_published(count + 1, TIMEOUT) and wb.wait_idle(TIMEOUT)
    assert wb.view.duration > before + 0.5
    assert ends() == pytest.approx(last_times()) and ends()[0] == pytest.approx(wb.view.t[-1], abs=0.05)


def test_a_joint_held_to_no_limit_draws_no_limit_line_and_does_not_flatten_the_plot(robot):
    """Under the machine's limit set the arm has no velocity or acceleration limit (the value standing for none is
    100 rad/s, 10⁴ rad/s²): its limit lines are 0 and hidden, so the y axis spans the motion; the swing's own
    velocity limit is still drawn."""
    from workbench.app.plots import limited, series_config

    outcome = plan(load_scenario("truck-loading").updated(grid=100, limit_set="machine", eta=1.0), robot)
    assert outcome.ok, outcome.message
    view = plan_view(outcome, robot)
    held = limited(view, "velocity")
    assert held == (True, False, False, False)  # the swing motor's speed; the cylinders' is the pump's to set
    data = plot_arrays("velocity", view, None, cursor_t=2.0)
    bounds = data[9:17]
    assert bounds[0][0] == pytest.approx(view.limits["velocity"][0]) and bounds[1][0] == -bounds[0][0]
    assert all(np.all(b == 0.0) for b in bounds[2:])
    shown = [s["show"] for s in series_config(limits=held)[9:17]]
    assert shown == [True, True] + [False] * 6
    # The cursor spans the motion and the limits drawn, not 100 rad/s.
    peak = max(np.abs(view.series["velocity"]).max(), view.limits["velocity"][0])
    assert np.nanmax(data[-1]) == pytest.approx(1.2 * peak, rel=1e-6)
    assert not any(limited(view, "acceleration")[1:])  # nor the arm's accelerations
