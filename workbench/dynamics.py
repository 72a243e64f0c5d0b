"""Vectorised inverse dynamics of the arm and the path dynamics m(s), c(s), g(s).

:class:`ArmDynamics` is recursive Newton–Euler over the URDF's inertials, with
the payload as a point mass at ``payload_point`` merged into the bucket link.
Anything with the same ``inverse_dynamics(q, qd, qdd)`` signature can stand in
for it (the tests use an energy-based formulation).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from workbench.kinematics import axis_rotation
from workbench.robot import Link, RobotModel

Gravity = Literal["included", "compensated"]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (K, 3) arrays, without np.cross's overhead."""
    out = np.empty(a.shape)
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    np.subtract(a1 * b2, a2 * b1, out=out[:, 0])
    np.subtract(a2 * b0, a0 * b2, out=out[:, 1])
    np.subtract(a0 * b1, a1 * b0, out=out[:, 2])
    return out


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]× (3, 3): rows a (K, 3) give a × v = a @ [v]× and v × a = a @ [v]×ᵀ (one matmul each)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class InverseDynamics(Protocol):
    def inverse_dynamics(
        self, q: npt.NDArray[np.float64], qd: npt.NDArray[np.float64], qdd: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """Joint torques (K, n) in N·m for positions, velocities, accelerations (K, n)."""
        ...


def with_point_mass(link: Link, mass: float, point: npt.NDArray[np.float64]) -> Link:
    """``link`` with a point mass (kg) rigidly attached at ``point`` (3,) in its frame."""
    if mass == 0.0:
        return link
    total = link.mass + mass
    com = (link.mass * link.com + mass * point) / total

    def shift(m: float, d: np.ndarray) -> np.ndarray:  # parallel-axis term
        return m * (d @ d * np.eye(3) - np.outer(d, d))

    inertia = link.inertia + shift(link.mass, link.com - com) + shift(mass, point - com)
    return Link(link.name, link.origin_rotation, link.origin_translation, link.axis, total, com, inertia)


@dataclass(frozen=True)
class ArmDynamics:
    """Recursive Newton–Euler inverse dynamics of the arm with a payload.

    Attributes:
        robot: the arm.
        payload_kg: point mass at ``payload_point`` (kg).
        with_gravity: False drops gravity (then ID(q, 0, 0) = 0).
    """

    robot: RobotModel
    payload_kg: float = 0.0
    with_gravity: bool = True

    def links(self) -> tuple[Link, ...]:
        *rest, bucket = self.robot.links
        return (*rest, with_point_mass(bucket, self.payload_kg, self.robot.payload_point))

    def inverse_dynamics(
        self, q: npt.NDArray[np.float64], qd: npt.NDArray[np.float64], qdd: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """Joint torques τ (K, n) in N·m for q, q̇, q̈ of shape (K, n) (rad, rad/s, rad/s²)."""
        q, qd, qdd = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd))
        k = len(q)
        links = self.links()
        g_first = self.robot.base_to_first[:3, :3].T @ self.robot.gravity
        omega = np.zeros((k, 3))
        alpha = np.zeros((k, 3))
        # Base acceleration −g stands in for gravity acting on every link.
        acc = np.broadcast_to(-g_first if self.with_gravity else np.zeros(3), (k, 3))
        rots, forces, moments = [], [], []
        for i, link in enumerate(links):
            rot = link.origin_rotation @ axis_rotation(link.axis, q[:, i])  # parent ← child
            rt = np.swapaxes(rot, 1, 2)
            skew_p, skew_com, skew_axis = _skew(link.origin_translation), _skew(link.com), _skew(link.axis)
            acc = np.einsum("kij,kj->ki", rt, acc + alpha @ skew_p + _cross(omega, omega @ skew_p))
            w_parent = np.einsum("kij,kj->ki", rt, omega)
            omega = w_parent + qd[:, i, None] * link.axis
            alpha = np.einsum("kij,kj->ki", rt, alpha) + qdd[:, i, None] * link.axis + qd[:, i, None] * (w_parent @ skew_axis)
            a_com = acc + alpha @ skew_com + _cross(omega, omega @ skew_com)
            rots.append(rot)
            forces.append(link.mass * a_com)
            moments.append(alpha @ link.inertia.T + _cross(omega, omega @ link.inertia.T))
        tau = np.zeros((k, len(links)))
        f_child = n_child = None  # force and moment the child link exerts, in the child's frame
        for i in reversed(range(len(links))):
            link = links[i]
            f, n = forces[i], moments[i] + forces[i] @ _skew(link.com).T
            if f_child is not None:
                f_next = np.einsum("kij,kj->ki", rots[i + 1], f_child)
                n = n + np.einsum("kij,kj->ki", rots[i + 1], n_child) + f_next @ _skew(links[i + 1].origin_translation).T
                f = f + f_next
            f_child, n_child = f, n
            tau[:, i] = n @ link.axis
        return tau


@dataclass(frozen=True)
class PathDynamics:
    """Dynamics along the path, ``τ(s) = m(s) s̈ + c(s) ṡ² + g(s)`` (eq. 5).

    Attributes:
        s: (K,) path parameter of each row.
        m: (K, n) M(q) q' (N·m per unit s̈).
        c: (K, n) M(q) q'' + C(q, q') q' (N·m per unit ṡ²).
        g: (K, n) G(q) (N·m).
    """

    s: npt.NDArray[np.float64]
    m: npt.NDArray[np.float64]
    c: npt.NDArray[np.float64]
    g: npt.NDArray[np.float64]


def path_dynamics(
    dynamics: InverseDynamics,
    s: npt.NDArray[np.float64],
    q: npt.NDArray[np.float64],
    dq: npt.NDArray[np.float64],
    ddq: npt.NDArray[np.float64],
) -> PathDynamics:
    """m, c, g at path points from inverse dynamics at (q, 0, 0), (q, 0, q') and (q, q', q'')
    (q, q', q'' are (K, n)), in one call on the three stacked."""
    zero = np.zeros_like(q)
    g, m, c = np.split(dynamics.inverse_dynamics(np.tile(q, (3, 1)), np.concatenate([zero, zero, dq]),
                                                 np.concatenate([zero, dq, ddq])), 3)
    return PathDynamics(s=np.asarray(s, float), m=m - g, c=c - g, g=g)
