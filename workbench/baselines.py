"""The "manual operation" baseline: how a skilled operator drives the same path.

Model (a steady joystick): the operator holds one path speed for most of the
motion and eases in and out of it smoothly. The path speed is

    ṡ(t) = v · r(t / T_r)            while speeding up,
    ṡ(t) = v                         while cruising,
    ṡ(t) = v · r((T − t) / T_r)      while slowing down,

with the quintic smoothstep ``r(x) = 10x³ − 15x⁴ + 6x⁵`` (its first two
derivatives vanish at both ends, so acceleration and jerk start and end at 0).
An operator keeps a margin: ``v`` is the largest constant speed at which every
joint stays within ``fraction`` of its velocity, acceleration and jerk limits
while cruising, and ``T_r`` the shortest ramp that keeps the whole motion
within the same fraction. Time and energy come from the same dynamics and the
same energy measure as the optimised plans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from workbench.path import JointPath
from workbench.robot import JointLimits
from workbench.trajectory import TimedTrajectory

DEFAULT_FRACTION = 0.7  # share of each limit a careful operator uses


def _smoothstep(x: np.ndarray, k: int) -> np.ndarray:
    """k-th derivative of r(x) = 10x³ − 15x⁴ + 6x⁵ (k = 0 … 3)."""
    return [
        10 * x**3 - 15 * x**4 + 6 * x**5,
        30 * x**2 - 60 * x**3 + 30 * x**4,
        60 * x - 180 * x**2 + 120 * x**3,
        60 - 360 * x + 360 * x**2,
    ][k]


def _ramp_integral(x: np.ndarray) -> np.ndarray:
    """∫₀ˣ r(u) du."""
    return 2.5 * x**4 - 3 * x**5 + x**6


@dataclass(frozen=True)
class SteadyJoystick:
    """s(t) of the manual model; call as ``profile(t, k)`` for the k-th derivative.

    Attributes:
        speed: cruise path speed v (1/s).
        ramp_s: ramp time T_r (s).
    """

    speed: float
    ramp_s: float

    @property
    def duration(self) -> float:
        # 1 = v T_r/2 (up) + v T_c + v T_r/2 (down)  ⇒  T = 1/v + T_r
        return 1.0 / self.speed + self.ramp_s

    def __call__(self, t: npt.NDArray[np.float64], k: int = 0) -> npt.NDArray[np.float64]:
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        v, tr, total = self.speed, self.ramp_s, self.duration
        up, down = t < tr, t > total - tr
        out = np.zeros_like(t)
        x_up, x_down = t / tr, (total - t) / tr
        if k == 0:
            out[:] = v * (t - tr / 2)
            out[up] = v * tr * _ramp_integral(x_up[up])
            out[down] = 1.0 - v * tr * _ramp_integral(x_down[down])
        elif k == 1:
            out[:] = v
            out[up] = v * _smoothstep(x_up[up], 0)
            out[down] = v * _smoothstep(x_down[down], 0)
        else:
            out[up] = v * _smoothstep(x_up[up], k - 1) / tr ** (k - 1)
            out[down] = v * _smoothstep(x_down[down], k - 1) * (-1.0 / tr) ** (k - 1)
        return out


def _peak_ratio(path: JointPath, profile: SteadyJoystick, limits: JointLimits, samples: int = 4000) -> float:
    traj = TimedTrajectory(path, profile, np.array([0.0, profile.duration]), np.array([0.0, 1.0]), profile.duration)
    _, qd, qdd, qddd = traj.at(np.linspace(0.0, profile.duration, samples))
    return max(
        (np.abs(qd) / limits.velocity).max(),
        (np.abs(qdd) / limits.acceleration).max(),
        (np.abs(qddd) / limits.jerk).max(),
    )


def manual_operation(path: JointPath, limits: JointLimits, fraction: float = DEFAULT_FRACTION) -> TimedTrajectory:
    """The steady-joystick trajectory along ``path`` within ``fraction`` of ``limits``."""
    s = np.linspace(0.0, 1.0, 2001)
    _, d1, d2, d3 = path.evaluate(s)
    # Cruise: |q'| v ≤ f q̇max, |q''| v² ≤ f q̈max, |q'''| v³ ≤ f q⃛max at every s.
    with np.errstate(divide="ignore"):
        v = min(
            np.min(fraction * limits.velocity / np.abs(d1)),
            np.min(np.sqrt(fraction * limits.acceleration / np.abs(d2))),
            np.min(np.cbrt(fraction * limits.jerk / np.abs(d3))),
        )
    # Shortest ramp within the fraction, by bisection on T_r (longer ramps are gentler).
    lo, hi = 0.0, 1.0
    while _peak_ratio(path, SteadyJoystick(v, hi), limits) > fraction:
        lo, hi = hi, 2 * hi
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if _peak_ratio(path, SteadyJoystick(v, mid), limits) <= fraction else (mid, hi)
    profile = SteadyJoystick(float(v), hi)
    return TimedTrajectory(path, profile, np.array([0.0, profile.duration]), np.array([0.0, 1.0]), profile.duration)
