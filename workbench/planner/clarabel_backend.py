"""The reference back end: the problem as one vectorised cvxpy SOCP, solved by Clarabel.

Variables are the interior values of ``x = b/β`` and ``c ≤ √x`` (b⁰ = b^N = 0
are substituted, which keeps Clarabel off the degenerate boundary cones). The
objective ``Σ 2Δs [η₁ + (1−η₁)‖τⁿ/τ̄‖²] / (√bⁿ + √bⁿ⁺¹)`` becomes one rotated
cone per segment, ``tₙ (cₙ + cₙ₊₁) ≥ η₁ + (1−η₁)‖τⁿ/τ̄‖²``, all segments in a
single ``cp.SOC(..., axis=0)``. With the pump's energy as the measure, the cones
hold η₁ alone and the energy is a linear term over an epigraph of the pump pressure.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import scipy.sparse as sp

from workbench.planner.hydraulic_limits import MPA
from workbench.planner.limits import MidpointRows
from workbench.planner.problem import JerkModel, PlanningProblem, PowerModel, SolveResult, SolveStatus

CLARABEL_SETTINGS = {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7, "max_iter": 200,
                     # Linear-system refinement to 1e-10, looser than Clarabel's 1e-13 relative, 1e-12 absolute:
                     # with those, the truck-loading-no-dig cycle's linearised passes at grid 1000 stalled
                     # (InsufficientProgress, the primal residual rising to 7e-4); with these they solve.
                     "iterative_refinement_reltol": 1e-10, "iterative_refinement_abstol": 1e-10}
CLARABEL_RETRY_SETTINGS: dict[str, float] = {}
"""What a solve that stalls with :data:`CLARABEL_SETTINGS` is tried again with: Clarabel's own defaults,
with which the linearised passes that stop making progress (seen at grid 1000 on the lift and on the
truck-loading-no-dig cycle) end, if only as ``optimal_inaccurate`` (the time-domain check decides)."""


def _b_maps(n: int, ds: np.ndarray, beta: float) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Sparse maps from interior x (N−1,) to s̈ (N,) and mid ṡ² (N,)."""
    embed = sp.vstack([sp.csr_matrix((1, n - 1)), sp.eye(n - 1), sp.csr_matrix((1, n - 1))])  # (N+1, N−1)
    diff = sp.diags([-np.ones(n), np.ones(n)], [0, 1], shape=(n, n + 1))
    mean = sp.diags([0.5 * np.ones(n), 0.5 * np.ones(n)], [0, 1], shape=(n, n + 1))
    return sp.csr_matrix(sp.diags(beta / (2 * ds)) @ diff @ embed), sp.csr_matrix(beta * mean @ embed)


def _row_matrix(rows: MidpointRows, to_a, to_mid, scale=None):
    """(n·N, N−1) matrix and offset of the rows over their bounds ((n,) or (N, n)), joint-major."""
    scale = np.broadcast_to(rows.bound if scale is None else scale, rows.a_coef.shape)
    blocks = [
        sp.diags(rows.a_coef[:, i] / scale[:, i]) @ to_a + sp.diags(rows.b_coef[:, i] / scale[:, i]) @ to_mid
        for i in range(rows.a_coef.shape[1])
    ]
    return sp.csr_matrix(sp.vstack(blocks)), (rows.offset / scale).T.ravel()


def _pump_energy(problem: PlanningProblem, x, to_a, to_mid, weight: float):
    """``weight`` × the pump's energy (J) as a cvxpy expression in x, and its epigraph rows.

    The energy is Σₙ V Δs (p_LS + max(0, maxᵢ Πᵢ)): ``z ≥ 0`` with ``z ≥ Πᵢ`` for every moving
    cylinder i stands for the max (MPa), and the objective's positive weight on z makes it tight.
    """
    import cvxpy as cp

    pump = problem.pump_energy
    if pump is None:
        raise ValueError("the problem has no pump-energy rows (its measure is not the pump's energy)")
    n = problem.n_segments
    z = cp.Variable(n, nonneg=True)
    rows_m, rows_o = _row_matrix(pump.inlet, to_a, to_mid)  # joint-major: row i·N + n
    moving = pump.moving.T.ravel()
    segment = np.tile(np.arange(n), pump.moving.shape[1])[moving]
    joules = weight * MPA * pump.volume * problem.ds  # J per MPa on each segment
    rows = [z[segment] >= rows_m[moving] @ x + rows_o[moving]] if moving.any() else []
    return joules @ z + float(joules.sum() * pump.margin_mpa), rows


_ONE_AT_A_TIME = threading.Lock()
"""cvxpy is not thread-safe (its maintainers, cvxpy/cvxpy#1021): one solve at a time in a process, as
the legs of a cycle may be planned in threads (:mod:`workbench.planner.cycle`)."""


def solve(
    problem: PlanningProblem,
    jerk: JerkModel | None = None,
    power: PowerModel | None = None,
    b_scale: float | None = None,
    warm_start=None,
) -> SolveResult:
    """Solve the problem (with the given convex jerk and power rows, if any) with Clarabel
    (a :class:`workbench.planner.problem.Backend`); from any thread, one solve at a time.

    ``warm_start`` is accepted for a uniform back-end signature and ignored:
    Clarabel's interior-point method has no warm start.
    """
    with _ONE_AT_A_TIME:
        return _solve(problem, jerk, power, b_scale)


def _solve(problem: PlanningProblem, jerk: JerkModel | None, power: PowerModel | None,
           b_scale: float | None) -> SolveResult:
    """:func:`solve`'s work, under its lock."""
    import cvxpy as cp  # only this back end needs cvxpy

    start = time.perf_counter()
    n = problem.n_segments
    ds = problem.ds
    finite = problem.velocity.b_max[np.isfinite(problem.velocity.b_max)]
    beta = float(b_scale or (np.median(finite) if len(finite) else 1.0))
    to_a, to_mid = _b_maps(n, ds, beta)
    x = cp.Variable(n - 1, nonneg=True)
    c = cp.Variable(n - 1, nonneg=True)
    t = cp.Variable(n, nonneg=True)
    c_full = cp.hstack([np.zeros(1), c, np.zeros(1)])
    constraints = [
        x <= np.minimum(problem.velocity.b_max[1:-1] / beta, 1e6),
        cp.SOC(x + 1, cp.vstack([2 * c, x - 1]), axis=0),  # c² ≤ x
    ]
    acc_m, acc_o = _row_matrix(problem.acceleration, to_a, to_mid)
    constraints += [cp.abs(acc_m @ x + acc_o) <= 1]
    for rows in (problem.torque, problem.pressure):
        if rows is not None:
            rows_m, rows_o = _row_matrix(rows, to_a, to_mid)
            constraints += [cp.abs(rows_m @ x + rows_o) <= 1]
    if power is not None:
        live = (power.rows.a_coef != 0) | (power.rows.b_coef != 0)  # the empty rows (still cylinders) out
        pw_m, pw_o = _row_matrix(power.rows, to_a, to_mid)
        keep = live.T.ravel()
        constraints += [pw_m[keep] @ x + pw_o[keep] <= 1]
    if jerk is not None:
        jerk_rows = jerk.rows
        limit = jerk_rows.bound * jerk.scale  # (N+1, n)
        gap_ref = jerk.gap_ref
        # Δq̈ over (j · gap_ref) per joint; the right side is the linearised gap over gap_ref.
        diff = sp.diags([np.ones(n), -np.ones(n)], [0, -1], shape=(n + 1, n))
        embed = sp.vstack([sp.csr_matrix((1, n - 1)), sp.eye(n - 1), sp.csr_matrix((1, n - 1))])
        grad = sp.diags(1 / gap_ref) @ jerk.gradient @ (beta * embed)
        rhs_const = 1 - (sp.diags(1 / gap_ref) @ jerk.gradient @ jerk.b_ref)
        rhs = grad @ x + rhs_const
        points = jerk_rows.points  # (N, n) joint acceleration at the rows' points
        for i in range(jerk_rows.bound.shape[0]):
            single = MidpointRows(
                points.a_coef[:, i : i + 1], points.b_coef[:, i : i + 1], points.offset[:, i : i + 1], np.ones(1)
            )
            m, o = _row_matrix(single, to_a, to_mid)
            lhs = sp.diags(1 / (limit[:, i] * gap_ref)) @ diff
            constraints += [cp.abs(sp.csr_matrix(lhs @ m) @ x + lhs @ np.asarray(o)) <= rhs]
    eta = problem.eta
    y = c_full[:-1] + c_full[1:]
    cone_rows = [2 * np.sqrt(eta) * np.ones((1, n))] if eta > 0 else []
    pump_cost = 0.0
    if eta < 1 and problem.pump_energy is None:
        en_m, en_o = _row_matrix(problem.energy, to_a, to_mid, scale=problem.effort)
        tau = cp.reshape(en_m @ x + en_o, (problem.effort.shape[0], n), order="C")
        cone_rows.append(2 * np.sqrt(1 - eta) * tau)
    elif eta < 1:
        pump_cost, pump_rows = _pump_energy(problem, x, to_a, to_mid, 1 - eta)
        constraints += pump_rows
    cone_rows.append(cp.reshape(t - y, (1, n), order="C"))
    constraints += [cp.SOC(t + y, cp.vstack(cone_rows), axis=0)]
    objective = cp.Minimize((2 * ds / np.sqrt(beta)) @ t + pump_cost)
    prob = cp.Problem(objective, constraints)
    try:
        try:
            prob.solve(solver=cp.CLARABEL, **CLARABEL_SETTINGS)
        except cp.error.SolverError:
            # A new problem: the failed one, solved again, failed again with the defaults too.
            prob = cp.Problem(objective, constraints)
            prob.solve(solver=cp.CLARABEL, **CLARABEL_RETRY_SETTINGS)
    except cp.error.SolverError as exc:
        return SolveResult(None, SolveStatus.FAILED, 0, time.perf_counter() - start, str(exc))
    stats = prob.solver_stats
    iterations = int(stats.num_iters or 0) if stats else 0
    status = {
        cp.OPTIMAL: SolveStatus.OPTIMAL,
        cp.OPTIMAL_INACCURATE: SolveStatus.INACCURATE,
        cp.INFEASIBLE: SolveStatus.INFEASIBLE,
        cp.INFEASIBLE_INACCURATE: SolveStatus.INFEASIBLE,
    }.get(prob.status, SolveStatus.FAILED)
    b = None
    if status in ("optimal", "inaccurate") and x.value is not None:
        b = beta * np.concatenate([[0.0], np.maximum(x.value, 0.0), [0.0]])
    return SolveResult(b, status, iterations, time.perf_counter() - start, str(prob.status))
