"""The bundled description: the names and frames other tools build on, the paper's numbers, the fitted workspace,
the swing joint with the upper structure and the swing motor."""

import math
import sys

import numpy as np
import pytest
import yaml
from _core import robot

from workbench.model.dynamics import ArmDynamics
from workbench.model.kinematics import link_frames, tip_pose
from workbench.model.robot import DEFAULT_URDF, RobotDescriptionError, load_machine, load_robot

DESCRIPTION = DEFAULT_URDF.parent


def test_generated_files_are_in_sync_with_the_generator():
    sys.path.insert(0, str(DESCRIPTION))
    import generate

    assert (DESCRIPTION / "excavator.urdf").read_text() == generate.urdf_text()
    assert (DESCRIPTION / "joint_limits.yaml").read_text() == generate.joint_limits_text()
    assert (DESCRIPTION / "hydraulics.yaml").read_text() == generate.hydraulics_text()
    assert (DESCRIPTION / "bucket.yaml").read_text() == generate.bucket_text()


def test_names_frames_and_table_2_inertials():
    r = robot()
    assert r.joint_names == ("boom_joint", "arm_joint", "bucket_joint")
    table2 = {"boom": (42, 23.2956123962, 0.7133807774), "arm": (22, 10.4469904262, 0.3100088159),
              "bucket": (15, 4.9048047417, 0.2117531224)}
    for link in r.links:
        mass, izz, dist = table2[link.name]
        assert link.mass == mass
        assert math.isclose(link.inertia[1, 1], izz, rel_tol=1e-9)  # in-plane axis is y
        assert math.isclose(np.hypot(link.com[0], link.com[2]), dist, rel_tol=1e-9)
    text = (DESCRIPTION / "excavator.urdf").read_text()
    assert "package://" not in text and 'name="payload_point"' in text and 'name="bucket_tip"' in text


def test_table_3_limits():
    lim = robot().limits
    np.testing.assert_allclose(lim.velocity, [0.488, 0.611, 0.523])
    np.testing.assert_allclose(lim.acceleration, [0.174, 0.262, 0.207])
    np.testing.assert_allclose(lim.jerk, [0.174] * 3)
    np.testing.assert_allclose(lim.dynamic_effort, [105, 95, 78])
    extra = yaml.safe_load((DESCRIPTION / "joint_limits.yaml").read_text())["joint_limits"]
    assert all(extra[j]["has_acceleration_limits"] and extra[j]["has_jerk_limits"] for j in robot().joint_names)
    assert robot().rated_payload_kg == 88.2  # Table 1's loaded material


def test_workspace_matches_table_1_within_5_percent():
    """Measured with the planner's own forward kinematics, not the generator's."""
    lim = robot().limits
    axes = [np.linspace(lim.lower[i], lim.upper[i], 70) for i in range(3)]
    q = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    tip = tip_pose(robot(), q)
    _, origins = link_frames(robot(), q)
    bucket_length = np.linalg.norm(robot().tip)
    ground = np.abs(tip[:, 1]) < 0.02
    figures = {"depth": -tip[:, 1].min(), "height": tip[:, 1].max(), "radius": tip[ground, 0].max(),
               "unloading": origins[:, 2, 2].max() - bucket_length}
    table1 = {"depth": 1.6, "height": 2.5, "radius": 2.55, "unloading": 1.75}
    for key, value in figures.items():
        assert abs(value / table1[key] - 1) < 0.05, (key, value)


def test_effort_limits_hold_the_rated_payload_with_margin():
    lim = robot().limits
    rng = np.random.default_rng(5)
    q = rng.uniform(lim.lower, lim.upper, (20000, 3))
    zero = np.zeros_like(q)
    static = np.abs(ArmDynamics(robot(), 88.2).inverse_dynamics(q, zero, zero)).max(axis=0)
    assert (lim.effort >= 1.45 * static).all(), (lim.effort, static)
    # Table 3's torques cannot even hold the empty boom up.
    boom_alone = 42 * 9.81 * 0.7133807774
    assert boom_alone > lim.dynamic_effort[0] * 2.5


def test_the_swing_joint_and_the_upper_structure():
    """swing_joint turns upper_structure (which carries the boom and the cab) about base_link's z;
    at swing 0 the upper structure's frame is base_link's, so the planar arm is unchanged."""
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(DEFAULT_URDF), load_meshes=False, build_scene_graph=False)
    joints = {j.name: j for j in urdf.robot.joints}
    swing = joints["swing_joint"]
    assert (swing.type, swing.parent, swing.child) == ("revolute", "base_link", "upper_structure")
    np.testing.assert_array_equal(swing.axis, [0, 0, 1])
    np.testing.assert_array_equal(swing.origin, np.eye(4))
    assert joints["boom_joint"].parent == "upper_structure"
    assert (joints["cab_joint"].type, joints["cab_joint"].parent) == ("fixed", "upper_structure")
    assert urdf.link_map["cab"].inertial is None  # its mass is in the upper structure's
    assert [j.name for j in urdf.robot.joints if j.type != "fixed"] == [
        "swing_joint", "boom_joint", "arm_joint", "bucket_joint"]
    # load_robot: still the three arm joints, the swing folded in at 0 (the boom pivot in base_link).
    assert robot().joint_names == ("boom_joint", "arm_joint", "bucket_joint")
    np.testing.assert_array_equal(robot().base_to_first, [[1, 0, 0, 0.1], [0, 1, 0, 0], [0, 0, 1, 0.7], [0, 0, 0, 1]])


def test_upper_structure_inertial_is_the_generators_parts():
    """Mass, centre of mass and the full inertia tensor of the upper structure: the parallel-axis sum
    of the generator's solid boxes (counterweight, engine, frame, canopy, operator…), symmetric and
    positive definite with products of inertia; with the arm and undercarriage a 1 t class machine."""
    sys.path.insert(0, str(DESCRIPTION))
    import generate

    upper = load_machine().links[0]
    mass, com, inertia = generate.upper_structure_inertial()
    assert upper.name == "upper_structure" and upper.mass == mass == 575.0
    np.testing.assert_allclose(upper.com, com, atol=1e-9)
    np.testing.assert_allclose(upper.inertia, inertia, atol=1e-9)
    assert upper.com[0] < -0.15  # the counterweight behind the swing axis
    assert (np.linalg.eigvalsh(upper.inertia) > 0).all() and abs(upper.inertia[0, 1]) > 1.0
    # Recompute independently: each box about its centre (m/12 · (b² + c², …)) shifted to the centre of mass.
    parts = generate.UPPER_STRUCTURE_PARTS.values()
    total = sum(m for m, _, _ in parts)
    centre = sum(m * np.array(c) for m, _, c in parts) / total
    ref = np.zeros((3, 3))
    for m, (a, b, c), at in parts:
        d = np.array(at) - centre
        ref += m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        ref += m * (d @ d * np.eye(3) - np.outer(d, d))
    np.testing.assert_allclose(upper.inertia, ref, atol=1e-9)
    machine = sum(link.mass for link in load_machine().links) + generate.UNDERCARRIAGE_MASS_KG
    assert abs(machine / 1035.0 - 1) < 0.01  # Kobelco SK08's operating mass


def test_swing_limits_and_the_swing_motor():
    """8.5 rpm; full speed in 1.5 s; that acceleration reached in 0.5 s; the effort is the swing
    motor's torque at its relief (displacement × pressure / 2π × gear × efficiency), and its oil at
    full swing speed is a share of the pump's."""
    machine = load_machine()
    lim = machine.limits
    np.testing.assert_allclose(lim.velocity[0], 8.5 * 2 * math.pi / 60, atol=1e-4)
    np.testing.assert_allclose(lim.acceleration[0], lim.velocity[0] / 1.5, atol=1e-4)
    np.testing.assert_allclose(lim.jerk[0], lim.acceleration[0] / 0.5, atol=1e-4)
    np.testing.assert_allclose([lim.lower[0], lim.upper[0]], [-2 * math.pi, 2 * math.pi], atol=1e-6)
    motor = machine.swing_motor
    expected = motor.relief_pa * motor.displacement_m3 / (2 * math.pi) * motor.gear_ratio * motor.mechanical_efficiency
    assert motor.max_torque_nm == pytest.approx(expected, rel=1e-12)
    assert lim.effort[0] == math.floor(expected) == lim.dynamic_effort[0] == 1325.0
    flow = motor.flow(lim.velocity[0])
    assert flow == pytest.approx(6.61 / 60000, rel=1e-3)
    assert flow < 0.35 * machine.hydraulics.pump.max_flow_m3s
    assert motor.relief_pa < machine.hydraulics.pump.relief_pa
    extra = yaml.safe_load((DESCRIPTION / "joint_limits.yaml").read_text())["joint_limits"]["swing_joint"]
    assert extra["has_acceleration_limits"] and extra["has_jerk_limits"]
    # The arm's limits in the machine are load_robot()'s.
    for kind in ("lower", "upper", "velocity", "acceleration", "jerk", "effort", "dynamic_effort"):
        np.testing.assert_array_equal(getattr(lim, kind)[1:], getattr(robot().limits, kind))


def test_a_mass_fixed_to_a_moving_link_is_refused(tmp_path):
    """The chain has one inertial per joint: a fixed child with mass (a cab with its own
    <inertial>) would be left out of the dynamics, so the description is refused."""
    text = (DESCRIPTION / "excavator.urdf").read_text().replace(
        '<link name="cab">', '<link name="cab">\n    <inertial><mass value="50"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>')
    for name in ("joint_limits.yaml", "hydraulics.yaml"):
        (tmp_path / name).write_text((DESCRIPTION / name).read_text())
    (tmp_path / "excavator.urdf").write_text(text)
    with pytest.raises(RobotDescriptionError, match="'cab' is fixed to 'upper_structure'"):
        load_machine(tmp_path / "excavator.urdf")
    load_robot(tmp_path / "excavator.urdf")  # the planar arm does not carry the upper structure


def test_limit_overrides_name_their_joints():
    lim = load_machine().limits.with_overrides({"velocity": {"swing_joint": 0.5, "arm_joint": 0.3}},
                                               load_machine().joint_names)
    np.testing.assert_allclose(lim.velocity, [0.5, 0.488, 0.3, 0.523])
    np.testing.assert_allclose(robot().limits.with_overrides({"jerk": {"bucket_joint": 1.0}}).jerk, [0.174, 0.174, 1.0])
    with pytest.raises(ValueError, match="3 joint names for limits of 4 joints"):
        load_machine().limits.with_overrides({"jerk": {"arm_joint": 1.0}})
