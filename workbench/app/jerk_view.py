"""The jerk comparison: the plan on screen beside its counterpart with the jerk limit the other way.

Jerk-free if the plan is jerk-limited, and vice versa, at the plan's grid: duration,
energy and each joint's peak velocity, acceleration and jerk as a fraction of its
limit (the paper's Tables 5–7). :class:`PlanSummary` is what crosses from the
analysis worker; :func:`jerk_markdown` is the Jerk tab's text. Pure (strings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from workbench.planner.outcome import PlanOutcome
from workbench.task.request import PlanRequest, without_limit

PEAK_KINDS = ("velocity", "acceleration", "jerk")


def fmt(x: float, digits: int) -> str:
    """``x`` with ``digits`` decimals, or a dash when it is not finite."""
    return "—" if not math.isfinite(x) else f"{x:.{digits}f}"


@dataclass(frozen=True)
class PlanSummary:
    """What the comparison shows of one plan.

    Attributes:
        jerk: planned with the jerk limit.
        status: plan status; ``message``: the planner's message.
        time_s, energy: duration (s) and energy (s).
        ratios: {kind: (n,)} peak / limit per joint for velocity, acceleration, jerk.
        verified: its verification passed (the jerk-free plan is checked without the jerk limit).
        unlimited: {kind: (n,)} per joint, whether the plan holds it to no limit of the kind (the machine set's
            arm velocity and acceleration): its share of the value standing for none means nothing.
    """

    jerk: bool
    status: str
    message: str
    time_s: float = math.nan
    energy: float = math.nan
    ratios: dict[str, tuple[float, ...]] = field(default_factory=dict)
    verified: bool = False
    unlimited: dict[str, tuple[bool, ...]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @classmethod
    def of(cls, outcome: PlanOutcome) -> PlanSummary:
        ver = outcome.verification
        ratios = {k: tuple(float(v) for v in ver.ratios[k]) for k in PEAK_KINDS} if ver is not None else {}
        return cls(
            bool(outcome.request.jerk),
            outcome.status.value,
            outcome.message,
            float(outcome.time_s),
            float(outcome.energy),
            ratios,
            bool(ver is not None and ver.passed and outcome.ok),
            {} if outcome.limits is None else
            {k: tuple(bool(v) for v in without_limit(outcome.limits, k)) for k in PEAK_KINDS},
        )


@dataclass(frozen=True)
class JerkComparison:
    """The plan on screen and its counterpart with the jerk limit the other way.

    Attributes:
        key: request key of the plan on screen.
        request: its request.
        limited, free: the jerk-limited and the jerk-free plan.
    """

    key: str
    request: PlanRequest
    limited: PlanSummary
    free: PlanSummary


def _pct(x: float) -> str:
    if not math.isfinite(x):
        return "—"
    return f"{round(100 * x) + 0:,d} %"  # + 0: no "-0 %"


def _change(new: float, old: float) -> str:
    """Relative change of the jerk-limited value against the jerk-free one."""
    if not (math.isfinite(new) and math.isfinite(old)) or old == 0:
        return ""
    change = round(100 * (new / old - 1))
    return f"{change:+d} %" if change else "0 %"  # no "-0 %" for a change under half a percent


def jerk_markdown(comparison: JerkComparison | None, joint_labels: tuple[str, ...], pending: bool = False) -> str:
    """The jerk tab: both plans side by side, like the paper's Tables 5–7."""
    if comparison is None:
        return "*Computing the comparison…*" if pending else "The comparison is computed after the first full plan."
    lim, free = comparison.limited, comparison.free
    req = comparison.request
    head = (
        f"**Jerk-limited vs jerk-free** for the plan on screen (payload {req.payload_kg:g} kg, η₁ {req.eta:g}, "
        f"gravity {req.gravity}, grid {req.grid}); peaks as % of each joint's limit, measured on the "
        f"{req.sample_rate_hz:g} Hz samples."
    )
    lines = [head]
    if pending:
        lines.append("*Updating…*")
    lines.append("")
    lines.append("| | jerk-limited | jerk-free | change |")
    lines.append("|---|---:|---:|---:|")
    lines.append(
        f"| duration (s) | {fmt(lim.time_s, 3)} | {fmt(free.time_s, 3)} | {_change(lim.time_s, free.time_s)} |"
    )
    lines.append(
        f"| energy (s) | {fmt(lim.energy, 4)} | {fmt(free.energy, 4)} | {_change(lim.energy, free.energy)} |"
    )
    names = {"velocity": "velocity", "acceleration": "accel.", "jerk": "jerk"}
    for kind in PEAK_KINDS:
        for j, joint in enumerate(joint_labels):
            if lim.unlimited.get(kind, ())[j : j + 1] == (True,):
                lines.append(f"| {joint} {names[kind]} | no limit | no limit | |")
                continue
            a = lim.ratios[kind][j] if kind in lim.ratios else math.nan
            b = free.ratios[kind][j] if kind in free.ratios else math.nan
            lines.append(f"| {joint} {names[kind]} | {_pct(a)} | {_pct(b)} | {_change(a, b)} |")
    lines.append(
        f"| verified | {'yes' if lim.verified else 'no'} | {'yes' if free.verified else 'no'} (jerk not limited) | |"
    )
    lines.append("")
    if lim.ok and free.ok:
        lines.append(
            f"The jerk limit costs {fmt(lim.time_s - free.time_s, 2)} s "
            f"({_change(lim.time_s, free.time_s)} duration). Without it the acceleration jumps between path "
            "segments, so the jerk measured on the samples is bounded only by the sample clock."
        )
    for s, name in ((lim, "jerk-limited"), (free, "jerk-free")):
        if not s.ok:
            lines.append(f"The {name} plan failed: {s.status}: {s.message}")
    return "\n".join(lines)
