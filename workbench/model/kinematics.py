"""Forward kinematics of the chain and bucket-tip inverse kinematics.

Task coordinates are ``(x, z, pitch)``: the bucket-tip position in the arm's
plane of ``base_link`` (x forward, z up, metres) and the bucket pitch, the
angle of the bucket's x axis (joint → teeth) above the horizontal (radians);
the machine's (:func:`machine_tip_pose`) are ``(x, y, z, pitch)``, the pitch in
the swung plane.
:func:`link_frames` and :func:`bucket_point` take any chain, the four-joint
machine of :func:`~workbench.model.robot.load_machine` too (3D positions in
``base_link``); the task coordinates, :class:`PlanarArm` and the IK are the
planar arm's (the swing at 0).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from workbench.model.memo import LruCache
from workbench.model.robot import Link, RobotDescriptionError, RobotModel

try:
    import workbench.model._chain as EXTENSION
except ImportError:  # not built (installed without a C compiler): the chain runs in numpy
    EXTENSION = None
"""The compiled chain (``_chain.c``: link frames and Newton–Euler), or None if it is not built."""

COMPILED = EXTENSION is not None and os.environ.get("WORKBENCH_KERNEL", "").strip().lower() != "numpy"
"""Whether the link frames here and :meth:`~workbench.model.spatial_dynamics.SpatialDynamics.inverse_dynamics`
run in C: built, and not switched off by ``WORKBENCH_KERNEL=numpy`` (read at import, as for the
banded back end's kernel)."""


def link_frames(robot: RobotModel, q: npt.NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (K, n, 3, 3) and origins (K, n, 3) of every moving link for q (K, n)."""
    rots, origins = link_frames_by_component(robot, q)
    return rots.transpose(3, 0, 1, 2), origins.transpose(2, 0, 1)


FRAMES_KEPT_BYTES = 16 * 2**20
"""Most bytes of link frames kept for joint-angle sets met again (:func:`link_frames_by_component`)."""


def _nbytes(entry: tuple[np.ndarray, np.ndarray]) -> int:
    return sum(a.nbytes for a in entry)


_MEMO: LruCache[tuple[np.ndarray, np.ndarray]] = LruCache(1024, FRAMES_KEPT_BYTES, _nbytes)
"""The link frames of recent (robot, q), by the robot's key and q's shape and bytes. A plan asks for the same
samples' frames several times (the dynamics, the gravity torque, the tip pose, the hydraulics), and for the
dense path's too (the clearance); the arrays handed out are read-only, as they are shared."""


def link_frames_by_component(robot: RobotModel, q: npt.NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`link_frames` component-major: rotations (n, 3, 3, K) and origins (n, 3, K) for q (K, n),
    read-only (the last few are kept, see :data:`_MEMO`).

    Whole-row arithmetic over the K samples: numpy's stacked 3×3 products cost about a
    microsecond per matrix, many times this.
    """
    q = np.atleast_2d(np.asarray(q, float))
    if q.shape[1] != len(robot.links):
        raise ValueError(f"q needs one column for each of the arm's {len(robot.links)} joints, got {q.shape[1]}")
    q = np.ascontiguousarray(q)
    key = (robot.key, q.shape, hashlib.blake2b(q.data, digest_size=16).digest())
    return _MEMO.get(key, lambda: _read_only(_frames(robot, q)))


def _read_only(frames: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    for a in frames:
        a.flags.writeable = False
    return frames


def _frames(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The frames of :func:`link_frames_by_component`, computed (in C when :data:`COMPILED`)."""
    return (_compiled_frames if COMPILED else _numpy_frames)(robot, q)


def _numpy_frames(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_frames` in numpy, on whole rows of K samples: the reference of the compiled form."""
    k, n = q.shape
    rots, origins = np.empty((n, 3, 3, k)), np.empty((n, 3, k))
    # constant until the first joint
    rot = np.broadcast_to(robot.base_to_first[:3, :3, None], (3, 3, k))
    pos = np.broadcast_to(robot.base_to_first[:3, 3, None], (3, k))
    for i, link in enumerate(robot.links):
        t = link.origin_translation
        pos = origins[i] = pos + rot[:, 0] * t[0] + rot[:, 1] * t[1] + rot[:, 2] * t[2]
        fixed, sine, versine = link.turn_parts
        turn = fixed[:, :, None] + sine[:, :, None] * np.sin(q[:, i]) + versine[:, :, None] * (1 - np.cos(q[:, i]))
        rot = rots[i] = rot[:, :1] * turn[0] + rot[:, 1:2] * turn[1] + rot[:, 2:] * turn[2]
    return rots, origins


def _compiled_frames(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_numpy_frames` in C (``_chain.c``, one sample at a time): the same arguments and result."""
    assert EXTENSION is not None, "used only when built"
    k, n = q.shape
    rots, origins = np.empty((n, 3, 3, k)), np.empty((n, 3, k))
    fixed, sine, versine = (np.ascontiguousarray(m) for m in zip(*(link.turn_parts for link in robot.links)))
    shift = np.array([link.origin_translation for link in robot.links], float)
    base = robot.base_to_first
    EXTENSION.link_frames(np.ascontiguousarray(base[:3, :3]), np.ascontiguousarray(base[:3, 3]), fixed, sine, versine,
                          shift, np.ascontiguousarray(q.T), rots, origins)
    return rots, origins


def bucket_point(robot: RobotModel, q: npt.NDArray[np.float64], point: npt.NDArray[np.float64]) -> np.ndarray:
    """World position (K, 3) of a point (3,) fixed in the bucket frame, for q (K, n)."""
    rots, poss = link_frames(robot, q)
    return poss[:, -1] + rots[:, -1] @ point


def tip_pose(robot: RobotModel, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Bucket-tip task coordinates ``(x, z, pitch)`` for q (K, n): shape (K, 3)."""
    rots, poss = link_frames(robot, q)
    tip = poss[:, -1] + rots[:, -1] @ robot.tip
    pitch = np.arctan2(rots[:, -1, 2, 0], rots[:, -1, 0, 0])
    return np.stack([tip[:, 0], tip[:, 2], pitch], axis=1)


def machine_tip_pose(robot: RobotModel, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Bucket-tip pose ``(x, y, z, pitch)`` (K, 4) of the four-joint machine for q (K, 4).

    The pitch is the bucket x axis's angle above the horizontal in the swung arm's plane (its
    horizontal part along the swing direction (cos q₀, sin q₀)), so at swing 0 it is
    :func:`tip_pose`'s.
    """
    q = np.atleast_2d(np.asarray(q, float))
    rots, poss = link_frames(robot, q)
    tip = poss[:, -1] + rots[:, -1] @ robot.tip
    axis = rots[:, -1, :, 0]
    forward = axis[:, 0] * np.cos(q[:, 0]) + axis[:, 1] * np.sin(q[:, 0])
    return np.column_stack([tip, np.arctan2(axis[:, 2], forward)])


def _planar_angle(rotation: npt.NDArray[np.float64]) -> float:
    """Angle (rad) in the x–z plane of a (3, 3) rotation about y: x + i·z turns by e^{iφ}.

    Raises:
        RobotDescriptionError: the rotation is not about y (the arm must stay in its plane).
    """
    r = rotation
    if max(abs(r[1, 0]), abs(r[0, 1]), abs(r[1, 2]), abs(r[2, 1]), abs(r[1, 1] - 1.0)) > 1e-9:
        raise RobotDescriptionError("the arm must move in the x-z plane (rotations about y only)")
    return float(np.arctan2(r[2, 0], r[0, 0]))


def _joint_sign(link: Link) -> float:
    """σ = +1 if the joint axis is (0, −1, 0), −1 if (0, 1, 0): the planar angle grows by σ·q.

    Raises:
        RobotDescriptionError: the axis is not ±y.
    """
    if not np.allclose(np.abs(link.axis), [0, 1, 0]):
        raise RobotDescriptionError(f"joint axis of {link.name} must be ±y, is {link.axis}")
    return float(-np.sign(link.axis[1]))


@dataclass(frozen=True)
class PlanarArm:
    """The chain reduced to the arm's plane, as the analytic IK needs it.

    Absolute link angles are ``φ0 = θ0 + σ0 q0``, ``φi = φ(i-1) + βi + σi qi``;
    the tip is ``p0 + Σ R(φi) vi``.

    Attributes:
        pivot: (2,) boom pivot (x, z) in the base frame (m).
        theta0: planar angle of the boom frame at q = 0 (rad).
        offsets: (3,) βi, planar angle of each joint origin (β0 = 0) (rad).
        signs: (3,) σi, +1 where the axis is 0 -1 0, −1 where it is 0 1 0.
        vectors: (3, 2) planar vector from each joint to the next joint or the tip (m).
    """

    pivot: npt.NDArray[np.float64]
    theta0: float
    offsets: npt.NDArray[np.float64]
    signs: npt.NDArray[np.float64]
    vectors: npt.NDArray[np.float64]

    @classmethod
    def from_robot(cls, robot: RobotModel) -> PlanarArm:
        """The planar reduction of ``robot`` (cached per robot: IK, paths and dynamics ask often)."""
        return _PLANAR_ARMS.get(robot.key, lambda: cls._reduced(robot))

    @classmethod
    def _reduced(cls, robot: RobotModel) -> PlanarArm:
        first = robot.links[0]
        at_base = np.allclose(first.origin_translation, 0, atol=1e-9) and np.allclose(first.origin_rotation, np.eye(3), atol=1e-9)
        if not at_base:
            raise RobotDescriptionError("the first joint's origin must be folded into base_to_first")
        signs = [_joint_sign(link) for link in robot.links]
        ends = [link.origin_translation for link in robot.links[1:]] + [robot.tip]
        if any(abs(e[1]) > 1e-9 for e in ends):
            raise RobotDescriptionError("joint origins and the tip must lie in the x-z plane")
        offsets = [0.0] + [_planar_angle(link.origin_rotation) for link in robot.links[1:]]
        arm = cls(
            pivot=robot.base_to_first[[0, 2], 3].copy(),
            theta0=_planar_angle(robot.base_to_first[:3, :3]),
            offsets=np.array(offsets),
            signs=np.array(signs),
            vectors=np.array([[e[0], e[2]] for e in ends]),
        )
        for array in (arm.pivot, arm.offsets, arm.signs, arm.vectors):
            array.flags.writeable = False  # shared by every caller
        return arm


_PLANAR_ARMS: LruCache[PlanarArm] = LruCache(16)
"""Each robot's planar reduction, by its key."""


@dataclass(frozen=True)
class IKResult:
    """Inverse kinematics of K targets.

    Attributes:
        q: (K, 3) joint angles (rad), NaN where ``ok`` is False.
        ok: (K,) target reachable within the joint position limits.
        reasons: (K,) empty where ok, else why the target cannot be reached.
    """

    q: npt.NDArray[np.float64]
    ok: npt.NDArray[np.bool_]
    reasons: list[str]


def _rot2(phi: np.ndarray, v: np.ndarray) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)


def _wrap_into(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Shift angles by multiples of 2π so they land at or above the lower limit."""
    centre = (lower + upper) / 2
    return centre + (q - centre + np.pi) % (2 * np.pi) - np.pi


def inverse_kinematics(robot: RobotModel, targets: npt.NDArray[np.float64], elbow: int | None = None) -> IKResult:
    """Joint angles putting the bucket tip at ``targets`` (K, 3) of ``(x, z, pitch)``.

    Args:
        robot: the arm.
        targets: (K, 3) task coordinates (m, m, rad).
        elbow: branch of the boom–arm triangle, −1 (arm folded under the boom, the
            excavator's usual pose) or +1; None tries −1 then +1 per target.

    Returns:
        An :class:`IKResult`; unreachable targets carry a reason naming the joint
        and limit or the reach they need.
    """
    arm = PlanarArm.from_robot(robot)
    targets = np.atleast_2d(np.asarray(targets, float))
    lim = robot.limits
    pitch = targets[:, 2]
    wrist = targets[:, :2] - _rot2(pitch, arm.vectors[2])
    r = wrist - arm.pivot
    dist = np.hypot(r[:, 0], r[:, 1])
    l1, l2 = np.linalg.norm(arm.vectors[:2], axis=1)
    d0, d1 = np.arctan2(arm.vectors[:2, 1], arm.vectors[:2, 0])
    cos_g = (dist**2 - l1**2 - l2**2) / (2 * l1 * l2)
    reach_ok = np.abs(cos_g) <= 1.0
    branches = [elbow] if elbow is not None else [-1, 1]
    best_q = np.full((len(targets), 3), np.nan)
    best_ok = np.zeros(len(targets), bool)
    reasons = [""] * len(targets)
    refused = np.zeros(len(targets), bool)  # a branch gave a reason
    for branch in branches:
        gamma = branch * np.arccos(np.clip(cos_g, -1, 1))
        psi1 = np.arctan2(r[:, 1], r[:, 0]) - np.arctan2(l2 * np.sin(gamma), l1 + l2 * np.cos(gamma))
        phi0 = psi1 - d0
        phi1 = psi1 + gamma - d1
        q = np.stack(
            [
                (phi0 - arm.theta0) / arm.signs[0],
                (phi1 - phi0 - arm.offsets[1]) / arm.signs[1],
                (pitch - phi1 - arm.offsets[2]) / arm.signs[2],
            ],
            axis=1,
        )
        q = _wrap_into(q, lim.lower, lim.upper)
        within = (q >= lim.lower - 1e-9) & (q <= lim.upper + 1e-9)
        ok = reach_ok & within.all(axis=1)
        take = ok & ~best_ok
        best_q[take] = q[take]
        best_ok |= ok
        for k in np.flatnonzero(~best_ok & reach_ok):
            if not reasons[k]:
                j = int(np.flatnonzero(~within[k])[0])
                reasons[k] = (
                    f"needs {robot.joint_names[j]} = {np.degrees(q[k, j]):.2f}° outside "
                    f"[{np.degrees(lim.lower[j]):.2f}°, {np.degrees(lim.upper[j]):.2f}°]"
                )
                refused[k] = True
    for k in np.flatnonzero(~reach_ok):
        reasons[k] = (
            f"out of reach: the bucket joint would be {dist[k]:.3f} m from the boom pivot, "
            f"the arm reaches {abs(l1 - l2):.3f}–{l1 + l2:.3f} m"
        )
    for k in np.flatnonzero(best_ok & refused):  # the other branch reached it
        reasons[k] = ""
    return IKResult(q=best_q, ok=best_ok, reasons=reasons)
