"""The shared scenario's pure edits (workbench/app/state.py)."""

from __future__ import annotations

import pytest

from workbench.app import state as st
from workbench.task.request import RequestError
from workbench.task.scenario import load_scenario


def test_scenarios_become_spatial_and_edits_move_waypoints_in_3d():
    planar = load_scenario("lift")
    req = st.spatial_request(planar)
    assert req.spatial and [w for w in req.waypoints] == [(x, 0.0, z, p) for x, z, p in planar.waypoints]
    assert st.spatial_request(req) is req and st.AppState(planar).request == req  # the app holds the 4-wide form
    moved = st.move_waypoint(req, 1, 1.4, 0.3, -0.2)
    assert moved.waypoints[1] == (1.4, 0.3, -0.2, req.waypoints[1][3]) and req.waypoints[1] != moved.waypoints[1]
    assert st.set_pitch(moved, 1, -2.0).waypoints[1] == (1.4, 0.3, -0.2, -2.0)
    last, k = st.insert_waypoint(moved, 1)
    assert k == 2 and last.waypoints[2] == pytest.approx(tuple((a + b) / 2 for a, b in zip(moved.waypoints[1],
                                                                                             moved.waypoints[2])))


def test_a_cycle_keeps_its_dump_waypoint_through_inserts_and_removals():
    cycle = load_scenario("truck-loading-no-dig")  # 8 waypoints, dump at 3 (0-based)
    wider, k = st.insert_waypoint(cycle, 0)
    assert k == 1 and wider.dump_waypoint == 4 and wider.waypoints[4] == cycle.waypoints[3]
    after, _ = st.insert_waypoint(cycle, 5)
    assert after.dump_waypoint == 3
    assert st.remove_waypoint(wider, 1).dump_waypoint == 3
    assert st.remove_waypoint(cycle, 6).dump_waypoint == 3
    with pytest.raises(st.EditError, match="loading cycle"):
        st.remove_waypoint(cycle, 3)  # the dump itself
    early = st.remove_waypoint(st.remove_waypoint(cycle, 1), 1)
    assert early.dump_waypoint == 1
    with pytest.raises(st.EditError, match="loading cycle"):
        st.remove_waypoint(early, 0)  # it would leave no loaded leg
    short = cycle.updated(waypoints=cycle.waypoints[:6])  # dump, then exactly two more
    with pytest.raises(st.EditError, match="loading cycle"):
        st.remove_waypoint(short, 5)


def test_pure_edits():
    req = st.spatial_request(load_scenario("lift"))
    last, k = st.insert_waypoint(req, 3)
    assert k == 3 and len(last.waypoints) == 5 and last.waypoints[-1] == req.waypoints[-1]
    with pytest.raises(st.EditError):
        st.remove_waypoint(req.updated(waypoints=req.waypoints[:2]), 0)
    names = ("boom_joint", "arm_joint", "bucket_joint")
    lim = st.set_limit(req, "jerk", "arm_joint", 0.3, default=0.174, joint_names=names)
    assert lim.limits == {"jerk": {"arm_joint": 0.3}}
    assert st.set_limit(lim, "jerk", "arm_joint", 0.174, default=0.174, joint_names=names).limits == {}
    with pytest.raises(st.EditError, match="unknown joint 'swing_joint'"):
        st.set_limit(req, "jerk", "swing_joint", 0.3, default=0.174, joint_names=names)
    assert st.request_key(req, "a") != st.request_key(req, "b")
    assert st.request_key(req, "a") == st.request_key(st.spatial_request(load_scenario("lift")), "a")
    with pytest.raises(RequestError, match="unknown key"):
        st.scenario_from_json('{"waypoints": [[1, 0, 0], [1.2, 0, 0]], "colour": 1}')
    with pytest.raises(RequestError, match="not valid JSON"):
        st.scenario_from_json("{")


def test_limit_edits_use_the_robots_joint_names(robot):
    req = load_scenario("lift")
    names = ("j1", "j2", "j3")  # a robot whose joints are named otherwise: no name is the bundled arm's
    limits = st.effective_limits(req, robot.limits, names)
    assert all(tuple(per_joint) == names for per_joint in limits.values())
    assert limits["jerk"]["j2"] == pytest.approx(robot.limits.jerk[1])
    edited = st.set_limit(req, "jerk", "j2", 0.3, default=limits["jerk"]["j2"], joint_names=names)
    assert st.effective_limits(edited, robot.limits, names)["jerk"] == {**limits["jerk"], "j2": 0.3}
    assert st.default_limits(edited, robot.limits, names) == limits
    with pytest.raises(st.EditError, match="unknown joint 'arm_joint'"):
        st.set_limit(req, "jerk", "arm_joint", 0.3, default=0.174, joint_names=names)
