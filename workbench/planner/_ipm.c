/*
 * Phase 2 of workbench.planner.banded_backend in C: the primal–dual Mehrotra
 * interior-point iterations of ``_interior_point``, step for step.
 *
 * Same algorithm, same stopping rules and the same order of operations as the
 * numpy code (iterates equal up to rounding): sums over rows use numpy's pairwise
 * summation, the band Cholesky and the triangular solves follow LAPACK's
 * dpbtf2/dtbsv, max/min propagate NaN like numpy's, max(a, b)/min(a, b) of scalars
 * behave like Python's. Only the summation order inside Aᵀv and Aᵀ diag(d) A
 * differs (rows here are flat, one stencil per row, instead of blocks of ± rows).
 *
 * The rows are flat (see ``_FlatRows`` in banded_backend.py): row r is
 * ``Σ_w coef[r, w] · x[first[r] + w]`` for w < width, x zero outside 0 … m−1
 * (x-indices −2 … m+1 are stored padded, so a stencil may hang over either end
 * with zero coefficients). Arrays are C-contiguous float64 (int64 for ``first``),
 * checked by the Python glue; this file checks the byte lengths and every index
 * again before it touches memory, then releases the GIL for the iterations.
 */

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* Constants of the numpy code that are not module settings (see _factor and the line search). */
#define FACTOR_TRIES 6      /* factorisations tried, the first without a ridge */
#define RIDGE_GROWTH 100.0  /* the ridge grows by this factor per retry ... */
#define RIDGE_FIRST 1e-14   /* ... starting from this × max |diagonal| */
#define ALPHA_MIN 1e-10     /* the line search gives up below this step */
#define MERIT_ROUNDING 1e-14 /* a merit change within this × |merit| is accepted */
#define CLIP_BAND 1e10      /* every λ·s stays within this factor of their mean */
#define PAD 2               /* padding of x on each side (stencils reach x-index −2 … m+1) */
#define PW_BLOCK 128        /* numpy's pairwise-summation block */

/* Status codes returned to Python. */
enum { OPTIMAL = 0, INACCURATE = 1, FAILED = 2, NONFINITE = 3 };

/* Module settings passed from Python (one source of truth: banded_backend's constants). */
typedef struct {
    double gap_tol, inaccurate_tol, step_to_boundary, armijo, mu_start, balance, resid_tol;
    long max_iter;
} Settings;

/* The rows A x ≤ c, flat. */
typedef struct {
    Py_ssize_t m, k;        /* unknowns, rows */
    int width;              /* stencil entries used per row = rows of the Gram band (2 or 3) */
    const Py_ssize_t *at;   /* (k,) padded index of entry 0: first + PAD, in 0 … m+1 */
    const double *coef;     /* (k, 3) coefficients per unit x */
    const double *rhs;      /* (k,) right sides c */
} Rows;

/* f(x) = Σₙ 2Δsⁿ hₙ / rₙ (see _Objective). */
typedef struct {
    Py_ssize_t n, nj;       /* segments N, joints */
    const double *ds;       /* (N,) segment lengths */
    const double *du;       /* (2, nj, N) ∂u/∂(bⁿ, bⁿ⁺¹) */
    const double *u0;       /* (nj, N) constant part of u */
    double eta, beta;
} Objective;

/* Per-segment quantities at one x (see _Point). */
typedef struct {
    double *b, *root;       /* (N+1,) b = β·[0, x, 0] and √b */
    double *inv_r, *h;      /* (N,) 1/(√bⁿ + √bⁿ⁺¹) and η₁ + (1−η₁)‖uⁿ‖² */
    double *u;              /* (nj, N) */
    double f;
} Point;

/* ---- reductions ---------------------------------------------------------------------------- */

/* numpy's pairwise summation (pairwise_sum in loops_utils.h) of the terms TERM(i), i < n. */
#define PAIRWISE(name, TERM)                                                                 \
    static double name(const double *a, const double *b, Py_ssize_t n)                      \
    {                                                                                        \
        (void)b;                                                                             \
        if (n < 8) {                                                                         \
            double res = 0.0;                                                                \
            for (Py_ssize_t i = 0; i < n; i++) res += TERM(i);                               \
            return res;                                                                      \
        }                                                                                    \
        if (n <= PW_BLOCK) {                                                                 \
            double r[8];                                                                     \
            Py_ssize_t i;                                                                    \
            for (int j = 0; j < 8; j++) r[j] = TERM(j);                                      \
            for (i = 8; i < n - (n % 8); i += 8)                                             \
                for (int j = 0; j < 8; j++) r[j] += TERM(i + j);                             \
            double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7])); \
            for (; i < n; i++) res += TERM(i);                                               \
            return res;                                                                      \
        }                                                                                    \
        Py_ssize_t n2 = n / 2;                                                               \
        n2 -= n2 % 8;                                                                        \
        return name(a, b, n2) + name(a + n2, b ? b + n2 : NULL, n - n2);                     \
    }

#define TERM_SUM(i) (a[(i)])
#define TERM_DOT(i) (a[(i)] * b[(i)])
PAIRWISE(pw_sum_, TERM_SUM)
PAIRWISE(pw_dot, TERM_DOT)

static double pw_sum(const double *a, Py_ssize_t n) { return pw_sum_(a, NULL, n); }

/* np.max, np.min, np.max(np.abs(·)) of n ≥ 1 entries: NaN if any entry is NaN. Four running
 * extremes, so that the comparisons do not wait on each other. */
#define EXTREME(name, BETTER, F)                                                    \
    static double name(const double *restrict a, Py_ssize_t n)                     \
    {                                                                               \
        double r[4] = {F(a[0]), F(a[0]), F(a[0]), F(a[0])};                        \
        int nan = 0;                                                                \
        Py_ssize_t i = 0;                                                           \
        for (; i + 4 <= n; i += 4)                                                  \
            for (int j = 0; j < 4; j++) {                                           \
                const double v = F(a[i + j]);                                       \
                r[j] = v BETTER r[j] ? v : r[j];                                    \
                nan |= v != v;                                                      \
            }                                                                       \
        for (; i < n; i++) {                                                        \
            const double v = F(a[i]);                                               \
            r[0] = v BETTER r[0] ? v : r[0];                                        \
            nan |= v != v;                                                          \
        }                                                                           \
        if (nan) return NAN;                                                        \
        for (int j = 1; j < 4; j++) r[0] = r[j] BETTER r[0] ? r[j] : r[0];          \
        return r[0];                                                                \
    }

#define SAME(v) (v)
EXTREME(np_max, >, SAME)
EXTREME(np_min, <, SAME)
EXTREME(np_max_abs, >, fabs)

/* Python's max(a, b) and min(a, b): the first unless the second is strictly larger (smaller). */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* numpy's maximum and minimum of two scalars (NaN propagates). */
static double np_maximum(double a, double b) { return (a >= b || a != a) ? a : b; }
static double np_minimum(double a, double b) { return (a <= b || a != a) ? a : b; }

/* ---- the rows ------------------------------------------------------------------------------ */

/* A x (k,) into out, for x padded (m + 2·PAD,). */
static void rows_ax(const Rows *rows, const double *xp, double *out)
{
    const int w = rows->width;
    for (Py_ssize_t r = 0; r < rows->k; r++) {
        const double *c = rows->coef + 3 * r;
        const double *x = xp + rows->at[r];
        double t = c[0] * x[0];
        t += c[1] * x[1];
        if (w == 3) t += c[2] * x[2];
        out[r] = t;
    }
}

/* c − A x (k,) into out, for x padded. */
static void rows_slack(const Rows *rows, const double *xp, double *out)
{
    const int w = rows->width;
    for (Py_ssize_t r = 0; r < rows->k; r++) {
        const double *c = rows->coef + 3 * r;
        const double *x = xp + rows->at[r];
        double t = c[0] * x[0];
        t += c[1] * x[1];
        if (w == 3) t += c[2] * x[2];
        out[r] = rows->rhs[r] - t;
    }
}

/* Aᵀv, |A|ᵀv and Aᵀ diag(d) A add each row's terms into one accumulator per stencil entry (per
 * pair of entries for the Gram band), indexed by the row's padded start: consecutive rows of a
 * block run along the positions, so their adds go to different entries and need not wait on each
 * other. Column c (padded) of entry w is then accumulator w at c − w. acc is (6, m + 2·PAD) work. */

/* Aᵀ v (m,) into out. */
static void rows_rmatvec(const Rows *rows, const double *restrict v, double *restrict acc, double *restrict out)
{
    const Py_ssize_t len = rows->m + 2 * PAD, *restrict at = rows->at;
    const double *restrict coef = rows->coef;
    double *restrict a0 = acc, *restrict a1 = acc + len, *restrict a2 = acc + 2 * len;
    memset(acc, 0, (size_t)(3 * len) * sizeof(double));
    if (rows->width == 3)
        for (Py_ssize_t r = 0; r < rows->k; r++) {
            const double *c = coef + 3 * r;
            a0[at[r]] += c[0] * v[r];
            a1[at[r]] += c[1] * v[r];
            a2[at[r]] += c[2] * v[r];
        }
    else
        for (Py_ssize_t r = 0; r < rows->k; r++) {
            const double *c = coef + 3 * r;
            a0[at[r]] += c[0] * v[r];
            a1[at[r]] += c[1] * v[r];
        }
    for (Py_ssize_t j = 0; j < rows->m; j++) out[j] = a0[j + PAD] + a1[j + PAD - 1] + a2[j + PAD - 2];
}

/* (Aᵀ v, |A|ᵀ v), each (m,). */
static void rows_rmatvec_pair(const Rows *rows, const double *restrict v, double *restrict acc,
                              double *restrict out, double *restrict out_abs)
{
    const Py_ssize_t len = rows->m + 2 * PAD, *restrict at = rows->at;
    const double *restrict coef = rows->coef;
    double *restrict a0 = acc, *restrict a1 = acc + len, *restrict a2 = acc + 2 * len;
    double *restrict b0 = acc + 3 * len, *restrict b1 = acc + 4 * len, *restrict b2 = acc + 5 * len;
    memset(acc, 0, (size_t)(6 * len) * sizeof(double));
    for (Py_ssize_t r = 0; r < rows->k; r++) {
        const double *c = coef + 3 * r;
        const Py_ssize_t j = at[r];
        a0[j] += c[0] * v[r];
        a1[j] += c[1] * v[r];
        b0[j] += fabs(c[0]) * v[r];
        b1[j] += fabs(c[1]) * v[r];
        if (rows->width == 3) {
            a2[j] += c[2] * v[r];
            b2[j] += fabs(c[2]) * v[r];
        }
    }
    for (Py_ssize_t j = 0; j < rows->m; j++) {
        out[j] = a0[j + PAD] + a1[j + PAD - 1] + a2[j + PAD - 2];
        out_abs[j] = b0[j + PAD] + b1[j + PAD - 1] + b2[j + PAD - 2];
    }
}

/* Aᵀ diag(d) A as a lower band (width, m), band[q·m + j] = M[j+q, j]: entries (p, p+q) of a row
 * add d·c_p·c_{p+q} to M[col_{p+q}, col_p], band row q at the column of entry p. */
static void rows_gram(const Rows *rows, const double *restrict d, double *restrict acc, double *restrict band)
{
    const Py_ssize_t m = rows->m, len = m + 2 * PAD, *restrict at = rows->at;
    const double *restrict coef = rows->coef;
    double *restrict s00 = acc, *restrict s11 = acc + len, *restrict s22 = acc + 2 * len;
    double *restrict s01 = acc + 3 * len, *restrict s12 = acc + 4 * len, *restrict s02 = acc + 5 * len;
    memset(acc, 0, (size_t)(6 * len) * sizeof(double));
    if (rows->width == 3)
        for (Py_ssize_t r = 0; r < rows->k; r++) {
            const double *c = coef + 3 * r;
            const Py_ssize_t j = at[r];
            s00[j] += (c[0] * c[0]) * d[r];
            s11[j] += (c[1] * c[1]) * d[r];
            s22[j] += (c[2] * c[2]) * d[r];
            s01[j] += (c[0] * c[1]) * d[r];
            s12[j] += (c[1] * c[2]) * d[r];
            s02[j] += (c[0] * c[2]) * d[r];
        }
    else
        for (Py_ssize_t r = 0; r < rows->k; r++) {
            const double *c = coef + 3 * r;
            const Py_ssize_t j = at[r];
            s00[j] += (c[0] * c[0]) * d[r];
            s11[j] += (c[1] * c[1]) * d[r];
            s01[j] += (c[0] * c[1]) * d[r];
        }
    for (Py_ssize_t j = 0; j < m; j++) {
        const Py_ssize_t c = j + PAD;
        band[j] = s00[c] + s11[c - 1] + s22[c - 2];
        band[m + j] = s01[c] + s12[c - 1];
        if (rows->width == 3) band[2 * m + j] = s02[c];
    }
}

/* ---- the objective ------------------------------------------------------------------------- */

/* f and its per-segment terms at x (m,), x > 0, into pt; tmp is (N,) work. */
static void objective_at(const Objective *obj, const double *x, Point *pt, double *tmp)
{
    const Py_ssize_t n = obj->n, nj = obj->nj;
    const double *du0 = obj->du, *du1 = obj->du + nj * n;
    pt->b[0] = 0.0;
    pt->b[n] = 0.0;
    for (Py_ssize_t i = 0; i < n - 1; i++) pt->b[i + 1] = x[i] * obj->beta;
    for (Py_ssize_t i = 0; i <= n; i++) pt->root[i] = sqrt(pt->b[i]);
    for (Py_ssize_t i = 0; i < n; i++) {
        pt->inv_r[i] = 1.0 / (pt->root[i] + pt->root[i + 1]);
        pt->h[i] = 0.0;
    }
    for (Py_ssize_t j = 0; j < nj; j++) {
        double *u = pt->u + j * n;
        for (Py_ssize_t i = 0; i < n; i++) {
            double t = du0[j * n + i] * pt->b[i];
            t += du1[j * n + i] * pt->b[i + 1];
            t += obj->u0[j * n + i];
            u[i] = t;
            pt->h[i] += t * t;
        }
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        pt->h[i] = pt->h[i] * (1 - obj->eta) + obj->eta;
        tmp[i] = (obj->ds[i] * pt->h[i]) * pt->inv_r[i];
    }
    pt->f = 2 * pw_sum(tmp, n);
}

/* Gradient (m,) and Hessian lower band (2, m) at pt, in x units (see _Objective.derivatives).
 * seg is (5, N) work: per segment the gradient wrt (bⁿ, bⁿ⁺¹) and the Hessian entries 00, 01, 11. */
static void objective_derivatives(const Objective *obj, const Point *pt, double *grad, double *hess, double *seg)
{
    const Py_ssize_t n = obj->n, nj = obj->nj, m = n - 1;
    const double *du0 = obj->du, *du1 = obj->du + nj * n;
    const double eta = obj->eta, sq_free = sqrt(1 - eta), sq_eta = sqrt(eta), two_free = 2 * (1 - eta);
    double *gs0 = seg, *gs1 = seg + n, *h00 = seg + 2 * n, *h01 = seg + 3 * n, *h11 = seg + 4 * n;
    for (Py_ssize_t i = 0; i < n; i++) {
        /* d√b/db and −d²√b/db² at both ends of the segment; b⁰, b^N are fixed (zero). */
        double dr0 = 0.0, dr1 = 0.0, cv0 = 0.0, cv1 = 0.0;
        if (i > 0) {
            dr0 = 0.5 / pt->root[i];
            cv0 = 0.25 / (pt->b[i] * pt->root[i]);
        }
        if (i + 1 < n) {
            dr1 = 0.5 / pt->root[i + 1];
            cv1 = 0.25 / (pt->b[i + 1] * pt->root[i + 1]);
        }
        const double inv_r = pt->inv_r[i], ratio0 = dr0 * inv_r, ratio1 = dr1 * inv_r;
        /* WᵀW over the rows of W: √(1−η₁)(∂uⱼ/∂b − uⱼ ∇r/r), then −√η₁ ∇r/r. */
        double a00 = 0.0, a01 = 0.0, a11 = 0.0, gh0 = 0.0, gh1 = 0.0;
        for (Py_ssize_t j = 0; j < nj; j++) {
            const double u = pt->u[j * n + i], d0 = du0[j * n + i], d1 = du1[j * n + i];
            const double w0 = (d0 - u * ratio0) * sq_free, w1 = (d1 - u * ratio1) * sq_free;
            a00 += w0 * w0;
            a01 += w0 * w1;
            a11 += w1 * w1;
            gh0 += u * d0;
            gh1 += u * d1;
        }
        const double e0 = ratio0 * -sq_eta, e1 = ratio1 * -sq_eta;
        a00 += e0 * e0;
        a01 += e0 * e1;
        a11 += e1 * e1;
        const double weight = 2 * obj->ds[i], scale = (weight * 2) * inv_r;
        const double hr2 = (weight * pt->h[i]) * (inv_r * inv_r);
        h00[i] = a00 * scale + hr2 * cv0;
        h01[i] = a01 * scale;
        h11[i] = a11 * scale + hr2 * cv1;
        /* Gradient: weight·(∇h/r − h ∇r/r²), ∇h = 2(1−η₁) Σⱼ uⱼ ∂uⱼ/∂b. */
        const double hr = pt->h[i] * inv_r;
        gs0[i] = weight * ((gh0 * two_free) * inv_r - hr * ratio0);
        gs1[i] = weight * ((gh1 * two_free) * inv_r - hr * ratio1);
    }
    const double beta = obj->beta, beta2 = beta * beta;
    for (Py_ssize_t j = 0; j < m; j++) {
        grad[j] = beta * (gs0[j + 1] + gs1[j]); /* interior j: left end of segment j+1, right end of j */
        hess[j] = (h00[j + 1] + h11[j]) * beta2;
        hess[m + j] = j + 1 < m ? h01[j + 1] * beta2 : 0.0;
    }
}

/* ---- band Cholesky ------------------------------------------------------------------------- */

/* In-place Cholesky factor L of the SPD lower band (w, m) (LAPACK dpbtf2, lower): 0, or the
 * 1-based column whose pivot is not positive (or NaN), as dpbtrf's info. */
static Py_ssize_t band_cholesky(double *ab, Py_ssize_t m, int w)
{
    for (Py_ssize_t j = 0; j < m; j++) {
        double ajj = ab[j];
        if (!(ajj > 0.0)) return j + 1;
        ajj = sqrt(ajj);
        ab[j] = ajj;
        Py_ssize_t kn = m - 1 - j < w - 1 ? m - 1 - j : w - 1;
        if (kn <= 0) continue;
        const double inv = 1.0 / ajj;
        for (Py_ssize_t i = 1; i <= kn; i++) ab[i * m + j] *= inv;
        /* Rank-1 update of the trailing kn×kn block: M[j+1+p, j+1+q] −= L[j+1+p, j] L[j+1+q, j]. */
        for (Py_ssize_t q = 0; q < kn; q++) {
            const double xq = ab[(q + 1) * m + j];
            if (xq == 0.0) continue;
            const double t = -xq;
            for (Py_ssize_t p = q; p < kn; p++) ab[(p - q) * m + j + 1 + q] += ab[(p + 1) * m + j] * t;
        }
    }
    return 0;
}

/* x ← (L Lᵀ)⁻¹ x for the band factor L (LAPACK dpbtrs: dtbsv lower, then transposed). */
static void band_solve(const double *ab, Py_ssize_t m, int w, double *x)
{
    for (Py_ssize_t j = 0; j < m; j++) {
        if (x[j] == 0.0) continue;
        x[j] /= ab[j];
        const double t = x[j];
        for (Py_ssize_t i = 1; i < w && j + i < m; i++) x[j + i] -= t * ab[i * m + j];
    }
    for (Py_ssize_t j = m - 1; j >= 0; j--) {
        double t = x[j];
        Py_ssize_t top = m - 1 - j < w - 1 ? m - 1 - j : w - 1;
        for (Py_ssize_t i = top; i >= 1; i--) t -= ab[i * m + j] * x[j + i];
        x[j] = t / ab[j];
    }
}

/* Factor the band (w, m) into work, with a tiny ridge if it breaks down (as _factor):
 * OPTIMAL (0) on success, FAILED if it stays indefinite, NONFINITE for a non-finite entry. */
static int factor(const double *band, double *work, Py_ssize_t m, int w)
{
    const Py_ssize_t total = (Py_ssize_t)w * m;
    for (Py_ssize_t i = 0; i < total; i++)
        if (!isfinite(band[i])) return NONFINITE;
    double big = fabs(band[0]);
    for (Py_ssize_t j = 1; j < m; j++) big = np_maximum(big, fabs(band[j]));
    double ridge = 0.0;
    for (int attempt = 0; attempt < FACTOR_TRIES; attempt++) {
        memcpy(work, band, (size_t)total * sizeof(double));
        if (ridge != 0.0)
            for (Py_ssize_t j = 0; j < m; j++) work[j] += ridge;
        if (band_cholesky(work, m, w) == 0) return OPTIMAL;
        ridge = py_max(ridge * RIDGE_GROWTH, RIDGE_FIRST * big);
    }
    return FAILED;
}

/* _step_to and _damped: the step to the boundary of v + α dv ≥ 0 given shrink = max(−dv/v). */
static double step_to(double shrink) { return shrink <= 1.0 ? 1.0 : 1.0 / shrink; }

static double damped(double shrink, double fraction)
{
    double step = step_to(shrink);
    return step >= 1.0 ? 1.0 : fraction * step;
}

/* ---- the iterations ------------------------------------------------------------------------ */

typedef struct {
    int status;
    long steps;
    double rel_gap, rel_dual_gap, rel_resid;
} Outcome;

/* Work arrays, one allocation. */
typedef struct {
    double *block;
    /* (k,) */
    double *s, *s_new, *lam, *inv_s, *d, *a, *dl_aff, *rate, *target_s, *dl, *tmp_k;
    /* padded (m + 2·PAD,): the iterate, the trial point, the step (x-index 0 at [PAD]) */
    double *xp, *xp_new, *dxp;
    double *acc; /* (6, m + 2·PAD) accumulators of the rows' products */
    /* (m,) */
    double *g, *v, *a_lam, *abs_lam, *resid, *abs_resid, *range;
    /* (width, m) bands: the Newton matrix and its factor; (2, m) Hessian of f */
    double *band, *work, *hess;
    /* per segment */
    double *seg, *tmp_n;
    Point pt, pt_new;
} Work;

static int work_alloc(Work *wk, Py_ssize_t m, Py_ssize_t k, Py_ssize_t n, Py_ssize_t nj, int w)
{
    const Py_ssize_t len = m + 2 * PAD;
    const Py_ssize_t point = 2 * (n + 1) + 2 * n + nj * n;
    const Py_ssize_t total = 11 * k + 9 * len + 7 * m + 2 * w * m + 2 * m + 6 * n + 2 * point;
    wk->block = calloc((size_t)total, sizeof(double));
    if (!wk->block) return -1;
    double *p = wk->block;
#define TAKE(name, count) (wk->name = p, p += (count))
    TAKE(s, k); TAKE(s_new, k); TAKE(lam, k); TAKE(inv_s, k); TAKE(d, k); TAKE(a, k);
    TAKE(dl_aff, k); TAKE(rate, k); TAKE(target_s, k); TAKE(dl, k); TAKE(tmp_k, k);
    TAKE(xp, len); TAKE(xp_new, len); TAKE(dxp, len); TAKE(acc, 6 * len);
    TAKE(g, m); TAKE(v, m); TAKE(a_lam, m); TAKE(abs_lam, m); TAKE(resid, m); TAKE(abs_resid, m); TAKE(range, m);
    TAKE(band, w * m); TAKE(work, w * m); TAKE(hess, 2 * m);
    TAKE(seg, 5 * n); TAKE(tmp_n, n);
    TAKE(pt.b, n + 1); TAKE(pt.root, n + 1); TAKE(pt.inv_r, n); TAKE(pt.h, n); TAKE(pt.u, nj * n);
    TAKE(pt_new.b, n + 1); TAKE(pt_new.root, n + 1); TAKE(pt_new.inv_r, n); TAKE(pt_new.h, n);
    TAKE(pt_new.u, nj * n);
#undef TAKE
    return 0;
}

static double log_sum(const double *s, double *tmp, Py_ssize_t k)
{
    for (Py_ssize_t r = 0; r < k; r++) tmp[r] = log(s[r]);
    return pw_sum(tmp, k);
}

/* The stopping quantities at the current iterate (the top of _interior_point's loop); returns the bound. */
static double measure(const Rows *rows, const double *cap, Work *wk, double gap, double f, Outcome *out)
{
    const Py_ssize_t m = rows->m;
    const double *x = wk->xp + PAD;
    rows_rmatvec_pair(rows, wk->lam, wk->acc, wk->a_lam, wk->abs_lam);
    for (Py_ssize_t j = 0; j < m; j++) {
        wk->resid[j] = wk->g[j] + wk->a_lam[j];
        wk->abs_resid[j] = fabs(wk->resid[j]);
        wk->range[j] = np_maximum(x[j], cap[j] - x[j]);
    }
    const double bound = gap + pw_dot(wk->abs_resid, wk->range, m); /* f(x) − f* ≤ bound */
    const double scale_f = py_max(fabs(f), 1e-12);
    out->rel_gap = bound / scale_f;
    /* The dual residual against the size of its terms: at large N it stalls at rounding level. */
    out->rel_resid = np_max(wk->abs_resid, m) / (np_max_abs(wk->g, m) + np_max(wk->abs_lam, m) + 1e-300);
    out->rel_dual_gap = gap / scale_f;
    return bound;
}

/* _interior_point from the strictly feasible padded x in wk->xp; the final x is left there. */
static void interior_point(const Rows *rows, const Objective *obj, const double *cap, const Settings *set, Work *wk,
                           Outcome *out)
{
    const Py_ssize_t k = rows->k, m = rows->m;
    const int w = rows->width;
    double *s = wk->s, *lam = wk->lam, *inv_s = wk->inv_s, *d = wk->d, *a = wk->a, *rate = wk->rate;
    double *dl_aff = wk->dl_aff, *target_s = wk->target_s, *dl = wk->dl, *g = wk->g;
    double *dx = wk->dxp + PAD;
    Point *pt = &wk->pt, *pt_new = &wk->pt_new;

    rows_slack(rows, wk->xp, s);
    double log_s = log_sum(s, wk->tmp_k, k);
    objective_at(obj, wk->xp + PAD, pt, wk->tmp_n);
    double f = pt->f;
    objective_derivatives(obj, pt, g, wk->hess, wk->seg);
    /* λ = μ₀/s, μ₀ the larger of the least-squares fit to ∇f + Aᵀλ = 0 and MU_* × |f| / K. */
    for (Py_ssize_t r = 0; r < k; r++) inv_s[r] = 1 / s[r];
    rows_rmatvec(rows, inv_s, wk->acc, wk->v);
    const double mu0 = py_max(-pw_dot(g, wk->v, m) / pw_dot(wk->v, wk->v, m), set->mu_start * fabs(f) / k);
    for (Py_ssize_t r = 0; r < k; r++) lam[r] = mu0 * inv_s[r];
    double gap = pw_dot(lam, s, k);
    long steps = 0;
    for (;;) {
        const double bound = measure(rows, cap, wk, gap, f, out);
        const double rel_gap = out->rel_gap, rel_resid = out->rel_resid, rel_dual_gap = out->rel_dual_gap;
        if (rel_gap <= set->gap_tol || (rel_dual_gap <= set->gap_tol && rel_resid <= set->resid_tol)) {
            out->status = OPTIMAL;
            out->steps = steps;
            return;
        }
        if (steps >= set->max_iter) break;
        const double mu = gap / k;
        for (Py_ssize_t r = 0; r < k; r++) {
            inv_s[r] = 1 / s[r];
            d[r] = lam[r] * inv_s[r];
        }
        rows_gram(rows, d, wk->acc, wk->band);
        for (Py_ssize_t j = 0; j < 2 * m; j++) wk->band[j] += wk->hess[j];
        const int fac = factor(wk->band, wk->work, m, w);
        if (fac == NONFINITE) {
            out->status = NONFINITE;
            out->steps = steps;
            return;
        }
        if (fac != OPTIMAL) break;
        /* Predictor (σ = 0): (∇²f + AᵀDA) dx = −∇f, ds = −A dx = −a, dλ = D a − λ. */
        for (Py_ssize_t j = 0; j < m; j++) dx[j] = -g[j];
        band_solve(wk->work, m, w, dx);
        rows_ax(rows, wk->dxp, a);
        for (Py_ssize_t r = 0; r < k; r++) {
            wk->tmp_k[r] = d[r] * a[r]; /* D a */
            dl_aff[r] = wk->tmp_k[r] - lam[r];
            rate[r] = a[r] * inv_s[r]; /* −ds/s; and −dλ/λ = 1 − rate */
        }
        const double ap_aff = step_to(np_max(rate, k));
        const double ad_aff = step_to(1 - np_min(rate, k));
        const double lam_a = pw_dot(lam, a, k), ada = pw_dot(wk->tmp_k, a, k);
        const double mu_aff =
            py_max(0.0, (1 - ad_aff) * gap + (ad_aff - ap_aff * (1 - ad_aff)) * lam_a - ap_aff * ad_aff * ada) / k;
        /* Mehrotra's σ, but μ may not run ahead of the dual residual. */
        const double lag = rel_resid > set->resid_tol ? set->balance * (bound - gap) / gap : 0.0;
        const double sigma = py_min(1.0, py_max(pow(mu_aff / mu, 3.0), lag));
        const double weight = sigma * mu;
        /* Corrector: complementarity target σμ − ds_aff·dλ_aff, over s. */
        for (Py_ssize_t r = 0; r < k; r++) target_s[r] = (a[r] * dl_aff[r] + weight) * inv_s[r];
        rows_rmatvec(rows, target_s, wk->acc, wk->v);
        for (Py_ssize_t j = 0; j < m; j++) dx[j] = -g[j] - wk->v[j];
        band_solve(wk->work, m, w, dx);
        rows_ax(rows, wk->dxp, a);
        for (Py_ssize_t r = 0; r < k; r++) rate[r] = a[r] * inv_s[r]; /* −ds/s */
        double slope = pw_dot(g, dx, m) + weight * pw_sum(rate, k);
        if (slope >= 0) { /* the corrector spoilt descent: take the pure centred direction */
            for (Py_ssize_t r = 0; r < k; r++) target_s[r] = weight * inv_s[r];
            rows_rmatvec(rows, target_s, wk->acc, wk->v);
            for (Py_ssize_t j = 0; j < m; j++) dx[j] = -g[j] - wk->v[j];
            band_solve(wk->work, m, w, dx);
            rows_ax(rows, wk->dxp, a);
            for (Py_ssize_t r = 0; r < k; r++) rate[r] = a[r] * inv_s[r];
            slope = pw_dot(g, dx, m) + weight * pw_sum(rate, k);
        }
        for (Py_ssize_t r = 0; r < k; r++) dl[r] = (d[r] * a[r] + target_s[r]) - lam[r];
        steps++;
        /* Primal step: Armijo on the barrier merit f − σμ Σ log s. */
        double alpha = damped(np_max(rate, k), set->step_to_boundary);
        const double merit = f - weight * log_s;
        double log_new = 0.0;
        int accepted = 0;
        const double *x = wk->xp + PAD;
        double *x_new = wk->xp_new + PAD;
        while (alpha > ALPHA_MIN) {
            for (Py_ssize_t j = 0; j < m; j++) x_new[j] = x[j] + alpha * dx[j];
            rows_slack(rows, wk->xp_new, wk->s_new); /* recomputed: s + α ds can round to a false positive */
            if (np_min(wk->s_new, k) > 0) {          /* the floor rows are x itself: x_new > 0 too */
                objective_at(obj, x_new, pt_new, wk->tmp_n);
                log_new = log_sum(wk->s_new, wk->tmp_k, k);
                const double merit_new = pt_new->f - weight * log_new;
                if (merit_new <= merit + set->armijo * alpha * slope ||
                    fabs(merit_new - merit) <= MERIT_ROUNDING * fabs(merit)) {
                    accepted = 1;
                    break;
                }
            }
            alpha /= 2;
        }
        if (!accepted) break;
        for (Py_ssize_t r = 0; r < k; r++) wk->tmp_k[r] = dl[r] / lam[r];
        const double a_d = damped(-np_min(wk->tmp_k, k), set->step_to_boundary);
        { /* accept x_new: swap the iterate and the trial point */
            double *t = wk->xp; wk->xp = wk->xp_new; wk->xp_new = t;
            t = wk->s; wk->s = wk->s_new; wk->s_new = t;
            s = wk->s;
            Point tp = *pt; *pt = *pt_new; *pt_new = tp;
        }
        log_s = log_new;
        f = pt->f;
        for (Py_ssize_t r = 0; r < k; r++) {
            dl[r] *= a_d;
            lam[r] += dl[r];
            wk->tmp_k[r] = lam[r] * s[r];
        }
        /* Keep every λ·s within a wide band around their mean (guards D = λ/s). */
        gap = pw_sum(wk->tmp_k, k);
        const double mean = gap / k;
        if (np_min(wk->tmp_k, k) < mean / CLIP_BAND || np_max(wk->tmp_k, k) > CLIP_BAND * mean) {
            for (Py_ssize_t r = 0; r < k; r++) {
                const double mean_s = mean / s[r];
                lam[r] = np_minimum(np_maximum(lam[r], mean_s / CLIP_BAND), CLIP_BAND * mean_s);
            }
            gap = pw_dot(lam, s, k);
        }
        objective_derivatives(obj, pt, g, wk->hess, wk->seg);
    }
    /* Stalled or out of iterations: keep a nearly optimal x. */
    const int close = out->rel_gap <= set->inaccurate_tol ||
                      (out->rel_dual_gap <= set->inaccurate_tol && out->rel_resid <= 1e3 * set->resid_tol);
    out->status = close ? INACCURATE : FAILED;
    out->steps = steps;
}

/* ---- Python entry point -------------------------------------------------------------------- */

/* A buffer's length in float64 (or int64) entries, or −1 (with ValueError) if it is not `count` of them. */
static int check_len(const Py_buffer *buf, Py_ssize_t count, const char *name)
{
    if (buf->len != count * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd float64/int64 entries, got %zd bytes", name, count,
                     buf->len);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(interior_point_doc,
"interior_point(first, coef, rhs, width, ds, du, u0, eta, beta, cap, x, *, gap_tol, inaccurate_tol,\n"
"               max_iter, step_to_boundary, armijo, mu_start, balance, resid_tol)\n"
"--\n\n"
"Phase 2 of the banded back end from the strictly feasible x (m,), overwritten with the final x.\n\n"
"first (K,) int64 x-index of each row's entry 0 (-2 ... m-1); coef (K, 3); rhs (K,); width 2 or 3\n"
"(stencil entries used, = rows of the Newton band); ds (N,), du (2, nj, N), u0 (nj, N), eta, beta:\n"
"the objective; cap (m,) the bounds x̄; m = N - 1. All C-contiguous float64 but `first`.\n"
"mu_start is MU_WARM or MU_COLD. Returns (status, steps, rel_gap, rel_dual_gap, rel_resid), status\n"
"0 optimal, 1 inaccurate, 2 failed, 3 a non-finite Newton matrix (numpy's _factor raises there).");

static PyObject *py_interior_point(PyObject *self, PyObject *args, PyObject *kwargs)
{
    static char *keywords[] = {"first", "coef", "rhs", "width", "ds", "du", "u0", "eta", "beta", "cap", "x",
                               "gap_tol", "inaccurate_tol", "max_iter", "step_to_boundary", "armijo", "mu_start",
                               "balance", "resid_tol", NULL};
    Py_buffer first = {0}, coef = {0}, rhs = {0}, ds = {0}, du = {0}, u0 = {0}, cap = {0}, x = {0};
    int width;
    double eta, beta;
    Settings set;
    (void)self;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "y*y*y*iy*y*y*ddy*w*$ddlddddd:interior_point", keywords, &first,
                                     &coef, &rhs, &width, &ds, &du, &u0, &eta, &beta, &cap, &x, &set.gap_tol,
                                     &set.inaccurate_tol, &set.max_iter, &set.step_to_boundary, &set.armijo,
                                     &set.mu_start, &set.balance, &set.resid_tol))
        return NULL;
    PyObject *result = NULL;
    Py_ssize_t *at = NULL;
    Work wk = {0};
    const Py_ssize_t k = rhs.len / (Py_ssize_t)sizeof(double), n = ds.len / (Py_ssize_t)sizeof(double), m = n - 1;
    Py_ssize_t nj = 0;
    if (width != 2 && width != 3) {
        PyErr_SetString(PyExc_ValueError, "width must be 2 or 3");
        goto done;
    }
    if (m < 1 || k < 1) {
        PyErr_SetString(PyExc_ValueError, "need at least 2 segments and 1 row");
        goto done;
    }
    nj = u0.len / (Py_ssize_t)sizeof(double) / n;
    if (check_len(&first, k, "first") || check_len(&coef, 3 * k, "coef") || check_len(&rhs, k, "rhs") ||
        check_len(&du, 2 * nj * n, "du") || check_len(&u0, nj * n, "u0") || check_len(&cap, m, "cap") ||
        check_len(&x, m, "x"))
        goto done;
    /* Every row's stencil within the padded x: copied, so the checked indices are the ones used. */
    at = malloc((size_t)k * sizeof(Py_ssize_t));
    if (!at) {
        PyErr_NoMemory();
        goto done;
    }
    const int64_t *first_ = first.buf;
    for (Py_ssize_t r = 0; r < k; r++) {
        if (first_[r] < -PAD || first_[r] > m - 1) {
            PyErr_Format(PyExc_ValueError, "first[%zd] = %lld outside -2 ... m-1 = %zd", r, (long long)first_[r],
                         m - 1);
            goto done;
        }
        at[r] = (Py_ssize_t)first_[r] + PAD;
    }
    if (work_alloc(&wk, m, k, n, nj, width)) {
        PyErr_NoMemory();
        goto done;
    }
    const Rows rows = {m, k, width, at, coef.buf, rhs.buf};
    const Objective obj = {n, nj, ds.buf, du.buf, u0.buf, eta, beta};
    Outcome out = {FAILED, 0, NAN, NAN, NAN};
    memcpy(wk.xp + PAD, x.buf, (size_t)m * sizeof(double));
    Py_BEGIN_ALLOW_THREADS
    interior_point(&rows, &obj, cap.buf, &set, &wk, &out);
    Py_END_ALLOW_THREADS
    memcpy(x.buf, wk.xp + PAD, (size_t)m * sizeof(double));
    result = Py_BuildValue("ilddd", out.status, out.steps, out.rel_gap, out.rel_dual_gap, out.rel_resid);
done:
    free(wk.block);
    free(at);
    PyBuffer_Release(&first);
    PyBuffer_Release(&coef);
    PyBuffer_Release(&rhs);
    PyBuffer_Release(&ds);
    PyBuffer_Release(&du);
    PyBuffer_Release(&u0);
    PyBuffer_Release(&cap);
    PyBuffer_Release(&x);
    return result;
}

static PyMethodDef methods[] = {
    {"interior_point", (PyCFunction)(void (*)(void))py_interior_point, METH_VARARGS | METH_KEYWORDS,
     interior_point_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_ipm", "Phase 2 of workbench.planner.banded_backend (interior-point iterations) in C.",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__ipm(void) { return PyModule_Create(&module); }
