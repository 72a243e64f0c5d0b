"""workbench.task.clearance: trimesh's clearances against an analytic box distance, a path at a known height,
the branch and bound against measuring every sphere, and the planner's refusals by segment and obstacle."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

import workbench.task.clearance as clearance
import workbench.task.clearance_geometry as clearance_geometry
from workbench.model.kinematics import link_frames
from workbench.planner.caches import PlanCaches
from workbench.planner.outcome import PlanStatus
from workbench.planner.pipeline import plan
from workbench.task.clearance import clearance_of_configurations, path_clearance, path_samples
from workbench.task.clearance_geometry import arm_geometry
from workbench.task.path import joint_path
from workbench.task.scenario import load_scenario
from workbench.task.worksite import DigArea, Ground, KeepOut, Scene, SolidBox, Truck


def _box_distance(points: np.ndarray, box: SolidBox) -> np.ndarray:
    """Signed distance (positive outside) from points (M, 3) to a box, written out: in the box's frame
    the outside distance is |max(|u| − h, 0)|, the inside one −min(h − |u|)."""
    pose = box.transform()
    u = np.abs((points - pose[:3, 3]) @ pose[:3, :3])
    h = np.asarray(box.size) / 2
    outside = np.linalg.norm(np.maximum(u - h, 0.0), axis=1)
    inside = np.min(h - u, axis=1)
    return np.where(np.all(u <= h, axis=1), -inside, outside)


def test_trimesh_box_distance_agrees_with_the_analytic_one_at_seeded_points():
    rng = np.random.default_rng(12)
    for trial in range(5):
        box = SolidBox("b", "keep-out", tuple(rng.uniform(-2, 2, 3)), tuple(rng.uniform(0.05, 2.0, 3)),
                       float(rng.uniform(-math.pi, math.pi)))
        obstacle = clearance_geometry._box_obstacle(box)
        points = np.asarray(box.center) + rng.uniform(-2.5, 2.5, (400, 3))
        found = -trimesh.proximity.signed_distance(obstacle.mesh, points)
        assert found == pytest.approx(_box_distance(points, box), abs=1e-9), trial


@pytest.fixture(scope="module")
def lift():
    return load_scenario("lift")


@pytest.fixture(scope="module")
def lift_path(robot, lift):
    return joint_path(robot, np.array(lift.waypoints))


def _lowest_point(robot, path, parts):
    """The lowest point of any checked part along the path: (height of its surface in m, s)."""
    s = np.linspace(0.0, 1.0, 4001)
    rots, origins = link_frames(robot, path.evaluate(s)[0])
    low = np.full(len(s), np.inf)
    for part in parts:
        world = origins[:, None, part.link] + part.centres @ rots[:, part.link].transpose(0, 2, 1)
        low = np.minimum(low, (world[..., 2] - part.radii).min(axis=1))
    return float(low.min()), float(s[np.argmin(low)])


def test_a_path_above_the_ground_at_a_known_height_reports_that_clearance(robot, lift_path):
    """The ground put 0.07 m below the arm's lowest point (found from the link frames alone): the
    clearance reported is 0.07 m to within the path sampling's step, and 0.02 m higher is refused."""
    parts = arm_geometry(robot).parts
    low, _ = _lowest_point(robot, lift_path, parts)
    margin = 0.05
    for gap in (0.07, 0.03):
        scene = Scene(ground=Ground(height_m=low - gap), margin_m=margin)
        report = path_clearance(robot, scene, lift_path)
        assert report.least == pytest.approx(gap, abs=clearance.STEP_M)
        assert report.least >= gap - 1e-9  # samples never go lower than the dense minimum
        assert report.ok == (gap >= margin)
        assert {c.obstacle for c in report.contacts} == {"ground"}


def test_samples_bound_the_motion_between_them(robot, lift_path):
    parts = arm_geometry(robot).parts
    s = path_samples(robot, lift_path, parts)
    rots, origins = link_frames(robot, lift_path.evaluate(s)[0])
    worst = 0.0
    for part in parts:
        world = origins[:, None, part.link] + part.centres @ rots[:, part.link].transpose(0, 2, 1)
        worst = max(worst, float(np.linalg.norm(np.diff(world, axis=0), axis=2).max()))
    assert worst <= clearance.STEP_M + 1e-12 and worst > 0.5 * clearance.STEP_M
    assert 100 < len(s) < 2000


def test_the_branch_and_bound_finds_what_measuring_every_sphere_finds(robot, lift_path, monkeypatch):
    """Least clearance per segment and obstacle: the bounded search against every (sample, sphere) pair."""
    scene = Scene(ground=Ground(dig_area=DigArea((0.7, 1.8), (-0.6, 0.6), 1.6)), truck=Truck((2.1, 0.0), math.pi / 2),
                  keep_out=(KeepOut("pipe", (1.0, 0.0, 1.6), (0.2, 2.0, 0.1)),))
    s = path_samples(robot, lift_path, arm_geometry(robot).parts)
    q = lift_path.evaluate(s)[0]
    segments = np.clip(np.searchsorted(lift_path.cartesian.waypoint_s, s, side="right") - 1, 0, 2)
    fast = clearance_of_configurations(robot, scene, q, segments, s)
    monkeypatch.setattr(clearance, "STRIDE", 1)
    monkeypatch.setattr(clearance, "BUDGET", 10**9)
    clearance._cover.cache_clear()
    monkeypatch.setattr(clearance, "COVER_RADIUS_M", 0.0)
    every = clearance_of_configurations(robot, scene, q, segments, s)
    clearance._cover.cache_clear()
    assert fast.contacts and {(c.segment, c.obstacle) for c in fast.contacts} == {(c.segment, c.obstacle) for c in every.contacts}
    for a, b in zip(fast.contacts, every.contacts):
        assert (a.segment, a.obstacle) == (b.segment, b.obstacle)
        if a.exact:
            assert a.clearance_m == pytest.approx(b.clearance_m, abs=1e-12)
        else:  # the budget ran out: what it found is a clearance at a sample, so no less than the least
            assert b.clearance_m <= a.clearance_m < scene.margin_m


def test_lift_to_truck_plans_verified_and_keeps_the_margin(robot):
    request = load_scenario("lift-to-truck")
    report = path_clearance(robot, request.scene, joint_path(robot, np.array(request.waypoints)))
    assert report.ok and report.least >= request.scene.margin_m
    out = plan(request.updated(grid=200), robot)
    assert out.status is PlanStatus.OK and out.verification.passed
    # The same check on the planned trajectory's samples, not the path's.
    q = out.samples.q
    checked = clearance_of_configurations(robot, request.scene, q, np.zeros(len(q), int))
    assert checked.ok


def test_a_straight_return_through_the_trucks_side_is_refused_by_segment_and_obstacle(robot):
    """lift-to-truck, then back down to the dig: the bucket's back cuts through the truck's near side
    (its left: the truck stands broadside, facing +y)."""
    request = load_scenario("lift-to-truck")
    back = request.updated(waypoints=request.waypoints + ((1.3, 0.2, -2.3), (1.2, -1.1, -1.9)), grid=100)
    out = plan(back, robot)
    assert out.status is PlanStatus.UNREACHABLE and out.status.exit_code == 2
    assert out.segment == 3 and out.message.startswith("segment 4 (waypoint 4 → 5): the bucket passes into the truck's left side")
    found = float(out.message.split("clearance ")[1].split(" m")[0])
    assert -0.2 < found < 0
    assert plan(request.updated(grid=100), robot).ok  # the lift alone is clear


def test_a_bucket_curled_into_the_machine_is_refused_by_segment_and_obstacle(robot, lift):
    """The bucket pulled in and curled against the machine's own turntable (an empty scene: only the
    machine itself to hit)."""
    curled = lift.updated(waypoints=((1.2, 0.6, 1.4), (0.51, 0.39, 1.47)), scene=Scene(), grid=100)
    out = plan(curled, robot)
    assert out.status is PlanStatus.UNREACHABLE and out.segment == 0
    assert out.message.startswith("segment 1 (waypoint 1 → 2): the bucket passes into the machine's own undercarriage")
    found = float(out.message.split("clearance ")[1].split(" m")[0])
    assert -0.1 < found < 0
    # Without a scene nothing is checked, and the same path is planned.
    assert plan(curled.updated(scene=None), robot).ok


def test_an_empty_scene_changes_nothing_in_the_lift(robot, lift):
    a = plan(lift.updated(grid=200), robot)
    b = plan(lift.updated(grid=200, scene=Scene()), robot)
    assert a.ok and b.ok and a.time_s == b.time_s and a.energy == b.energy


def test_keep_out_boxes_and_the_trucks_cab_are_named(robot, lift, lift_path):
    pipe = Scene(keep_out=(KeepOut("overhead pipe", (1.45, 0.0, 1.2), (0.3, 2.0, 0.1)),))
    report = path_clearance(robot, pipe, lift_path)
    assert not report.ok and "keep-out box 'overhead pipe'" in report.message
    ahead = Truck((0.0, 0.0)).bed.length_m / 2 + Truck((0.0, 0.0)).cab.gap_m + Truck((0.0, 0.0)).cab.length_m / 2
    cab = Scene(truck=Truck((1.45 - ahead, 0.0)))  # the cab's centre under the lift's top
    report = path_clearance(robot, cab, lift_path)
    assert not report.ok and "truck's cab" in report.message


def test_the_machines_own_upper_structure_and_cab_swing_with_it(robot):
    """Against the upper structure and the cab, which turn with the swing, the machine at any swing has the
    planar arm's clearances (the same arm, the same solids, both turned); the undercarriage stays put."""
    from workbench.model.robot import machine_of

    machine = machine_of(robot)
    rng = np.random.default_rng(7)
    lim = robot.limits
    q3 = lim.lower + rng.uniform(0.0, 1.0, (400, 3)) * (lim.upper - lim.lower)
    segments = np.zeros(len(q3), int)
    planar = clearance_of_configurations(robot, Scene(margin_m=0.3), q3, segments)
    own = {"machine's own upper structure", "machine's own cab"}
    near = {c.obstacle: c for c in planar.contacts if c.obstacle in own}
    assert near, "some seeded poses come within the band of the cab or upper structure"
    for psi in (0.7, -2.0):
        q4 = np.column_stack([np.full(len(q3), psi), q3])
        swung = clearance_of_configurations(machine, Scene(margin_m=0.3), q4, segments)
        found = {c.obstacle: c for c in swung.contacts if c.obstacle in own}
        assert found.keys() == near.keys()
        for name, contact in near.items():
            assert found[name].clearance_m == pytest.approx(contact.clearance_m, abs=1e-9)
            c, s = math.cos(psi), math.sin(psi)
            x, y, z = contact.point
            assert np.allclose(found[name].point, (c * x - s * y, s * x + c * y, z), atol=1e-9)


def test_truck_loading_is_clear_and_a_low_return_through_the_trucks_side_is_refused(robot):
    """The built-in cycle keeps the margin on every leg; a return that swings back low from over the bed
    passes into the truck's near side (its left: the truck faces −x), named by the cycle's segment."""
    from workbench.model.robot import machine_of
    from workbench.planner.cycle import cycle_legs

    request = load_scenario("truck-loading-no-dig")

    machine = machine_of(robot)
    for leg in cycle_legs(request):
        report = path_clearance(machine, request.scene, joint_path(machine, np.array(leg.waypoints)))
        assert report.ok and report.least >= request.scene.margin_m
    out = plan(request.updated(grid=100), robot)
    assert out.ok, out.message
    on_samples = clearance_of_configurations(machine, request.scene, out.samples.q, np.zeros(len(out.samples.q), int))
    assert on_samples.ok and on_samples.least >= request.scene.margin_m  # the timed motion, not just its path
    low = request.updated(waypoints=request.waypoints[:5] + ((0.5, 1.4, 0.2, -1.4), (1.45, 0.0, -1.05, -1.6)), grid=100)
    out = plan(low, robot)
    assert out.status is PlanStatus.UNREACHABLE and out.segment == 4
    assert out.message.startswith("return leg (waypoints 5–7): segment 5 (waypoint 5 → 6): the bucket passes into "
                                  "the truck's left side")
    assert -0.1 < float(out.message.split("clearance ")[1].split(" m")[0]) < 0


def test_a_path_is_checked_once_however_often_its_timing_is_replanned(robot, monkeypatch):
    """Payload and η₁ move the timing, not the path: the pipeline's cache measures the lift-to-truck path
    once; a moved waypoint or another scene is measured afresh."""
    from workbench.planner import caches

    monkeypatch.setattr(caches, "CACHES", PlanCaches())
    calls = []
    measure = clearance.clearance_of_configurations
    monkeypatch.setattr(clearance, "clearance_of_configurations", lambda *a, **k: calls.append(1) or measure(*a, **k))
    request = load_scenario("lift-to-truck").updated(grid=100)
    for changed in (request, request.updated(eta=0.8), request.updated(payload_kg=20.0)):
        assert plan(changed, robot).ok
    assert len(calls) == 1
    moved = request.waypoints[:-1] + ((1.68, 1.3, -2.2),)
    assert plan(request.updated(waypoints=moved), robot).ok and len(calls) == 2
    assert plan(request.updated(scene=Scene()), robot).ok and len(calls) == 3


def test_a_bucket_curled_into_the_machine_swung_aside_is_refused_by_segment_and_obstacle(robot, lift):
    """The curled path of the planar test turned 90° about the swing axis: the bucket still curls into
    the machine (the undercarriage, which stays put, and the upper structure, which turns with it)."""
    turned = tuple((0.0, x, z, p) for x, z, p in ((1.2, 0.6, 1.4), (0.51, 0.39, 1.47)))
    out = plan(lift.updated(waypoints=turned, scene=Scene(), grid=100), robot)
    assert out.status is PlanStatus.UNREACHABLE and out.segment == 0
    assert out.message.startswith("segment 1 (waypoint 1 → 2): the bucket passes into the machine's own undercarriage")
    assert out.message.endswith("also machine's own upper structure")
    assert plan(lift.updated(waypoints=turned, scene=None, grid=100), robot).ok


def test_spheres_are_placed_as_each_configurations_rotation_and_origin_place_them():
    """_placed (all configurations in one stacked product, component-major) against R·c + o one point at
    a time, on seeded random rotations (scipy's) and origins; and _within against the test per point."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    rot = Rotation.random(7, random_state=4).as_matrix()
    origin, c = rng.normal(size=(7, 3)), rng.normal(size=(5, 3))
    expected = np.array([[r @ p + o for p in c] for r, o in zip(rot, origin)])
    placed = clearance._placed(c, rot, origin)  # (k, 3, P)
    np.testing.assert_allclose(placed.transpose(0, 2, 1), expected, rtol=0, atol=1e-14)
    bound = rng.uniform(0.5, 2.0, (3, 5))
    inside = [[all(abs(x) <= b for x, b in zip(p, bound[:, j])) for j, p in enumerate(points)] for points in expected]
    assert np.array_equal(clearance._within(placed, bound), inside) and 0 < np.sum(inside) < 35
