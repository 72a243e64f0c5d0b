"""Plan views (workbench/app/view.py): which limits bind on what share of the path."""

from __future__ import annotations

import numpy as np
import pytest


def test_binding_shares_is_the_share_of_samples_at_the_limit():
    from workbench.app.view import binding_shares, binding_text

    ratios = {"bucket velocity": np.r_[np.ones(42), np.zeros(58)], "pump power": np.r_[np.full(18, 0.995), np.zeros(82)],
              "boom torque": np.full(100, 0.98)}
    shares = binding_shares(ratios)
    assert shares == [("bucket velocity", pytest.approx(0.42)), ("pump power", pytest.approx(0.18))]
    assert binding_text(shares) == "binding: bucket velocity 42 % of the path, pump power 18 %"
    assert binding_text([]).startswith("binding: no limit")


def test_the_refused_segment_of_a_cycle_is_on_its_legs_curve(robot):
    """A return-leg waypoint moved into the truck's side: the cycle is refused naming segment 5 (waypoint 5 → 6,
    1-based), and the red polyline runs from waypoint 5 to the moved 6 along the return leg's curve."""
    from workbench.app.state import move_waypoint
    from workbench.app.view import fault_segment, task_to_world
    from workbench.planner.outcome import PlanStatus
    from workbench.planner.pipeline import plan
    from workbench.task.scenario import load_scenario

    cycle = load_scenario("truck-loading-no-dig").updated(grid=100)
    outcome = plan(move_waypoint(cycle, 5, 0.4, 1.87, 0.75), robot)
    assert outcome.status is PlanStatus.UNREACHABLE and outcome.segment == 4 and len(outcome.legs) == 3
    assert "truck's left side" in outcome.message
    red = fault_segment(outcome)
    wps = task_to_world(np.asarray(outcome.request.waypoints))
    assert red[0] == pytest.approx(wps[4], abs=1e-6) and red[-1] == pytest.approx(wps[5], abs=1e-6)
    chord = np.linspace(wps[4], wps[5], len(red))
    assert np.abs(red - chord).max() > 0.01  # the leg's curve (about the swing axis), not the chord
    distance, _ = outcome.legs[-1].path.cartesian.nearest(red)
    assert distance.max() < 2e-3  # on the return leg's curve (to its polyline's resolution)
    # no curve (a waypoint out of reach): no segment; a segment without a curve: the straight line
    assert fault_segment(plan(move_waypoint(cycle, 1, 3.5, 0.0, 0.0), robot)) is None
    from dataclasses import replace

    bare = replace(outcome, path=None, legs=(), segment=1)
    assert fault_segment(bare) == pytest.approx(np.linspace(wps[1], wps[2], len(red)))
