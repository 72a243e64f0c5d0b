"""The time–energy trade-off of one path: the front of (T, E) over η₁, per payload.

A *front* is the duration T (s) and energy E (s, the measure the request
optimises) of the plans of one request at several weights η₁ of
``η₁·T/T_ref + (1 − η₁)·E/E_ref``. Which η₁ it holds is decided here
(:func:`front_etas`: η₁ = 0 only where it is well posed, see
:attr:`~workbench.task.request.PlanRequest.eta_zero_well_posed`), and so is what
counts as *flat* (T moves less than :data:`FLAT_TOLERANCE` over η₁) and as
*monotone* (T falls and E rises as η₁ grows). The second axis is the payload
(:func:`front_payloads`): one front per load on the same path, so a heavier
load visibly costs time at η₁ < 1.

Pure Python; planning is the caller's (:func:`compute_front` takes the planner), so a front is computed the
same way in a process pool, on a cluster or in the workbench.

**Loading cycles.** A request with ``dump_waypoint`` (``truck-loading``) plans as a whole
cycle (:mod:`workbench.planner.cycle`), and its front is the cycle's: each point's ``time_s``
and ``energy`` are the cycle's totals (loaded leg, dump, return), and it carries the cycle's
metrics besides (:class:`FrontPoint`: ``cycle_time_s``, ``leg_times_s``, ``tonnes_per_hour``,
``energy_per_tonne``, ``pump_energy_kj_per_tonne``; None for a single path). For the
Trade-off tab of a cycle, :meth:`Front.axis` gives any of them per point, in η₁ order
(``front.axis("cycle_time_s")``, ``front.axis("energy_per_tonne")``), and
:meth:`PayloadFronts.values_at` a metric per payload at one η₁
(``fronts.values_at(0.5, "tonnes_per_hour")``); :attr:`Front.cycle` says which kind of front it
is. Flatness and monotonicity are the same rules on the same totals (the cycle time is the sum of
the legs' durations, ``time_s``). The energy per tonne is undefined without a payload (the empty
front of the payload axis): None there. The manual operator's cycle, for comparison, is
:func:`workbench.studies.baselines.manual_baseline`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from workbench.planner.outcome import PlanOutcome
    from workbench.task.request import PlanRequest

FRONT_ETAS = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0)
"""η₁ values of a front where η₁ = 0 is well posed."""
SMALLEST_ETA = 0.05
"""Replaces η₁ = 0 where it is ill-posed (the dynamic effort, or gravity compensated: infinitely slow)."""
FLAT_TOLERANCE = 0.01
"""A front whose duration moves less than this fraction over η₁ is called flat."""
OVERLOAD_KG = 150.0
"""The heavy load of the payload axis (kg): well above the rated payload, still within the arm's torques."""


def front_etas(zero_ok: bool, current: float | None = None) -> tuple[float, ...]:
    """The η₁ values of a front, ascending, with the plan's own ``current`` η₁.

    Args:
        zero_ok: η₁ = 0 is well posed (:attr:`PlanRequest.eta_zero_well_posed`); otherwise the
            smallest η₁ is :data:`SMALLEST_ETA` and a ``current`` of 0 is left out.
        current: η₁ of the plan on screen, or None.
    """
    etas = set(FRONT_ETAS if zero_ok else (SMALLEST_ETA, *FRONT_ETAS[1:]))
    if current is not None and (zero_ok or current != 0.0):
        etas.add(float(current))
    return tuple(sorted(etas))


def front_payloads(current: float, rated: float, overload: float = OVERLOAD_KG) -> tuple[float, ...]:
    """The payloads (kg) of the payload axis, ascending: empty, the current one, the rated one, an overload.

    The current payload is always one of them (its front is the one the plan on screen lies on);
    empty and rated bracket the machine's working range, the overload shows the trend beyond it.
    """
    return tuple(sorted({0.0, float(current), float(rated), float(overload)}))


def relative_spread(values: Iterable[float]) -> float:
    """max/min − 1 of the finite values (NaN with fewer than two, or a minimum ≤ 0)."""
    finite = [v for v in values if math.isfinite(v)]
    if len(finite) < 2 or min(finite) <= 0:
        return math.nan
    return max(finite) / min(finite) - 1


def is_flat(times: Iterable[float]) -> bool | None:
    """The durations move less than :data:`FLAT_TOLERANCE` (None with fewer than two finite ones)."""
    spread = relative_spread(times)
    return None if math.isnan(spread) else spread < FLAT_TOLERANCE


def is_monotone(values: Sequence[float], increasing: bool, rel_tol: float = 0.0) -> bool:
    """Each value at least (``increasing``) or at most the one before, within ``rel_tol`` of it."""
    pairs = zip(values, values[1:])
    if increasing:
        return all(b >= a - rel_tol * abs(a) for a, b in pairs)
    return all(b <= a + rel_tol * abs(a) for a, b in pairs)


CYCLE_AXES = ("cycle_time_s", "tonnes_per_hour", "energy_per_tonne", "pump_energy_kj_per_tonne")
"""The per-point metrics of a loading cycle's front (see :class:`FrontPoint`)."""
AXES = ("eta", "time_s", "energy", *CYCLE_AXES)
"""What :meth:`Front.axis` reads off the points."""


@dataclass(frozen=True)
class FrontPoint:
    """One plan of a front.

    Attributes:
        eta: its η₁.
        time_s: duration T (s), NaN if it has no plan; a cycle's total (= ``cycle_time_s``).
        energy: E (s), the request's energy measure, NaN if it has no plan; a cycle's total.
        status: the plan status (``ok``, ``infeasible``…).
        message: the planner's message.
        verified: its time-domain verification passed.
        cycle_time_s: a loading cycle's time (s), Σ ``leg_times_s``; None for a single path or no plan.
        leg_times_s: the cycle's (loaded leg, dump, return leg) durations (s); () for a single path.
        tonnes_per_hour: the cycle's payload per cycle at its cycle time, repeated (t/h); None as above.
        energy_per_tonne: the cycle's energy (the measure of ``energy``) per tonne loaded (its unit per
            t); None for a single path, no plan, or no payload.
        pump_energy_kj_per_tonne: the pump's energy over the cycle per tonne (kJ/t); None as above, or
            without a hydraulic model.
    """

    eta: float
    time_s: float
    energy: float
    status: str
    message: str = ""
    verified: bool = False
    cycle_time_s: float | None = None
    leg_times_s: tuple[float, ...] = ()
    tonnes_per_hour: float | None = None
    energy_per_tonne: float | None = None
    pump_energy_kj_per_tonne: float | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok" and math.isfinite(self.time_s)

    def value(self, axis: str) -> float:
        """The point's ``axis`` (one of :data:`AXES`) as a float, NaN where it has none."""
        if axis not in AXES:
            raise ValueError(f"axis: one of {AXES}, got {axis!r}")
        v = getattr(self, axis)
        return math.nan if v is None else float(v)

    @classmethod
    def of(cls, eta: float, outcome: PlanOutcome) -> FrontPoint:
        """The point of ``outcome``, planned at ``eta`` (a cycle's with its metrics)."""
        ver = outcome.verification
        from workbench.planner.outcome import cycle_metrics

        cycle = cycle_metrics(outcome)
        return cls(
            float(eta),
            float(outcome.time_s),
            float(outcome.energy),
            outcome.status.value,
            outcome.message,
            bool(ver is not None and ver.passed and outcome.ok),
            cycle_time_s=None if cycle is None else float(cycle.cycle_time_s),
            leg_times_s=() if cycle is None else tuple(float(t) for t in cycle.leg_times_s),
            tonnes_per_hour=None if cycle is None else float(cycle.tonnes_per_hour),
            energy_per_tonne=None if cycle is None or cycle.energy_per_tonne is None else float(cycle.energy_per_tonne),
            pump_energy_kj_per_tonne=None if cycle is None or cycle.pump_energy_kj_per_tonne is None
            else float(cycle.pump_energy_kj_per_tonne),
        )


@dataclass(frozen=True)
class Front:
    """The T–E front of one path and payload.

    Attributes:
        request: the request it is planned for (its η₁ is replaced by each of ``etas``).
        etas: η₁ values to compute, ascending.
        points: those computed so far, ascending in η₁.
        key: what identifies it for a cache (everything but η₁), or "".
    """

    request: PlanRequest
    etas: tuple[float, ...]
    points: tuple[FrontPoint, ...] = ()
    key: str = ""

    @property
    def payload_kg(self) -> float:
        return float(self.request.payload_kg)

    @property
    def cycle(self) -> bool:
        """It is a loading cycle's front (the request has a ``dump_waypoint``): its points carry the
        cycle's metrics."""
        return self.request.dump_waypoint is not None

    def axis(self, name: str, good_only: bool = True) -> tuple[float, ...]:
        """``name`` (one of :data:`AXES`: ``eta``, ``time_s``, ``energy``, ``cycle_time_s``,
        ``tonnes_per_hour``, ``energy_per_tonne``, ``pump_energy_kj_per_tonne``) of each point, ascending
        in η₁; of the good points only unless ``good_only`` is False (NaN where a point has none)."""
        return tuple(p.value(name) for p in (self.good if good_only else self.points))

    @property
    def complete(self) -> bool:
        return len(self.points) == len(self.etas)

    @property
    def progress(self) -> float:
        """Fraction of the points computed, in [0, 1]."""
        return len(self.points) / len(self.etas) if self.etas else 1.0

    @property
    def good(self) -> tuple[FrontPoint, ...]:
        return tuple(p for p in self.points if p.ok)

    def point(self, eta: float) -> FrontPoint | None:
        for p in self.points:
            if abs(p.eta - eta) < 1e-12:
                return p
        return None

    def spread(self) -> tuple[float, float]:
        """Relative spread (max/min − 1) of T and of E over the good points (NaN with fewer than two)."""
        good = self.good
        if len(good) < 2:
            return math.nan, math.nan
        return relative_spread(p.time_s for p in good), relative_spread(p.energy for p in good)

    @property
    def flat(self) -> bool | None:
        """The duration moves less than :data:`FLAT_TOLERANCE` over η₁ (None until complete)."""
        if not self.complete or len(self.good) < 2:
            return None
        return is_flat(p.time_s for p in self.good)

    def monotone(self, rel_tol: float = 1e-3) -> bool:
        """T falls and E rises as η₁ grows over the good points, within ``rel_tol`` (the jerk loop's 0.1 %)."""
        good = self.good
        return is_monotone([p.time_s for p in good], False, rel_tol) and is_monotone(
            [p.energy for p in good], True, rel_tol
        )


@dataclass(frozen=True)
class PayloadFronts:
    """The fronts of one path at several payloads, and the plan on screen among them.

    Attributes:
        fronts: one per payload, ascending in payload.
        payload_kg: the plan's payload (kg): one of the fronts'.
        eta: the plan's η₁ (a point of that front once computed).
        key: what identifies the set (everything but η₁ and the payload), or "".
    """

    fronts: tuple[Front, ...]
    payload_kg: float
    eta: float | None = None
    key: str = ""

    @property
    def current(self) -> Front | None:
        """The front at the plan's payload."""
        return next((f for f in self.fronts if abs(f.payload_kg - self.payload_kg) < 1e-9), None)

    @property
    def payloads(self) -> tuple[float, ...]:
        return tuple(f.payload_kg for f in self.fronts)

    @property
    def complete(self) -> bool:
        return all(f.complete for f in self.fronts)

    @property
    def progress(self) -> float:
        """Fraction of all points computed, in [0, 1]."""
        total = sum(len(f.etas) for f in self.fronts)
        return sum(len(f.points) for f in self.fronts) / total if total else 1.0

    def times_at(self, eta: float) -> tuple[tuple[float, float], ...]:
        """(payload kg, T s) of the good points at ``eta``, ascending in payload."""
        return self.values_at(eta, "time_s")

    def values_at(self, eta: float, axis: str) -> tuple[tuple[float, float], ...]:
        """(payload kg, ``axis`` of :data:`AXES`) of the good points at ``eta``, ascending in payload
        (a cycle's ``tonnes_per_hour`` against payload, say); points without the metric are left out."""
        out = []
        for f in self.fronts:
            p = f.point(eta)
            if p is not None and p.ok and math.isfinite(v := p.value(axis)):
                out.append((f.payload_kg, v))
        return tuple(out)


PlanFn = Callable[["PlanRequest"], "PlanOutcome"]


def compute_front(request: PlanRequest, plan: PlanFn, etas: tuple[float, ...] | None = None, key: str = "") -> Front:
    """Plan ``request`` at each η₁ of ``etas`` (default :func:`front_etas` of the request) and return the front."""
    if etas is None:
        etas = front_etas(request.eta_zero_well_posed)
    points = tuple(FrontPoint.of(eta, plan(request.updated(eta=eta))) for eta in etas)
    return Front(request, etas, points, key)
