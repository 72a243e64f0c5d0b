"""The start of phase 2: a strictly feasible x (m,) of the rows ``A x ≤ c`` (x = b[1:N]/β).

Scale a smooth profile (or the warm start, pulled towards it) down until every
row holds strictly. Every row but the torque (and pressure) rows holds strictly
as b → 0 (jerk rows too: gap is homogeneous of degree −½ in b, so its tangent
plane's value at 0 is 1.5·gap_ref > 0); torque rows hold there iff |g| < τ̄.
When that shortcut fails, a phase-1 barrier method minimises the largest row
violation t over (x, t) (Newton matrix banded plus one dense row/column, solved
by a Schur complement); a lower bound t* > 0 proves infeasibility. When t* is at
most ``relax`` (no strict interior, to within rounding), the rows are loosened by
``relax`` beyond the least violation found, as the reference back end's
feasibility tolerance does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.linalg import LinAlgError

from workbench.planner.banded_backend.linalg import dot, factor, solve
from workbench.planner.banded_backend.objective import Objective
from workbench.planner.banded_backend.rows import Rows
from workbench.planner.banded_backend.settings import DEFAULT, Settings
from workbench.planner.problem import PlanningProblem


@dataclass(frozen=True)
class Start:
    """Where phase 2 starts, or why it cannot.

    Attributes:
        x: (m,) a strictly feasible point of ``rows``, or None if none was found.
        rows: the rows to solve with: the ones given, or those relaxed by ``relax`` if they
            have no strict interior.
        steps: Newton steps of phase 1 (0 if it did not run).
        infeasible: True if phase 1 proved that no x satisfies the rows.
        note: what was done to find x (empty for a plain scaled profile).
    """

    x: npt.NDArray[np.float64] | None
    rows: Rows
    steps: int
    infeasible: bool
    note: str


@dataclass(frozen=True)
class PhaseOne:
    """How phase 1 ended.

    Attributes:
        x: (m,) a strictly feasible point, or None.
        steps: Newton steps.
        lower: lower bound on the least possible largest row violation t* (of the rows'
            normalised bounds); −inf if the iterations gave up.
        least: t at the end; +inf if the iterations gave up.
    """

    x: npt.NDArray[np.float64] | None
    steps: int
    lower: float
    least: float


def cold_profiles(problem: PlanningProblem, cap: npt.NDArray[np.float64]) -> list[npt.NDArray[np.float64]]:
    """Smooth positive shapes (m,) to scale into the rows: typical x̄ times sinᵖ(πs).

    p = 1 starts from rest at constant acceleration; p = 4/3 at constant jerk
    (ṡ² ∝ s^{4/3}), which the jerk rows at both ends favour. Smooth, because a
    scaled-down kinked profile has large jerk at the kinks.
    """
    shape, typical = np.sin(np.pi * problem.s[1:-1]), float(np.median(cap))
    return [typical * shape**p for p in (1.0, 4 / 3, 2.0)]


def scaled_into(rows: Rows, x: npt.NDArray[np.float64], shrink: float) -> npt.NDArray[np.float64] | None:
    """θ·x with θ = ``shrink`` × the largest θ ≤ 1/shrink keeping every row strict, or None.

    Needs every row with A x > 0 to have c > 0 (true when the rows hold strictly at x → 0).
    """
    ax = rows.ax(x)
    grow = ax > 0
    rhs = rows.rhs
    if np.any((rhs < 0) & ~grow) or np.any((rhs <= 0) & grow):
        return None
    room = np.divide(rhs, ax, out=np.full(len(rhs), np.inf), where=grow)
    theta = min(1.0 / shrink, float(room.min()))
    out = shrink * theta * x
    return out if rows.slack(out).min() > 0 and out.min() > 0 else None


def phase_one(rows: Rows, x: npt.NDArray[np.float64], settings: Settings = DEFAULT) -> PhaseOne:
    """A strictly feasible x by minimising the largest row violation t over (x, t), from x (m,).

    Barrier method on ``ρ t − Σ log(c + t − A x)``, ρ growing tenfold; the Newton
    matrix is the banded Aᵀ D A plus one dense row and column for t, solved by a
    Schur complement. At the centre for ρ, t − K/ρ ≤ t* ≤ t. It stops when t < 0
    (found), when t − K/ρ > ``relax`` (infeasible beyond the relaxation the caller
    may apply) or when K/ρ < ``feas_tol`` (t* is known: no interior).
    """
    k = len(rows.rhs)
    t = float(np.max(-rows.slack(x))) + 1.0
    rho = 1.0
    steps = 0

    def barrier(x_, t_):
        s_ = rows.slack(x_) + t_
        return np.inf if np.any(s_ <= 0) else rho * t_ - float(np.log(s_).sum())

    while steps < settings.max_phase_one:
        for _ in range(settings.phase_one_centring):  # centring at this ρ
            s = rows.slack(x) + t
            w = 1 / s
            gx, gt = rows.rmatvec(w), rho - w.sum()
            hxx = rows.gram(w**2)
            hxt = -rows.rmatvec(w**2)
            try:
                fac = factor(hxx, settings)
            except LinAlgError:
                return PhaseOne(None, steps, -np.inf, np.inf)
            y = solve(fac, np.stack([gx, hxt], axis=1))
            schur = float((w**2).sum()) - dot(hxt, y[:, 1])
            dt = -(gt - dot(hxt, y[:, 0])) / schur
            dx = -y[:, 0] - y[:, 1] * dt
            slope = dot(gx, dx) + gt * dt
            steps += 1
            if -slope / 2 < settings.phase_one_decrement:
                break
            alpha, phi = 1.0, barrier(x, t)
            while (
                barrier(x + alpha * dx, t + alpha * dt) > phi + settings.armijo * alpha * slope
                and alpha > settings.phase_one_alpha_min
            ):
                alpha /= 2
            x, t = x + alpha * dx, t + alpha * dt
            if t < 0:
                return PhaseOne(x, steps, -np.inf, t)
        if t - k / rho > settings.relax or k / rho < settings.feas_tol:
            return PhaseOne(None, steps, t - k / rho, t)
        rho *= 10
    return PhaseOne(None, steps, -np.inf, np.inf)


def start(
    obj: Objective,
    rows: Rows,
    profiles: list[npt.NDArray[np.float64]],
    warm: npt.NDArray[np.float64] | None,
    settings: Settings = DEFAULT,
) -> Start:
    """A strictly feasible x: the warm start ``warm`` (x-space, (m,)) pulled in, a scaled cold
    profile (of :func:`cold_profiles`), or phase 1's point."""
    shapes = profiles[1:2] if warm is not None else profiles  # a warm start mixes in only a little
    scaled = [x for x in (scaled_into(rows, p, settings.cold_shrink) for p in shapes) if x is not None]
    steps, note = 0, ""
    cold: npt.NDArray[np.float64] | None
    if scaled:
        cold = scaled[0] if len(scaled) == 1 else min(scaled, key=obj.value)  # the scaled profile of least cost
    else:  # some row fails at b → 0 (|g| ≥ τ̄ somewhere): search for an interior point
        found = phase_one(rows, profiles[0], settings)
        steps = found.steps
        if found.x is None and found.lower <= settings.relax and found.least < 2 * settings.relax:
            # Feasible only to within rounding (no interior): loosen the rows a hair, as the
            # reference's feasibility tolerance does, by ``relax`` beyond the least violation
            # found (so they have an interior of that width), and search again.
            by = settings.relax + max(found.least, 0.0)
            rows = rows.relaxed(by)
            found = phase_one(rows, profiles[0], settings)
            steps += found.steps
            note = f"no strict interior: rows relaxed by {by:.2g} of their bounds"
        cold = found.x
        if cold is None:
            if found.lower > 0:
                why = f"infeasible: some row is violated by at least {found.lower:.2g} of its bound"
                return Start(None, rows, steps, True, why)
            return Start(None, rows, steps, False, "phase 1 found no strictly feasible point")
        note = note or "phase 1 found a strictly feasible point"
    if warm is None:
        return Start(cold, rows, steps, False, note)
    # Mix in the cold point with the smallest weight that keeps every row strict (rows are linear).
    over = -rows.slack(warm)  # ≥ 0 where the warm start is on or beyond a row's boundary
    inside = rows.slack(cold)
    bad = over >= 0
    least = float(np.max(over[bad] / (over[bad] + inside[bad]))) if bad.any() else 0.0
    omega = least + (1 - least) * settings.warm_pull
    mixed = (1 - omega) * warm + omega * cold
    if not (np.all(np.isfinite(mixed)) and rows.slack(mixed).min() > 0):  # a NaN or rounding: start cold
        return Start(cold, rows, steps, False, note)
    return Start(mixed, rows, steps, False, note)
