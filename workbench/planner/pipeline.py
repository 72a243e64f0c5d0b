"""The whole planning pipeline: request → path → dynamics → convex solves → verified trajectory.

:func:`plan` never raises for bad input or solver trouble: it returns a
:class:`~workbench.planner.outcome.PlanOutcome` whose ``status`` says what happened and ``message`` where.
A request with a dump waypoint is a loading cycle (:mod:`workbench.planner.cycle`), any other one path
(:mod:`workbench.planner.leg`). :class:`WarmPlanner` plans a series of nearby requests, each from the last.
"""

from __future__ import annotations

from workbench.model.robot import RobotModel
from workbench.planner import DEFAULT_BACKEND
from workbench.planner.cycle import plan_cycle
from workbench.planner.leg import plan_leg
from workbench.planner.outcome import CycleOutcome, PlanOutcome
from workbench.task.request import PlanRequest

MAX_WARM_CHAIN = 16  # warm-started plans in a row (WarmPlanner) before one from scratch


def plan(
    request: PlanRequest, robot: RobotModel, backend: str = DEFAULT_BACKEND, warm: PlanOutcome | None = None
) -> PlanOutcome:
    """Plan, time and verify ``request`` on ``robot``: a loading cycle leg by leg
    (:func:`~workbench.planner.cycle.plan_cycle`) if it has a dump waypoint, else one path
    (:func:`~workbench.planner.leg.plan_leg`, which says how the back ends and ``warm`` are used).
    """
    if request.dump_waypoint is not None:
        return plan_cycle(request, robot, backend, warm if isinstance(warm, CycleOutcome) else None)
    return plan_leg(request, robot, backend, warm)


class WarmPlanner:
    """:func:`plan` for a replanning session: each plan starts from the last good plan on its grid.

    Consecutive requests of an interactive session (drag steps, slider moves) are
    close, so the previous plan is a good start (see ``warm`` in :func:`plan`). The
    jerk and power rows make the problem non-convex, though: a warm start can end at
    another fixed point of the convex loop than a fresh plan of the same request (up
    to about 1 % in duration at small η₁).
    So once the requests settle, :meth:`settle` plans the last one afresh, and the
    rows' tightening, which only ever grows along a chain, is dropped after
    ``MAX_WARM_CHAIN`` warm plans in a row. For one caller at a time (the
    workbench's replanning thread).
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self._last: dict[int, tuple[PlanOutcome, int]] = {}  # grid → (last good plan, warm plans before it)

    def __call__(self, request: PlanRequest, backend: str = DEFAULT_BACKEND) -> PlanOutcome:
        last, chain = self._last.get(request.grid, (None, 0))
        warm = last if chain < MAX_WARM_CHAIN else None
        out = plan(request, self.robot, backend=backend, warm=warm)
        if out.ok:
            self._last[request.grid] = (out, 0 if warm is None else chain + 1)
        return out

    def settle(self, request: PlanRequest, backend: str, shown: PlanOutcome) -> PlanOutcome | None:
        """A fresh plan of ``request`` to show instead of ``shown`` (its warm-started plan) when the two
        differ by more than :data:`SETTLE_TOLERANCE` in duration or energy; None to keep ``shown``.

        Whatever the history of warm starts, the plan shown once the requests settle is then
        within the tolerance of a fresh plan of the same request. The fresh plan is the next
        warm start either way."""
        if not shown.ok or not shown.warm_started:
            return None
        fresh = plan(request, self.robot, backend=backend)
        if not fresh.ok:
            return None
        self._last[request.grid] = (fresh, 0)
        return fresh if plan_difference(shown, fresh) > SETTLE_TOLERANCE else None


SETTLE_TOLERANCE = 1e-3
"""Largest relative difference in duration or energy between the plan shown and a fresh plan."""


def plan_difference(a: PlanOutcome, b: PlanOutcome) -> float:
    """Largest relative difference of two plans' durations and energies."""
    return max(abs(a.time_s / b.time_s - 1), abs(a.energy / b.energy - 1) if b.energy else abs(a.energy))
