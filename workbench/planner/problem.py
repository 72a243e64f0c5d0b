"""The discretised time–energy problem (SPEC §2) as plain numpy data.

:class:`PlanningProblem` holds everything a back end needs: the grid, the
velocity bound, the acceleration, torque and energy rows at segment midpoints,
the jerk rows and the weight η₁. :class:`JerkModel` is the convex stand-in for
the jerk constraint that the jerk loop hands to a back end on each pass.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from workbench.limits import JerkRows, MidpointRows, VelocityBound, segment_durations


@dataclass(frozen=True)
class PlanningProblem:
    """One path's convex problem in b = ṡ² (N+1 grid values, b⁰ = b^N = 0).

    Attributes:
        s: (N+1,) grid.
        velocity: ``b ≤ b_max``.
        acceleration: joint acceleration rows at midpoints (rad/s²).
        torque: torque rows at midpoints (N·m), or None when torque is ignored.
        energy: torque rows whose square, over the effort limits, is the energy
            integrand (τ, or τ − g when gravity is compensated).
        effort: (n,) τ̄ normalising the energy (N·m).
        jerk: the jerk rows, or None for a jerk-free plan.
        eta: time weight η₁ ∈ [0, 1].
    """

    s: npt.NDArray[np.float64]
    velocity: VelocityBound
    acceleration: MidpointRows
    torque: MidpointRows | None
    energy: MidpointRows
    effort: npt.NDArray[np.float64]
    jerk: JerkRows | None
    eta: float

    @property
    def ds(self) -> npt.NDArray[np.float64]:
        return np.diff(self.s)

    @property
    def n_segments(self) -> int:
        return len(self.s) - 1

    def split(self, b: npt.NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s̈ (N,), mid ṡ² (N,) and durations Δt (N,) for b (N+1,)."""
        return np.diff(b) / (2 * self.ds), (b[1:] + b[:-1]) / 2, segment_durations(b, self.ds)

    def time_and_energy(self, b: npt.NDArray[np.float64]) -> tuple[float, float]:
        """Duration T (s) and energy E = ∫ Σ (τ_i/τ̄_i)² dt (s) of a solution b (N+1,)."""
        a, b_mid, dt = self.split(b)
        tau = self.energy.evaluate(a, b_mid) / self.effort
        return float(dt.sum()), float(((tau**2).sum(axis=1) * dt).sum())

    def objective(self, b: npt.NDArray[np.float64]) -> float:
        """η₁ T + (1 − η₁) E (eq. 25)."""
        t, e = self.time_and_energy(b)
        return self.eta * t + (1 - self.eta) * e


@dataclass(frozen=True)
class JerkModel:
    """Convex jerk rows ``|Δq̈_r| ≤ j · (gap_ref + G (b − b_ref))_r`` (r = 0 … N).

    The time between neighbouring midpoints, ``gap(b)``, is convex in b, so its
    linearisation ``gap_ref + G (b − b_ref)`` lies below it: a b that satisfies
    these rows satisfies the true discrete jerk limit (convex–concave procedure).
    With G = 0 it is the paper's one-pass rule, √b frozen at ``b_ref``.

    Attributes:
        rows: the jerk rows (acceleration rows and limits).
        gap_ref: (N+1,) time between midpoints at ``b_ref`` (s).
        bands: (N+1, 3) d gap_r / d(b^{r−1}, b^r, b^{r+1}) at ``b_ref`` (s³; a gap
            couples neighbouring grid values only). :attr:`gradient` is the same as a matrix.
        b_ref: (N+1,) the linearisation point.
        scale: (N+1, n) factor ≤ 1 on each row's jerk limit (tightened where the
            time-domain check found the limit exceeded).
    """

    rows: JerkRows
    gap_ref: npt.NDArray[np.float64]
    bands: npt.NDArray[np.float64]
    b_ref: npt.NDArray[np.float64]
    scale: npt.NDArray[np.float64]

    @cached_property
    def gradient(self) -> sp.csr_matrix:
        """(N+1, N+1) sparse d gap / d b at ``b_ref`` (tridiagonal)."""
        lower, diag, upper = self.bands.T
        return sp.diags([lower[1:], diag, upper[:-1]], [-1, 0, 1], format="csr")

    def linearised_gap(self, b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """(N+1,) ``gap_ref + G (b − b_ref)`` (s)."""
        step = np.concatenate([[0.0], b - self.b_ref, [0.0]])
        return self.gap_ref + self.bands[:, 0] * step[:-2] + self.bands[:, 1] * step[1:-1] + self.bands[:, 2] * step[2:]

    def slack_of_linearisation(self, b: npt.NDArray[np.float64], ds: npt.NDArray[np.float64]) -> float:
        """How much tighter these rows are than the true discrete jerk limit at b (N+1,): the
        largest ``(gap(b) − linearised gap(b)) / gap(b)`` over the rows (≥ 0, gap being convex).

        Small means b is nearly a fixed point of the jerk loop: linearising again at b
        would loosen no row by more than this fraction. It is a heuristic for what
        another pass could gain, not a bound (the tests check it over-estimates it).
        """
        gap = JerkRows.gap(segment_durations(b, ds))
        return float(np.max((gap - self.linearised_gap(b)) / gap))

    @classmethod
    def linearised(cls, rows: JerkRows, b_ref, ds, scale, frozen: bool = False) -> JerkModel:
        """Linearise the midpoint gaps at ``b_ref`` (N+1,); ``frozen`` drops the gradient."""
        n = len(ds)
        gap = JerkRows.gap(segment_durations(b_ref, ds))
        bands = np.zeros((n + 1, 3))
        if not frozen:
            root = np.sqrt(np.maximum(b_ref, 0.0))
            pair = (root[:-1] + root[1:]) ** 2
            with np.errstate(divide="ignore", invalid="ignore"):
                d_left = np.where(root[:-1] > 0, -ds / (pair * root[:-1]), 0.0)  # dΔtⁿ/dbⁿ
                d_right = np.where(root[1:] > 0, -ds / (pair * root[1:]), 0.0)  # dΔtⁿ/dbⁿ⁺¹
            # gap_r = (Δt_{r−1} + Δt_r)/2 with Δt_{−1} = Δt_N = 0.
            bands[1:, 0] = d_left / 2
            bands[1:, 1] += d_right / 2
            bands[:-1, 1] += d_left / 2
            bands[:-1, 2] = d_right / 2
        return cls(rows, gap, bands, b_ref, scale)


@dataclass(frozen=True)
class SolveResult:
    """One convex solve.

    Attributes:
        b: (N+1,) ṡ² on the grid (1/s²), or None if the solver found no solution.
        status: "optimal", "inaccurate", "infeasible" or "failed".
        iterations: interior-point iterations.
        seconds: wall time of build and solve.
        message: the solver's own status text.
    """

    b: np.ndarray | None
    status: str
    iterations: int
    seconds: float
    message: str
