import numpy as np
import pytest
from _core import lift, random_waypoints, robot

from workbench.model.kinematics import tip_pose
from workbench.model.robot import machine_of
from workbench.task.curves import PathError
from workbench.task.path import joint_path


def test_joint_path_reproduces_the_cartesian_curve():
    rng = np.random.default_rng(11)
    for _ in range(3):
        path = joint_path(robot(), random_waypoints(rng))
        s = rng.uniform(0, 1, 3000)  # mostly between the spline's knots
        q = path.evaluate(s)[0]
        np.testing.assert_allclose(tip_pose(robot(), q), path.cartesian(s), atol=2e-6)


def test_path_passes_through_the_waypoints_in_order():
    wp = np.array(lift().waypoints)
    path = joint_path(robot(), wp)
    s_wp = path.cartesian.waypoint_s
    assert s_wp[0] == 0 and abs(s_wp[-1] - 1) < 1e-12 and np.all(np.diff(s_wp) > 0)
    np.testing.assert_allclose(tip_pose(robot(), path.evaluate(s_wp)[0]), wp, atol=1e-6)


def test_derivatives_are_those_of_q():
    path = joint_path(robot(), np.array(lift().waypoints))
    s, h = np.linspace(0.05, 0.95, 50), 1e-5
    _, d1, d2, _ = path.evaluate(s)
    np.testing.assert_allclose(d1, (path.evaluate(s + h)[0] - path.evaluate(s - h)[0]) / (2 * h), atol=1e-5)
    np.testing.assert_allclose(d2, (path.evaluate(s + h)[1] - path.evaluate(s - h)[1]) / (2 * h), atol=1e-3)


def test_unreachable_waypoint_is_named():
    wp = np.array(lift().waypoints)
    wp[2] = [3.0, 0.5, -2.6]
    with pytest.raises(PathError, match="waypoint 3 .*out of reach") as err:
        joint_path(robot(), wp)
    assert err.value.waypoint == 2


def test_segment_leaving_the_workspace_is_named():
    # Both ends are reachable, the straight stretch between them needs the bucket past its curl limit.
    wp = np.array([[1.2, 0.73, 1.78], [0.87, -1.55, -1.61]])
    with pytest.raises(PathError, match=r"segment 1 \(waypoint 1 → 2\) leaves the workspace at s=0\.2.*bucket_joint") as err:
        joint_path(robot(), wp)
    assert err.value.segment == 0 and err.value.waypoint is None


def test_coincident_waypoints_are_refused():
    wp = np.array(lift().waypoints)
    wp[1] = wp[0]
    with pytest.raises(PathError, match="coincide"):
        joint_path(robot(), wp)


@pytest.mark.parametrize("seed, swing", [(41, False), (42, False), (43, True)])
def test_nearest_point_of_the_curve_matches_a_brute_force_search(seed, swing):
    """Against the nearest of 200 001 points of the curve (about 20 µm apart, found by an exact
    nearest-neighbour search), for the arm's curve and for a curve swinging about the axis."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    wp = random_waypoints(rng)
    if swing:  # the waypoints turned 0° → 90° about the swing axis: (x, y, z, pitch)
        turn = np.linspace(0.0, np.pi / 2, len(wp))
        wp = np.column_stack([wp[:, 0] * np.cos(turn), wp[:, 0] * np.sin(turn), wp[:, 1], wp[:, 2]])
    curve = joint_path(machine_of(robot()) if swing else robot(), wp).cartesian
    d = curve.POSITION_DIMS
    fine = curve(np.linspace(0.0, 1.0, 200001))[:, :d]
    points = curve(rng.uniform(0, 1, 200))[:, :d] + rng.normal(0, 0.02, (200, d))
    points[:2 * d] = np.concatenate([fine[[0] * d] - 0.05 * np.eye(d), fine[[-1] * d] + 0.05 * np.eye(d)])  # beyond the ends
    dist, pose = curve.nearest(points)
    tree = cKDTree(fine)
    best = tree.query(points)[0]
    np.testing.assert_allclose(dist, best, atol=1e-5)
    # The pose returned is on the curve and at that distance from the point.
    np.testing.assert_allclose(np.linalg.norm(pose[:, :d] - points, axis=1), dist, atol=1e-12)
    on_curve = tree.query(pose[:, :d])[0]
    assert on_curve.max() < 1e-5  # a chord's sagitta, far below the 1 mm path tolerance


def third_derivative_roughness(path) -> np.ndarray:
    """Per joint, the largest change of q''' from one knot interval of the joint spline to the next,
    away from the waypoints (where the curve is only C²), over the largest |q'''| (n,)."""
    knots = path.spline.x
    mids = (knots[1:] + knots[:-1]) / 2
    d3 = path.spline(mids, 3)  # q''' is constant on each interval of a cubic spline
    away = np.min(np.abs(knots[1:-1, None] - path.cartesian.waypoint_s[None]), axis=1) > 2e-3
    return np.abs(np.diff(d3, axis=0))[away].max(axis=0) / np.abs(d3).max(axis=0)


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_the_joint_paths_third_derivative_has_no_kinks_of_the_arc_length(seed):
    """q''' enters the planned jerk as q'''·ṡ³. Between waypoints the curve is smooth, so from one of
    the joint spline's 2000 intervals to the next q''' changes by a few per cent of its range at
    most. (A piecewise linear u(s) put kinks into it: on the truck-loading-no-dig path q''' jumped by more
    than its whole range.) Planar and turned waypoints, seeded."""
    from workbench.model.robot import load_machine

    rng = np.random.default_rng(seed)
    wp = random_waypoints(rng)
    swing = np.sort(rng.uniform(0.0, np.pi / 2, len(wp)))
    turned = np.column_stack([wp[:, 0] * np.cos(swing), wp[:, 0] * np.sin(swing), wp[:, 1], wp[:, 2]])
    for path in (joint_path(robot(), wp), joint_path(load_machine(), turned)):
        assert (third_derivative_roughness(path) < 0.1).all(), third_derivative_roughness(path)
