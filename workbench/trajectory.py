"""From ṡ² on the grid to a timed joint trajectory on a uniform clock.

The grid times are the planner's model (s̈ constant per segment),
``Δtⁿ = 2Δsⁿ/(√bⁿ + √bⁿ⁺¹)``, except on the first and last segment: there the
arm starts (stops) from rest with zero acceleration, and a constant-jerk start
``s ∝ t³`` reaches ṡ = √b¹ after ``3Δs/√b¹``, 1.5 times the constant-acceleration
time, so those two are stretched by :data:`~workbench.limits.REST_STRETCH` (the
jerk rows measure the start and the stop over the same time). s(t) is a quintic spline through
``(tⁿ, sⁿ)`` with ṡ = s̈ = 0 at both ends, so the motion starts and stops at rest
with zero acceleration and has a continuous jerk; q(t) = q(s(t)) follows the
path exactly. Samples are taken every ``1/rate`` seconds from 0; the final rest
pose is held for samples past the end.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.interpolate import PPoly, make_interp_spline

from workbench.dynamics import InverseDynamics
from workbench.limits import REST_STRETCH, segment_durations
from workbench.path import JointPath


@dataclass(frozen=True)
class TimedTrajectory:
    """A rest-to-rest trajectory along a joint path.

    Attributes:
        path: the joint path q(s).
        s_of_t: s(t) for t ∈ [0, duration]; ``s_of_t(t, k)`` is its k-th derivative.
        grid_t: (N+1,) time at each grid point (s).
        grid_s: (N+1,) the grid.
        duration: total time T (s).
    """

    path: JointPath
    s_of_t: Callable[..., np.ndarray]
    grid_t: npt.NDArray[np.float64]
    grid_s: npt.NDArray[np.float64]
    duration: float

    def path_state(self, t: npt.NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """s, ṡ, s̈, s⃛ at times t (K,), held at rest outside [0, T]."""
        t = np.asarray(t, float)
        inside = (t >= 0) & (t <= self.duration)
        tc = np.clip(t, 0.0, self.duration)
        sd, sdd, sddd = (np.where(inside, self.s_of_t(tc, k), 0.0) for k in (1, 2, 3))
        return self._s(tc), sd, sdd, sddd

    def _s(self, t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """s at times t (K,), held at 0 before the start and 1 after the end."""
        return np.clip(self.s_of_t(np.clip(t, 0.0, self.duration)), 0.0, 1.0)

    def at(self, t: npt.NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈, q⃛ at times t (K,), each (K, n), in rad and its time derivatives."""
        s, sd, sdd, sddd = self.path_state(t)
        q, d1, d2, d3 = self.path.evaluate(s)
        sd, sdd, sddd = sd[:, None], sdd[:, None], sddd[:, None]
        qd = d1 * sd
        qdd = d1 * sdd + d2 * sd**2
        qddd = d3 * sd**3 + 3 * d2 * sd * sdd + d1 * sddd
        return q, qd, qdd, qddd

    def clock(self, rate_hz: float) -> npt.NDArray[np.float64]:
        """Sample times (K,): every 1/rate s from 0 until the first sample at or past T."""
        count = int(np.ceil(self.duration * rate_hz - 1e-9)) + 1
        return np.arange(count) / rate_hz

    def positions(self, t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """q (K, n) at times t (K,) (rad): all the time-domain check needs."""
        return self.path.spline(self._s(np.asarray(t, float)))

    def sample(self, rate_hz: float, dynamics: InverseDynamics) -> Samples:
        """Uniform samples on :meth:`clock`, with torques from the analytic derivatives."""
        t = self.clock(rate_hz)
        q, qd, qdd, qddd = self.at(t)
        return Samples(t, q, qd, qdd, qddd, dynamics.inverse_dynamics(q, qd, qdd), rate_hz)


@dataclass(frozen=True)
class Samples:
    """A trajectory on a uniform clock: rows are samples, columns joints (SI units).

    Attributes:
        t: (K,) time (s).
        q, qd, qdd, qddd: (K, n) joint angle and its first three time derivatives.
        tau: (K, n) joint torque, gravity included (N·m).
        rate_hz: samples per second.
    """

    t: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    qd: npt.NDArray[np.float64]
    qdd: npt.NDArray[np.float64]
    qddd: npt.NDArray[np.float64]
    tau: npt.NDArray[np.float64]
    rate_hz: float


def timed_trajectory(
    path: JointPath, s: npt.NDArray[np.float64], b: npt.NDArray[np.float64], smooth: bool = True
) -> TimedTrajectory:
    """Time-parameterise ``path`` from ṡ² = b (N+1,) on the grid s (N+1,).

    ``smooth`` (jerk-limited plans): the quintic reconstruction above. Otherwise the
    planner's model exactly: s̈ = aⁿ on segment n, so s(t) is piecewise quadratic
    and the acceleration jumps at grid points (its jerk is not bounded).
    """
    dt = segment_durations(b, np.diff(s))
    if smooth:
        dt[[0, -1]] *= REST_STRETCH
    grid_t = np.concatenate([[0.0], np.cumsum(dt)])
    if smooth:
        rest = [(1, 0.0), (2, 0.0)]
        s_of_t = make_interp_spline(grid_t, s, k=5, bc_type=(rest, rest))
    else:
        a = np.diff(b) / (2 * np.diff(s))
        s_of_t = PPoly(np.stack([a / 2, np.sqrt(np.maximum(b[:-1], 0.0)), s[:-1]]), grid_t)
    return TimedTrajectory(path, s_of_t, grid_t, np.asarray(s, float), float(grid_t[-1]))
