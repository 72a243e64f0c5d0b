import numpy as np
import pytest
from _core import robot

from workbench.model import kinematics
from workbench.model.kinematics import PlanarArm, inverse_kinematics, link_frames, tip_pose


def test_fk_ik_round_trip_over_random_joint_angles():
    rng = np.random.default_rng(1)
    lim = robot().limits
    q = rng.uniform(lim.lower, lim.upper, (2000, 3))
    ik = inverse_kinematics(robot(), tip_pose(robot(), q))
    assert ik.ok.all()
    # The elbow-down branch is the only one inside the arm's limits, so IK must return q itself.
    np.testing.assert_allclose(ik.q, q, atol=1e-9)


def test_ik_then_fk_reaches_the_target():
    rng = np.random.default_rng(2)
    lim = robot().limits
    targets = tip_pose(robot(), rng.uniform(lim.lower, lim.upper, (500, 3)))
    targets += rng.normal(0, 0.01, targets.shape)  # off the sampled set, mostly still reachable
    ik = inverse_kinematics(robot(), targets)
    assert ik.ok.mean() > 0.5
    np.testing.assert_allclose(tip_pose(robot(), ik.q[ik.ok]), targets[ik.ok], atol=1e-9)


def test_fk_matches_planar_closed_form():
    """Tip = pivot + Σ lᵢ (cos φᵢ, sin φᵢ) with φ the cumulative angles (the URDF's zero offsets)."""
    rng = np.random.default_rng(3)
    arm = PlanarArm.from_robot(robot())
    q = rng.uniform(-1, 1, (100, 3))
    phi = np.cumsum(q, axis=1)
    expected = arm.pivot + sum(
        np.linalg.norm(arm.vectors[i]) * np.stack([np.cos(phi[:, i]), np.sin(phi[:, i])], 1) for i in range(3)
    )
    np.testing.assert_allclose(tip_pose(robot(), q)[:, :2], expected, atol=1e-12)
    np.testing.assert_allclose(np.angle(np.exp(1j * (tip_pose(robot(), q)[:, 2] - phi[:, 2]))), 0, atol=1e-12)


def test_link_frames_are_rotations():
    rots, _ = link_frames(robot(), np.random.default_rng(4).uniform(-1, 1, (50, 3)))
    eye = rots @ np.swapaxes(rots, -1, -2)
    np.testing.assert_allclose(eye, np.broadcast_to(np.eye(3), eye.shape), atol=1e-12)


@pytest.mark.parametrize(
    "target, words",
    [
        ((3.5, 0.0, 0.0), "out of reach"),
        ((0.3, 0.5, 0.0), "out of reach"),
        ((0.0, 0.0, 0.0), "boom_joint"),
        ((1.6, 1.55, -2.6), "arm_joint"),
        ((1.6, 1.5, -3.0), "outside"),
    ],
)
def test_unreachable_targets_say_why(target, words):
    ik = inverse_kinematics(robot(), np.array([target]))
    assert not ik.ok[0]
    assert np.isnan(ik.q[0]).all()
    assert words in ik.reasons[0]


def test_the_machine_swings_the_arm_about_the_vertical():
    """load_machine's chain at swing ψ is load_robot's arm turned by ψ about base_link's z axis
    (a positive swing turns x towards +y, to the left)."""
    from scipy.spatial.transform import Rotation

    from workbench.model.kinematics import bucket_point
    from workbench.model.robot import load_machine

    machine = load_machine()
    rng = np.random.default_rng(6)
    lim = robot().limits
    arm = rng.uniform(lim.lower, lim.upper, (100, 3))
    psi = rng.uniform(-2 * np.pi, 2 * np.pi, 100)
    rots, origins = link_frames(machine, np.column_stack([psi, arm]))
    arm_rots, arm_origins = link_frames(robot(), arm)
    turn = Rotation.from_rotvec(np.outer(psi, [0.0, 0.0, 1.0])).as_matrix()  # (K, 3, 3)
    np.testing.assert_allclose(rots[:, 0], turn, atol=1e-12)
    np.testing.assert_allclose(rots[:, 1:], turn[:, None] @ arm_rots, atol=1e-12)
    np.testing.assert_allclose(origins[:, 1:], np.einsum("kab,knb->kna", turn, arm_origins), atol=1e-12)
    tip = bucket_point(machine, np.column_stack([np.full(100, np.pi / 2), arm]), machine.tip)
    planar = tip_pose(robot(), arm)
    np.testing.assert_allclose(tip, np.column_stack([np.zeros(100), planar[:, 0], planar[:, 1]]), atol=1e-12)


def test_kept_link_frames_are_the_frames_of_those_angles_and_of_that_robot():
    """The frames of q met again are handed out from memory: equal to newly computed ones, for the robot
    asked about, for q that differs in one bit not, read-only, and within the memory's byte budget."""
    from dataclasses import replace

    from workbench.model import kinematics

    rng = np.random.default_rng(5)
    arm = robot()
    longer = replace(arm, links=(replace(arm.links[0], origin_translation=arm.links[0].origin_translation + 0.1),
                                 *arm.links[1:]))
    q = rng.uniform(-1, 1, (300, 3))
    first = kinematics.link_frames_by_component(arm, q)
    again = kinematics.link_frames_by_component(arm, q.copy())  # equal angles, another array
    assert again[0] is first[0] and again[1] is first[1]
    for kept, fresh in zip(again, kinematics._frames(arm, q)):
        np.testing.assert_array_equal(kept, fresh)
        assert not kept.flags.writeable
    other = kinematics.link_frames_by_component(longer, q)  # the same angles, another robot
    np.testing.assert_array_equal(other[1], kinematics._frames(longer, q)[1])
    assert not np.allclose(other[1], first[1])
    nudged = q.copy()
    nudged[7, 1] = np.nextafter(nudged[7, 1], 2.0)
    moved = kinematics.link_frames_by_component(arm, nudged)
    assert moved[0] is not first[0]
    np.testing.assert_array_equal(moved[0], kinematics._frames(arm, nudged)[0])
    big = rng.uniform(-1, 1, (20_000, 3))  # 5.9 MB of frames each: the budget holds 2
    for shift in range(8):
        kinematics.link_frames_by_component(arm, big + shift)
    assert 0 < kinematics._MEMO._bytes <= kinematics.FRAMES_KEPT_BYTES
    assert kinematics._MEMO._bytes == sum(kinematics._nbytes(frames) for frames in kinematics._MEMO._items.values())


@pytest.mark.skipif(kinematics.EXTENSION is None,
                    reason="the compiled chain workbench.model._chain is not built (pip install -e . needs a C compiler)")
def test_the_compiled_link_frames_are_the_numpy_ones():
    """_chain.c and the numpy rows give the same frames to 1e-14, for the arm, the machine and a
    chain with its joint origins turned about arbitrary axes and a tilted base, at 1 sample, a
    count that is not a whole number of the C code's tiles, and a thousand; lengths that do not
    fit are refused by name."""
    from test_spatial_dynamics import awkward_machine

    from workbench.model.robot import load_machine

    rng = np.random.default_rng(47)
    for chain in (robot(), load_machine(), awkward_machine()):
        n = len(chain.links)
        for count in (1, 17, 1000):
            q = rng.uniform(-4, 4, (count, n))
            compiled, reference = kinematics._compiled_frames(chain, q), kinematics._numpy_frames(chain, q)
            for mine, theirs in zip(compiled, reference):
                assert mine.shape == theirs.shape
                np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-14)
    q = np.zeros((4, 3))
    rots, origins = np.empty((3, 3, 3, 4)), np.empty((3, 3, 3))  # origins one sample short
    parts = [np.ascontiguousarray(m) for m in zip(*(link.turn_parts for link in robot().links))]
    shift = np.array([link.origin_translation for link in robot().links])
    base = robot().base_to_first
    with pytest.raises(ValueError, match="org"):
        kinematics.EXTENSION.link_frames(base[:3, :3].copy(), base[:3, 3].copy(), *parts, shift, q.T.copy(), rots,
                                         origins)
