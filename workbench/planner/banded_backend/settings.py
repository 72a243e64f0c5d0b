"""Every numeric setting of the banded back end, in one frozen dataclass.

Both implementations of phase 2 read them from here: the numpy iterations
(:mod:`.iterations`) directly, the C kernel (:mod:`.kernel`) as arguments of
its entry point, so the kernel holds no numeric constant of its own. Tolerances
are relative (to |f|, to a row's normalised bound of 1, or to the sizes of the
terms of a residual) unless a field says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Settings:
    """Tolerances, limits and step rules of the banded interior-point method."""

    gap_tol: float = 1e-8
    """"optimal": the bound on f(x) − f* (or the duality gap, with the dual residual at rounding
    level) below this × |f|."""
    inaccurate_tol: float = 1e-5
    """The same for "inaccurate", when the iterations stall or run out."""
    inaccurate_resid: float = 1e3
    """"inaccurate" by the duality gap also needs the dual residual below this × ``resid_tol``."""
    resid_tol: float = 1e-10
    """Dual residual ‖∇f + Aᵀλ‖∞ over ‖∇f‖∞ + ‖|A|ᵀλ‖∞ counted as zero."""
    f_floor: float = 1e-12
    """|f| (s) below this counts as this in the relative tests."""
    max_iter: int = 150
    """Newton steps of phase 2."""
    step_to_boundary: float = 0.99
    """Fraction of the step to the nearest row boundary (primal and dual)."""
    armijo: float = 1e-4
    """Sufficient-decrease factor of the line searches (phase 1 and the merit of phase 2)."""
    alpha_min: float = 1e-10
    """Phase 2's line search gives up below this step."""
    merit_rounding: float = 1e-14
    """A change of the merit within this × |merit| is accepted (it is rounding)."""
    mu_cold: float = 100.0
    """Initial duality gap K·μ₀ over |f| from a cold start: start well centred."""
    mu_warm: float = 0.1
    """The same from a warm start: a warm start is near the optimum, so it starts less centred and
    closes the gap in fewer steps."""
    balance: float = 0.1
    """σμ·K stays at least this × the dual-residual part of the gap bound."""
    clip_band: float = 1e10
    """Every λ·s stays within this factor of their mean (guards D = λ/s)."""
    factor_tries: int = 6
    """Cholesky factorisations tried, the first without a ridge."""
    ridge_first: float = 1e-14
    """First ridge added to the diagonal, × max |diagonal| of the Newton matrix."""
    ridge_growth: float = 100.0
    """The ridge grows by this factor per retry."""
    max_phase_one: int = 300
    """Newton steps of phase 1."""
    phase_one_centring: int = 50
    """Newton steps per barrier weight ρ in phase 1."""
    phase_one_decrement: float = 1e-9
    """Phase 1 is centred for its ρ when half the Newton decrement is below this."""
    phase_one_alpha_min: float = 1e-12
    """Phase 1's line search stops halving below this step."""
    feas_tol: float = 1e-9
    """Phase 1: accuracy to which the least possible row violation is found."""
    relax: float = 1e-8
    """Rows violated by at most this (of their bound; no strict interior) are loosened by this beyond the
    least violation, cf. Clarabel's tol_feas 1e-7."""
    x_cap: float = 1e6
    """Upper bound on x = b/β where b_max is infinite (as in the reference back end)."""
    cold_shrink: float = 0.5
    """Cold start: this fraction of the largest feasible scaling of a profile."""
    warm_pull: float = 0.05
    """Share of the cold start mixed into a warm start (beyond what feasibility needs)."""
    screen_room: float = 0.5
    """With a warm start, acceleration and torque rows with more slack than this (of their
    normalised bound) on both sides there are left out."""
    max_screens: int = 2
    """Screened solves whose solution breaks a left-out row before all rows are taken."""


DEFAULT = Settings()
"""The settings :func:`workbench.planner.banded_backend.solve` uses."""
