"""The jerk comparison's text (workbench/app/jerk_view.py)."""

from __future__ import annotations

from workbench.app.jerk_view import JerkComparison, PlanSummary, jerk_markdown
from workbench.task.request import PlanRequest

LABELS = ("boom", "arm", "bucket")


def test_jerk_markdown_before_and_with_a_comparison():
    assert "after the first full plan" in jerk_markdown(None, LABELS)
    assert "Computing" in jerk_markdown(None, LABELS, pending=True)
    ratios = {k: (0.5, 0.6, 0.9) for k in ("velocity", "acceleration", "jerk")}
    limited = PlanSummary(True, "ok", "", 10.0, 0.4, ratios, True)
    free = PlanSummary(False, "ok", "", 8.0, 0.5, {**ratios, "jerk": (3.0, 4.0, 5.0)}, True)
    request = PlanRequest(((1, 0, 0), (1.2, 0, 0)))
    text = jerk_markdown(JerkComparison("k", request, limited, free), LABELS)
    assert "| duration (s) | 10.000 | 8.000 | +25 % |" in text
    assert "| bucket jerk | 90 % | 500 % | -82 % |" in text and "costs 2.00 s" in text


def test_a_change_under_half_a_percent_reads_0_percent_never_minus_0():
    from workbench.app.jerk_view import _change, _pct

    assert [_change(1.0, 1.003), _change(1.0, 0.997), _change(1.1, 1.0), _change(0.9, 1.0)] == [
        "0 %", "0 %", "+10 %", "-10 %"]
    assert _pct(-0.001) == "0 %" and _pct(0.996) == "100 %"


def test_a_joint_held_to_no_limit_reads_no_limit_not_0_percent(robot):
    """Under the machine set the arm has no velocity or acceleration limit: its share of the value standing for
    none (0 % of 100 rad/s) would read as idle; the table says "no limit" there and gives the jerk's share."""
    from workbench.planner.pipeline import plan
    from workbench.task.scenario import load_scenario

    request = load_scenario("lift").updated(grid=100, limit_set="machine", eta=1.0)
    limited = PlanSummary.of(plan(request, robot))
    free = PlanSummary.of(plan(request.updated(jerk=False), robot))
    assert limited.unlimited["velocity"] == limited.unlimited["acceleration"] == (True, True, True)
    assert limited.unlimited["jerk"] == (False, False, False)
    text = jerk_markdown(JerkComparison("k", request, limited, free), LABELS)
    for joint in LABELS:
        assert f"| {joint} velocity | no limit | no limit | |" in text
        assert f"| {joint} accel. | no limit | no limit | |" in text
    assert f"| bucket jerk | {round(100 * limited.ratios['jerk'][2])} % |" in text
