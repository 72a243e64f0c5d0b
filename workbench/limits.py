"""Limits as per-grid coefficients in the planner's variables b = ṡ², a = s̈.

Grid: ``0 = s⁰ < … < s^N = 1``; ``b`` lives on the N+1 grid points, ``a`` is
constant on each of the N segments, and rows that involve ``a`` are evaluated
at segment midpoints with ``b_mid = (bⁿ + bⁿ⁺¹)/2``. Nothing here imports a
solver: these are numpy arrays the back ends turn into constraints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from workbench.dynamics import Gravity, PathDynamics


@dataclass(frozen=True)
class VelocityBound:
    """Joint velocity limits as ``bⁿ ≤ b_max[n]`` (eq. 15).

    Attributes:
        b_max: (N+1,) largest ṡ² at each grid point (1/s²); inf where q' = 0.
    """

    b_max: npt.NDArray[np.float64]


@dataclass(frozen=True)
class MidpointRows:
    """Per-joint rows ``|a_coef·aⁿ + b_coef·b_midⁿ + offset| ≤ bound`` on every segment.

    Attributes:
        a_coef: (N, n) coefficient of the segment's s̈.
        b_coef: (N, n) coefficient of the segment's mid ṡ².
        offset: (N, n) constant term.
        bound: (n,) limit per joint, in the rows' unit.
    """

    a_coef: npt.NDArray[np.float64]
    b_coef: npt.NDArray[np.float64]
    offset: npt.NDArray[np.float64]
    bound: npt.NDArray[np.float64]

    def evaluate(self, a: npt.NDArray[np.float64], b_mid: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Row values (N, n) for s̈ (N,) and mid ṡ² (N,)."""
        return self.a_coef * a[:, None] + self.b_coef * b_mid[:, None] + self.offset


def velocity_bound(dq: npt.NDArray[np.float64], velocity: npt.NDArray[np.float64]) -> VelocityBound:
    """``q_i'² b ≤ q̇_i,max²`` for q' (N+1, n) on the grid and limits (n,) in rad/s."""
    with np.errstate(divide="ignore"):
        return VelocityBound(b_max=np.min((velocity / np.abs(dq)) ** 2, axis=1))


def acceleration_rows(dq_mid: npt.NDArray[np.float64], ddq_mid: npt.NDArray[np.float64], acceleration) -> MidpointRows:
    """Joint acceleration ``q' a + q'' b`` (eq. 16) from q', q'' (N, n) at midpoints."""
    return MidpointRows(dq_mid, ddq_mid, np.zeros_like(dq_mid), np.asarray(acceleration, float))


def torque_rows(dyn_mid: PathDynamics, effort, gravity: Gravity) -> MidpointRows:
    """Torque ``m a + c b + g`` (eq. 14) at midpoints; with ``compensated`` the limit
    applies to the dynamic part ``τ − g`` (the hydraulics hold the static load)."""
    offset = dyn_mid.g if gravity == "included" else np.zeros_like(dyn_mid.g)
    return MidpointRows(dyn_mid.m, dyn_mid.c, offset, np.asarray(effort, float))


@dataclass(frozen=True)
class JerkRows:
    """Discrete joint jerk: the change of midpoint acceleration between neighbouring
    segments (and from rest at both ends) over the time between them.

    With ``q̈ⁿ`` the acceleration on segment n and ``Δtⁿ`` its duration, the N+1 rows are
    ``|q̈⁰| ≤ j Δt⁰/2``, ``|q̈ⁿ⁺¹ − q̈ⁿ| ≤ j (Δtⁿ + Δtⁿ⁺¹)/2``, ``|q̈^{N−1}| ≤ j Δt^{N−1}/2``.

    Attributes:
        acceleration: the acceleration rows it differences.
        bound: (n,) jerk limit per joint (rad/s³).
    """

    acceleration: MidpointRows
    bound: npt.NDArray[np.float64]

    @staticmethod
    def difference(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """(N+1, …) differences of (N, …) segment values padded with rest (0) at both ends."""
        pad = np.zeros((1, *x.shape[1:]))
        return np.diff(np.concatenate([pad, x, pad]), axis=0)

    @staticmethod
    def gap(dt: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """(N+1,) time between neighbouring segment midpoints for durations dt (N,)."""
        return (np.concatenate([[0.0], dt]) + np.concatenate([dt, [0.0]])) / 2

    def jerk(self, a, b_mid, dt) -> npt.NDArray[np.float64]:
        """Discrete jerk (N+1, n) of a solution: s̈ (N,), mid ṡ² (N,), durations (N,)."""
        return self.difference(self.acceleration.evaluate(a, b_mid)) / self.gap(dt)[:, None]


def segment_durations(b: npt.NDArray[np.float64], ds: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Δtⁿ = 2Δsⁿ / (√bⁿ + √bⁿ⁺¹) for b (N+1,) and Δs (N,), in seconds."""
    root = np.sqrt(np.maximum(b, 0.0))
    with np.errstate(divide="ignore"):
        return 2 * ds / (root[:-1] + root[1:])
