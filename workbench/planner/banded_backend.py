"""A fast back end: a primal–dual interior-point method on the banded problem in b = ṡ².

Same problem as :mod:`workbench.planner.clarabel_backend`, solved without a
cone reformulation. The unknowns are the interior grid values, scaled,
``x = b[1:N] / β`` (b⁰ = b^N = 0 are substituted), and the problem is

    minimise   f(x) = Σₙ 2Δsⁿ hₙ / rₙ,   hₙ = η₁ + (1−η₁)‖τⁿ/τ̄‖²,   rₙ = √bⁿ + √bⁿ⁺¹
    subject to A x ≤ c.

``f`` is convex: ``‖u‖²/r`` is jointly convex and decreasing in r > 0, uⁿ =
(√η₁, √(1−η₁) τⁿ/τ̄) is affine in (bⁿ, bⁿ⁺¹) and r is concave. Its Hessian is
assembled as a sum of squares per segment, ``(2/r) WᵀW + (h/r²)(−∇²r)`` with
``W = ∂u/∂b − u ∇rᵀ/r``, so it is positive semidefinite in floating point too.

The rows of ``A x ≤ c``, each normalised to a right side of order one:

- velocity: ``0 ≤ bᵏ ≤ min(b_max, 10⁶ β)`` (the same cap as the reference);
- acceleration and torque, two one-sided rows per joint and segment, on
  (bⁿ, bⁿ⁺¹) through s̈ = (bⁿ⁺¹ − bⁿ)/2Δs and b_mid = (bⁿ + bⁿ⁺¹)/2;
- jerk (when a :class:`JerkModel` is given), two rows per joint and grid point r:
  ``±Δq̈_r − j·scale·G_r b ≤ j·scale·(gap_ref − G b_ref)_r``, on (b^{r−1}, b^r, b^{r+1}).

Every row touches at most three neighbouring grid values and every objective
term two, so the Newton matrix ``∇²f + Aᵀ diag(λ/s) A`` is banded (bandwidth 1
without jerk rows, 2 with them) and one Newton step costs O(N):
:func:`scipy.linalg.cholesky_banded` plus two back-substitutions.

Iterations: Mehrotra's predictor (an affine step gives the centring σ) and
corrector, a merit line search on the barrier function ``f − σμ Σ log s`` for
the primal step (f is not quadratic), separate primal and dual step lengths.
All primal iterates stay strictly feasible, so the stopping test is a bound:
for any feasible y, ``f(y) ≥ f(x) − λᵀs − Σⱼ |∇f + Aᵀλ|ⱼ · max(xⱼ, x̄ⱼ − xⱼ)``
(convexity and 0 ≤ y ≤ x̄); the solve is "optimal" when that bound, or else the
duality gap λᵀs with the dual residual at rounding level (large N), is below
``GAP_TOL`` relative to f.

Start: scale a smooth profile (or the warm start, pulled towards it) down until
every row holds strictly. Every row but the torque rows holds strictly as
b → 0 (jerk rows too: gap is homogeneous of degree −½ in b, so its tangent
plane's value at 0 is 1.5·gap_ref > 0); torque rows hold there iff |g| < τ̄.
When that shortcut fails, a phase-1 barrier method minimises the largest row
violation t over (x, t) (Newton matrix banded plus one dense row/column,
solved by a Schur complement); a lower bound t* > 0 proves infeasibility.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.linalg import LinAlgError, cho_solve_banded, cholesky_banded

from workbench.limits import MidpointRows
from workbench.planner.problem import JerkModel, PlanningProblem, SolveResult

GAP_TOL = 1e-8  # "optimal": (bound on) f(x) − f* below this × |f|
INACCURATE_TOL = 1e-5  # the same for "inaccurate", when the iterations stall
MAX_ITER = 150  # Newton steps of phase 2
MAX_PHASE_ONE = 300  # Newton steps of phase 1
FEAS_TOL = 1e-9  # phase 1: accuracy to which the least possible row violation is found
RELAX = 1e-8  # rows with no strict interior are loosened by this (of their bound), cf. Clarabel's tol_feas 1e-7
X_CAP = 1e6  # upper bound on x = b/β where b_max is infinite (as in the reference)
STEP_TO_BOUNDARY = 0.99  # fraction of the step to the nearest row boundary
ARMIJO = 1e-4
COLD_SHRINK = 0.5  # cold start: this fraction of the largest feasible scaling
WARM_PULL = 0.05  # share of the cold start mixed into a warm start (beyond what feasibility needs)
MU_COLD = 100.0  # initial duality gap K·μ₀ over |f| from a cold start: start well centred
MU_WARM = 1.0  # the same from a warm start
BALANCE = 0.1  # σμ·K stays ≥ this × the dual-residual part of the gap bound
RESID_TOL = 1e-10  # dual residual ‖∇f + Aᵀλ‖∞ over ‖∇f‖∞ + ‖|A|ᵀλ‖∞ counted as zero


@dataclass(frozen=True)
class _Rows:
    """Linear rows ``A x ≤ c`` on the m = N−1 interior unknowns x, each normalised.

    Each row is a 3-wide stencil on the full grid, ``Σ_p coef[k, p] · x[start[k] + p]``
    with grid indices −1 … N+1 (x there is 0 outside the interior 1 … N−1).

    Attributes:
        start: (K,) full-grid index of each row's first stencil entry.
        coef: (K, 3) coefficients per unit x.
        rhs: (K,) right sides c.
        matrix: (K, m) the same rows as a sparse matrix.
        width: 2 if no row uses its third stencil entry (bandwidth 1), else 3.
        gram_map: (width·m, K) sparse map from row weights d to the lower band of Aᵀ diag(d) A.
        floor: (K,) True for the rows −x ≤ 0 (f is defined for x > 0 only: never relaxed).
    """

    start: npt.NDArray[np.int64]
    coef: npt.NDArray[np.float64]
    rhs: npt.NDArray[np.float64]
    matrix: sp.csr_matrix
    width: int
    gram_map: sp.csr_matrix
    floor: npt.NDArray[np.bool_]

    @classmethod
    def build(cls, start, coef, rhs, n: int, floor) -> _Rows:
        """Rows from stencils (K,), (K, 3), right sides (K,) and floor flags (K,) on n segments."""
        start = np.asarray(start, np.int64)
        m = n - 1
        cols = start[:, None] + np.arange(3) - 1  # interior index of each stencil entry
        keep = (cols >= 0) & (cols < m) & (np.asarray(coef) != 0)
        coef = np.where(keep, coef, 0.0)  # entries on b⁰, b^N and beyond drop out
        rows = np.broadcast_to(np.arange(len(start))[:, None], cols.shape)
        matrix = sp.csr_matrix((coef[keep], (rows[keep], cols[keep])), shape=(len(start), m))
        width = 3 if np.any(coef[:, 2] != 0) else 2
        # Row k adds d_k·coef_p·coef_q to entry (col_q, col_p) of AᵀDA, i.e. band[q−p, col_p]:
        # a fixed linear map of d, assembled once so each Newton step is one sparse product.
        entry, row, value = [], [], []
        for p in range(width):
            for q in range(p, width):
                use = keep[:, p] & keep[:, q]
                entry.append((q - p) * m + cols[use, p])
                row.append(np.flatnonzero(use))
                value.append(coef[use, p] * coef[use, q])
        gram_map = sp.csr_matrix(
            (np.concatenate(value), (np.concatenate(entry), np.concatenate(row))), shape=(width * m, len(start))
        )
        return cls(start, coef, np.asarray(rhs, float), matrix, width, gram_map, np.asarray(floor, bool))

    def subset(self, keep: npt.NDArray[np.bool_], n: int) -> _Rows:
        """The rows where ``keep`` (K,) is true."""
        return _Rows.build(self.start[keep], self.coef[keep], self.rhs[keep], n, self.floor[keep])

    def relaxed(self, by: float) -> _Rows:
        """Every row but the floor rows loosened by ``by`` (of its normalised bound)."""
        return replace(self, rhs=self.rhs + by * ~self.floor)

    def slack(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """c − A x (K,)."""
        return self.rhs - self.matrix @ x

    def gram(self, d: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Aᵀ diag(d) A (m, m) as a lower band (width, m): ``band[k, j] = M[j+k, j]``."""
        return (self.gram_map @ d).reshape(self.width, -1)


@dataclass(frozen=True)
class _Objective:
    """f(x) = Σₙ 2Δsⁿ [η₁ + (1−η₁)‖uⁿ‖²] / (√bⁿ + √bⁿ⁺¹) with b = β·[0, x, 0].

    Attributes:
        ds: (N,) segment lengths Δs.
        eta: η₁.
        beta: scale β of b (1/s²).
        du: (N, n, 2) ∂uⁿ/∂(bⁿ, bⁿ⁺¹) of the normalised energy torques u = τ/τ̄ (per unit b).
        u0: (N, n) their constant part.
    """

    ds: npt.NDArray[np.float64]
    eta: float
    beta: float
    du: npt.NDArray[np.float64]
    u0: npt.NDArray[np.float64]

    def _segments(self, x):
        b = self.beta * np.concatenate([[0.0], x, [0.0]])
        root = np.sqrt(np.maximum(b, 0.0))
        r = root[:-1] + root[1:]
        u = self.du[..., 0] * b[:-1, None] + self.du[..., 1] * b[1:, None] + self.u0
        h = self.eta + (1 - self.eta) * (u**2).sum(axis=1)
        return b, root, r, u, h

    def value(self, x: npt.NDArray[np.float64]) -> float:
        """f(x) (s); inf outside the domain x > 0."""
        if np.any(x <= 0):
            return np.inf
        _, _, r, _, h = self._segments(x)
        return float((2 * self.ds * h / r).sum())

    def derivatives(self, x: npt.NDArray[np.float64]) -> tuple[float, np.ndarray, np.ndarray]:
        """f (s), gradient (m,) and Hessian as a lower band (2, m), in x units."""
        b, root, r, u, h = self._segments(x)
        n = len(self.ds)
        with np.errstate(divide="ignore"):
            d_root = np.where(b > 0, 0.5 / root, 0.0)  # d√b/db; b⁰, b^N are fixed
            curv = np.where(b > 0, 0.25 / (b * root), 0.0)  # −d²√b/db²
        grad_r = np.stack([d_root[:-1], d_root[1:]], axis=-1)  # (N, 2)
        w_eta = -np.sqrt(self.eta) * grad_r / r[:, None]  # W row of the constant √η₁
        w_tau = np.sqrt(1 - self.eta) * (self.du - u[..., None] * (grad_r / r[:, None])[:, None, :])  # (N, n, 2)
        wtw = w_eta[:, :, None] * w_eta[:, None, :] + (w_tau[..., :, None] * w_tau[..., None, :]).sum(axis=1)
        weight = 2 * self.ds
        hess = (weight * 2 / r)[:, None, None] * wtw
        hess[:, 0, 0] += weight * h / r**2 * curv[:-1]
        hess[:, 1, 1] += weight * h / r**2 * curv[1:]
        grad_h = 2 * (1 - self.eta) * (u[..., None] * self.du).sum(axis=1)
        grad_seg = weight[:, None] * (grad_h / r[:, None] - (h / r**2)[:, None] * grad_r)
        grad = np.zeros(n + 1)
        grad[:-1] += grad_seg[:, 0]
        grad[1:] += grad_seg[:, 1]
        diag = np.zeros(n + 1)
        diag[:-1] += hess[:, 0, 0]
        diag[1:] += hess[:, 1, 1]
        band = np.zeros((2, n - 1))
        band[0] = diag[1:-1]
        band[1, :-1] = hess[1:-1, 0, 1]  # between interior j and j+1 = segment j+1
        f = float((weight * h / r).sum())
        return f, self.beta * grad[1:-1], self.beta**2 * band


def _midpoint_stencil(rows: MidpointRows, ds: np.ndarray, scale: np.ndarray | None = None):
    """Per-segment coefficients (N, n, 2) on (bⁿ, bⁿ⁺¹) and offset (N, n) of rows over ``scale``."""
    scale = rows.bound if scale is None else scale
    half = 1 / (2 * ds[:, None])
    coef = np.stack([-rows.a_coef * half + rows.b_coef / 2, rows.a_coef * half + rows.b_coef / 2], axis=-1)
    return coef / scale[..., None], rows.offset / scale


def _two_sided(coef: np.ndarray, offset: np.ndarray):
    """Stencils (2·N·n, 3), rows |coef·b + offset| ≤ 1 as two one-sided rows, start = segment."""
    n_seg, n_joint, _ = coef.shape
    start = np.repeat(np.arange(n_seg), n_joint)
    flat = coef.reshape(-1, 2)
    stencil = np.concatenate([flat, np.zeros((len(flat), 1))], axis=1)
    off = offset.ravel()
    return np.concatenate([start, start]), np.concatenate([stencil, -stencil]), np.concatenate([1 - off, 1 + off])


def _jerk_stencil(jerk: JerkModel, ds: np.ndarray):
    """The linearised jerk rows as stencils (2·(N+1)·n, 3) starting at r−1, and right sides."""
    n = len(ds)
    coef, offset = _midpoint_stencil(jerk.rows.acceleration, ds, scale=np.ones(jerk.rows.bound.shape))
    n_joint = coef.shape[1]
    pad_c = np.zeros((n + 2, n_joint, 2))
    pad_c[1:-1] = coef
    pad_o = np.zeros((n + 2, n_joint))
    pad_o[1:-1] = offset
    prev, cur = pad_c[:-1], pad_c[1:]  # q̈^{r−1}, q̈^r for r = 0 … N (zero beyond the ends)
    diff = np.stack([-prev[..., 0], cur[..., 0] - prev[..., 1], cur[..., 1]], axis=-1)  # on b^{r−1}, b^r, b^{r+1}
    diff_o = pad_o[1:] - pad_o[:-1]
    g = sp.coo_matrix(jerk.gradient)
    if g.nnz and np.max(np.abs(g.row - g.col)) > 1:
        raise ValueError("JerkModel.gradient must be tridiagonal (a gap couples neighbouring grid values only)")
    g_st = np.zeros((n + 1, 3))
    np.add.at(g_st, (g.row, g.col - g.row + 1), g.data)
    gap = jerk.gap_ref
    limit = (jerk.rows.bound * jerk.scale) * gap[:, None]  # (N+1, n)
    base = 1 - (jerk.gradient @ jerk.b_ref) / gap  # (N+1,)
    lin = g_st / gap[:, None]  # linearised gap over gap_ref
    up = diff / limit[..., None] - lin[:, None, :]
    down = -diff / limit[..., None] - lin[:, None, :]
    start = np.repeat(np.arange(-1, n), n_joint)
    rhs_up = (base[:, None] - diff_o / limit).ravel()
    rhs_down = (base[:, None] + diff_o / limit).ravel()
    return (
        np.concatenate([start, start]),
        np.concatenate([up.reshape(-1, 3), down.reshape(-1, 3)]),
        np.concatenate([rhs_up, rhs_down]),
    )


def _build(problem: PlanningProblem, jerk: JerkModel | None, beta: float) -> tuple[_Objective, _Rows, np.ndarray]:
    """Objective, rows and the upper bounds x̄ (m,) of the problem in x = b/β."""
    n = problem.n_segments
    ds = problem.ds
    cap = np.minimum(problem.velocity.b_max[1:-1] / beta, X_CAP)  # x̄
    inner = np.arange(1, n)
    one = np.zeros((n - 1, 3))
    one[:, 0] = 1.0
    starts = [inner, inner]
    coefs = [one / cap[:, None], -one]  # x/x̄ ≤ 1 and −x ≤ 0
    rhss = [np.ones(n - 1), np.zeros(n - 1)]
    midpoint = [problem.acceleration] + ([problem.torque] if problem.torque is not None else [])
    blocks = [_two_sided(*_midpoint_stencil(rows, ds)) for rows in midpoint]
    if jerk is not None:
        blocks.append(_jerk_stencil(jerk, ds))
    for st, co, rh in blocks:  # stencils are per unit b: rescale to x = b/β
        starts.append(st)
        coefs.append(beta * co)
        rhss.append(rh)
    floor = np.zeros(sum(len(r) for r in rhss), bool)
    floor[n - 1 : 2 * (n - 1)] = True  # the second block, −x ≤ 0
    rows = _Rows.build(np.concatenate(starts), np.concatenate(coefs), np.concatenate(rhss), n, floor)
    du, u0 = _midpoint_stencil(problem.energy, ds, scale=problem.effort)
    return _Objective(ds, float(problem.eta), beta, du, u0), rows, cap


def _drop_empty(rows: _Rows, n: int) -> tuple[_Rows, bool]:
    """Rows without interior coefficients removed; False if one of them is violated (0 ≤ c fails)."""
    empty = ~np.any(rows.coef != 0, axis=1)
    if not empty.any():
        return rows, True
    return rows.subset(~empty, n), bool(np.all(rows.rhs[empty] > 0))


def _scaled_into(rows: _Rows, x: np.ndarray, shrink: float) -> np.ndarray | None:
    """θ·x with θ = ``shrink`` × the largest θ ≤ 1/shrink keeping every row strict, or None.

    Needs every row with A x > 0 to have c > 0 (true when the rows hold strictly at x → 0).
    """
    ax = rows.matrix @ x
    grow = ax > 0
    if np.any(rows.rhs[~grow] < 0) or np.any(rows.rhs[grow] <= 0):
        return None
    theta = min(1.0 / shrink, float(np.min(rows.rhs[grow] / ax[grow])) if grow.any() else 1.0 / shrink)
    out = shrink * theta * x
    return out if np.all(rows.slack(out) > 0) and np.all(out > 0) else None


def _phase_one(rows: _Rows, x: np.ndarray) -> tuple[np.ndarray | None, int, float, float]:
    """A strictly feasible x by minimising the largest row violation t over (x, t).

    Barrier method on ``ρ t − Σ log(c + t − A x)``, ρ growing tenfold; the Newton
    matrix is the banded Aᵀ D A plus one dense row and column for t, solved by a
    Schur complement. At the centre for ρ, t − K/ρ ≤ t* ≤ t. It stops when t < 0
    (found), when t − K/ρ > ``RELAX`` (infeasible beyond the relaxation the caller
    may apply) or when K/ρ < ``FEAS_TOL`` (t* is known: no interior).

    Returns (x or None, Newton steps, lower bound on t*, t at the end); the bounds
    are −inf, +inf when the iterations gave up.
    """
    k = len(rows.rhs)
    t = float(np.max(-rows.slack(x))) + 1.0
    rho = 1.0
    steps = 0

    def barrier(x_, t_):
        s_ = rows.slack(x_) + t_
        return np.inf if np.any(s_ <= 0) else rho * t_ - float(np.log(s_).sum())

    while steps < MAX_PHASE_ONE:
        for _ in range(50):  # centring at this ρ
            s = rows.slack(x) + t
            w = 1 / s
            gx, gt = rows.matrix.T @ w, rho - w.sum()
            hxx = rows.gram(w**2)
            hxt = -(rows.matrix.T @ w**2)
            try:
                factor = _factor(hxx)
            except LinAlgError:
                return None, steps, -np.inf, np.inf
            y = cho_solve_banded((factor, True), np.stack([gx, hxt], axis=1))
            schur = float((w**2).sum()) - _dot(hxt, y[:, 1])
            dt = -(gt - _dot(hxt, y[:, 0])) / schur
            dx = -y[:, 0] - y[:, 1] * dt
            slope = _dot(gx, dx) + gt * dt
            steps += 1
            if -slope / 2 < 1e-9:
                break
            alpha, phi = 1.0, barrier(x, t)
            while barrier(x + alpha * dx, t + alpha * dt) > phi + ARMIJO * alpha * slope and alpha > 1e-12:
                alpha /= 2
            x, t = x + alpha * dx, t + alpha * dt
            if t < 0:
                return x, steps, -np.inf, t
        if t - k / rho > RELAX or k / rho < FEAS_TOL:
            return None, steps, t - k / rho, t
        rho *= 10
    return None, steps, -np.inf, np.inf


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """aᵀb without BLAS: OpenBLAS threads its dot product, which stalls on a busy machine."""
    return float(np.multiply(a, b).sum())


def _boundary_step(v: np.ndarray, dv: np.ndarray) -> float:
    """Largest α ≤ 1 with v + α dv ≥ 0 (v > 0)."""
    shrink = float(np.max(-dv / v))  # the boundary is at α = 1/shrink
    return 1.0 if shrink <= 1.0 else 1.0 / shrink


def _damped(v: np.ndarray, dv: np.ndarray) -> float:
    """A full step if it keeps v > 0, else ``STEP_TO_BOUNDARY`` of the way to the boundary."""
    step = _boundary_step(v, dv)
    return 1.0 if step >= 1.0 else STEP_TO_BOUNDARY * step


def _factor(band: np.ndarray) -> np.ndarray:
    """Cholesky factor of a banded SPD matrix (lower band), with a tiny ridge if it breaks down."""
    ridge = 0.0
    for _ in range(6):
        try:
            work = band.copy()
            work[0] += ridge
            return cholesky_banded(work, lower=True)
        except LinAlgError:
            ridge = max(ridge * 100, 1e-14 * float(np.max(np.abs(band[0]))))
    raise LinAlgError("Newton matrix not positive definite")


def _interior_point(obj: _Objective, rows: _Rows, cap: np.ndarray, x: np.ndarray, warm: bool):
    """Primal–dual iterations from a strictly feasible x (m,); ``warm`` starts with a smaller gap.

    Returns (x (m,), status, Newton steps, note on the accuracy reached).
    """
    k = len(rows.rhs)
    a_mat, a_t = rows.matrix, rows.matrix.T.tocsr()
    abs_t = abs(a_t)
    s = rows.slack(x)
    f, g, hess = obj.derivatives(x)
    # λ = μ₀/s (perfectly centred), μ₀ the larger of the least-squares fit to ∇f + Aᵀλ = 0
    # and a gap of MU_* × |f|: starting with a small μ far from the optimum makes steps short.
    v = a_t @ (1 / s)
    mu0 = max(-_dot(g, v) / _dot(v, v), (MU_WARM if warm else MU_COLD) * abs(f) / k)
    lam = mu0 / s
    steps = 0
    while True:
        resid = g + a_t @ lam
        gap = _dot(lam, s)
        bound = gap + _dot(np.abs(resid), np.maximum(x, cap - x))  # f(x) − f* ≤ bound
        rel_gap = bound / max(abs(f), 1e-12)
        # The dual residual against the size of its terms: at large N it stalls at rounding
        # level while the bound's Σ|r|·range part still exceeds GAP_TOL.
        rel_resid = float(np.max(np.abs(resid))) / (float(np.max(np.abs(g))) + float(np.max(abs_t @ lam)) + 1e-300)
        rel_dual_gap = gap / max(abs(f), 1e-12)
        note = f"bound on relative suboptimality {rel_gap:.1e}, duality gap {rel_dual_gap:.1e}, dual residual {rel_resid:.1e}"
        if rel_gap <= GAP_TOL or (rel_dual_gap <= GAP_TOL and rel_resid <= RESID_TOL):
            return x, "optimal", steps, note
        if steps >= MAX_ITER:
            break
        mu = gap / k
        d = lam / s
        band = rows.gram(d)
        band[: hess.shape[0]] += hess
        try:
            factor = (_factor(band), True)
        except LinAlgError:
            break
        # Predictor (σ = 0): (∇²f + AᵀDA) dx = −∇f, ds = −A dx, dλ = −λ − D ds.
        dx_aff = cho_solve_banded(factor, -g)
        ds_aff = -(a_mat @ dx_aff)
        dl_aff = -lam - d * ds_aff
        ap_aff, ad_aff = _boundary_step(s, ds_aff), _boundary_step(lam, dl_aff)
        mu_aff = _dot(s + ap_aff * ds_aff, lam + ad_aff * dl_aff) / k
        # Mehrotra's σ, but μ may not run ahead of the dual residual (off-centre iterates stall).
        lag = BALANCE * (bound - gap) / gap if rel_resid > RESID_TOL else 0.0
        sigma = min(1.0, max((mu_aff / mu) ** 3, lag))
        weight = sigma * mu
        # Corrector: complementarity target σμ − ds_aff·dλ_aff.
        target = weight - ds_aff * dl_aff
        dx = cho_solve_banded(factor, -g - a_t @ (target / s))
        ds = -(a_mat @ dx)
        # Primal step: Armijo on the barrier merit f − σμ Σ log s (f is far from quadratic).
        slope = _dot(g, dx) - weight * _dot(1 / s, ds)
        if slope >= 0:  # the corrector spoilt descent: take the pure centred direction
            target = np.full(k, weight)
            dx = cho_solve_banded(factor, -g - weight * (a_t @ (1 / s)))
            ds = -(a_mat @ dx)
            slope = _dot(g, dx) - weight * _dot(1 / s, ds)
        dl = target / s - lam - d * ds
        steps += 1
        alpha = _damped(s, ds)
        merit = f - weight * float(np.log(s).sum())
        while alpha > 1e-10:
            x_new = x + alpha * dx
            s_new = rows.slack(x_new)  # recomputed: s + α ds can round to a false positive
            if np.all(s_new > 0):
                f_new = obj.value(x_new)
                merit_new = f_new - weight * float(np.log(s_new).sum())
                # Accept a decrease, or a change within the rounding of the merit.
                if merit_new <= merit + ARMIJO * alpha * slope or abs(merit_new - merit) <= 1e-14 * abs(merit):
                    break
            alpha /= 2
        else:
            break
        a_d = _damped(lam, dl)
        x, s = x_new, s_new
        lam = lam + a_d * dl
        # Keep every λ·s within a wide band around their mean (guards D = λ/s).
        mean = _dot(lam, s) / k
        lam = np.clip(lam, mean / (1e10 * s), 1e10 * mean / s)
        f, g, hess = obj.derivatives(x)
    # Stalled (line search, factorisation) or out of iterations: keep a nearly optimal x.
    close = rel_gap <= INACCURATE_TOL or (rel_dual_gap <= INACCURATE_TOL and rel_resid <= 1e3 * RESID_TOL)
    return x, "inaccurate" if close else "failed", steps, note


def _cold_profiles(problem: PlanningProblem, cap: np.ndarray) -> list[np.ndarray]:
    """Smooth positive shapes (m,) to scale into the rows: typical x̄ times sinᵖ(πs).

    p = 1 starts from rest at constant acceleration; p = 4/3 at constant jerk
    (ṡ² ∝ s^{4/3}), which the jerk rows at both ends favour. Smooth, because a
    scaled-down kinked profile has large jerk at the kinks.
    """
    shape = np.sin(np.pi * problem.s[1:-1])
    return [np.median(cap) * shape**p for p in (1.0, 4 / 3, 2.0)]


def solve(
    problem: PlanningProblem,
    jerk: JerkModel | None = None,
    b_scale: float | None = None,
    warm_start: np.ndarray | None = None,
) -> SolveResult:
    """Solve the problem (with the given convex jerk rows, if any) by the banded interior-point method.

    Args:
        problem: the discretised problem (N segments).
        jerk: linearised jerk rows, or None for none.
        b_scale: β, the typical ṡ² (1/s²) the unknowns are scaled by; default the
            median finite velocity bound (as the reference back end).
        warm_start: (N+1,) a previous ṡ² profile; it is pulled into the interior of this
            problem's rows and the iterations start there.

    Returns:
        :class:`SolveResult` with b (N+1,) ṡ² (zero at both ends), the status
        ("optimal", "inaccurate", "infeasible" or "failed") and the Newton steps
        (phase 1, if it ran, plus phase 2) as ``iterations``.
    """
    start = time.perf_counter()
    n = problem.n_segments
    finite = problem.velocity.b_max[np.isfinite(problem.velocity.b_max)]
    beta = float(b_scale or (np.median(finite) if len(finite) else 1.0))
    if warm_start is not None and np.shape(warm_start) != (n + 1,):
        raise ValueError(f"warm_start: expected shape ({n + 1},), got {np.shape(warm_start)}")
    obj, rows, cap = _build(problem, jerk, beta)
    rows, consistent = _drop_empty(rows, n)
    if not consistent:
        return SolveResult(None, "infeasible", 0, time.perf_counter() - start, "a row without unknowns is violated")
    x0, rows, steps, infeasible, note = _start(problem, obj, rows, cap, warm_start, beta)
    if x0 is None:
        return SolveResult(None, "infeasible" if infeasible else "failed", steps, time.perf_counter() - start, note)
    x, status, more, accuracy = _interior_point(obj, rows, cap, x0, warm_start is not None)
    steps += more
    message = f"{status} after {steps} Newton steps: {accuracy}" + (f" ({note})" if note else "")
    b = None
    if status in ("optimal", "inaccurate"):
        b = beta * np.concatenate([[0.0], np.maximum(x, 0.0), [0.0]])
    return SolveResult(b, status, steps, time.perf_counter() - start, message)


def _start(problem: PlanningProblem, obj: _Objective, rows: _Rows, cap: np.ndarray, warm_start, beta: float):
    """A strictly feasible x: the warm start pulled in, the scaled cold profile, or phase 1.

    Returns (x or None, the rows to solve with (relaxed if they have no interior),
    phase-1 Newton steps, proven infeasible, note).
    """
    profiles = _cold_profiles(problem, cap)
    scaled = [x for x in (_scaled_into(rows, p, COLD_SHRINK) for p in profiles) if x is not None]
    steps, note = 0, ""
    if scaled:
        cold = min(scaled, key=obj.value)  # the scaled profile of least cost
    else:  # some row fails at b → 0 (|g| ≥ τ̄ somewhere): search for an interior point
        cold, steps, lower, least = _phase_one(rows, profiles[0])
        if cold is None and lower <= RELAX and least < RELAX / 2:
            # Feasible only to within rounding (no interior): loosen the rows a hair, as
            # the reference's feasibility tolerance does, and search again.
            rows = rows.relaxed(RELAX)
            cold, more, lower, least = _phase_one(rows, profiles[0])
            steps += more
            note = f"no strict interior: rows relaxed by {RELAX:g} of their bounds"
        if cold is None:
            if lower > 0:
                return None, rows, steps, True, f"infeasible: some row is violated by at least {lower:.2g} of its bound"
            return None, rows, steps, False, "phase 1 found no strictly feasible point"
        note = note or "phase 1 found a strictly feasible point"
    if warm_start is None:
        return cold, rows, steps, False, note
    # Mix in the cold point with the smallest weight that keeps every row strict (rows are linear).
    warm = np.maximum(np.asarray(warm_start, float)[1:-1] / beta, 0.0)
    over = -rows.slack(warm)  # ≥ 0 where the warm start is on or beyond a row's boundary
    inside = rows.slack(cold)
    bad = over >= 0
    least = float(np.max(over[bad] / (over[bad] + inside[bad]))) if bad.any() else 0.0
    omega = least + (1 - least) * WARM_PULL
    return (1 - omega) * warm + omega * cold, rows, steps, False, note
