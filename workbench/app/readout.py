"""What the user reads: the readout of the plan on screen, the status line, faults (strings only)."""

from __future__ import annotations

from dataclasses import dataclass

from workbench.app.state import Change
from workbench.app.view import PlanView, binding_shares, binding_text
from workbench.outputs.look import LEG_COLORS
from workbench.outputs.text import signed
from workbench.planner.outcome import CycleMetrics, PlanOutcome, cycle_metrics
from workbench.task.request import without_limit

ENERGY_NAMES = {"effort": "dynamic effort ∫Σ((τ−g)/τ̄)² dt", "torque": "torque² ∫Σ(τ/τ̄)² dt"}


def energies_line(energies: dict[str, float]) -> str:
    """All three energy measures of a plan: effort and torque² (s), hydraulic energy (kJ)."""
    parts = []
    if "effort" in energies:
        parts.append(f"effort {energies['effort']:.3f} s")
    if "torque" in energies:
        parts.append(f"torque² {energies['torque']:.3f} s")
    if "hydraulic_j" in energies:
        parts.append(f"hydraulic {energies['hydraulic_j'] / 1e3:.2f} kJ")
    return "Energies: " + " · ".join(parts) if parts else ""


KIND_HEADERS = (("velocity", "velocity"), ("acceleration", "accel."), ("jerk", "jerk"), ("effort", "torque"))


@dataclass(frozen=True)
class Fault:
    """Why the newest request has no plan on screen.

    Attributes:
        status: the plan status (e.g. ``unreachable``).
        message: the planner's message (what and where).
        waypoints: 0-based waypoints to mark (the culprit, or both ends of a bad segment).
        change: the edit that led to it, if known.
    """

    status: str
    message: str
    waypoints: frozenset[int] = frozenset()
    change: Change | None = None

    @property
    def title(self) -> str:
        return f"No plan: {self.status}"

    def body(self) -> str:
        after = f" (after {self.change.detail})" if self.change is not None and self.change.detail else ""
        return f"{self.message}{after}. The last good plan stays on screen."


def _head(message: str) -> str:
    """A planner message's what, before its where and figures (``payload 300 kg is too heavy``)."""
    return message.split(":", 1)[0].strip()


def locate_fault(outcome: PlanOutcome, change: Change | None = None, standing: Fault | None = None) -> Fault:
    """The fault of a failed outcome, with the waypoints to mark.

    The planner names an unreachable waypoint or a segment that leaves the
    workspace; otherwise the waypoint just edited, if any, is the culprit, unless
    the fault already ``standing`` before that edit (the same status and the same what,
    caused by a setting such as the payload) is still the cause: then it keeps that
    setting's edit as its cause and marks no waypoint.
    """
    marks: set[int] = set()
    if outcome.waypoint is not None:
        marks.add(outcome.waypoint)
    if outcome.segment is not None:
        marks.update((outcome.segment, outcome.segment + 1))
    if (
        not marks
        and standing is not None
        and standing.change is not None
        and standing.change.waypoint is None
        and standing.status == outcome.status.value
        and _head(standing.message) == _head(outcome.message)
    ):
        change = standing.change
    if not marks and change is not None and change.waypoint is not None:
        marks.add(change.waypoint)
    return Fault(outcome.status.value, outcome.message, frozenset(marks), change)


def actuator_label(name: str) -> str:
    """``boom_cylinder`` → ``boom``, ``swing_motor`` → ``swing motor`` (the readout's short names)."""
    return name.removesuffix("_cylinder").replace("_", " ")


def cycle_line(cycle: CycleMetrics, measure: str) -> str:
    """A loading cycle's figures: cycle time (each leg's), payload a cycle, tonnes per hour, energy per tonne."""
    legs = " + ".join(f"{t:.2f}" for t in cycle.leg_times_s)
    unit = "kJ" if measure == "hydraulic" else "s"
    names = " + ".join(f'<span style="color:rgb{color}">■</span> {name}'  # the legs' colours in the 3D view
                       for name, color in ((name, LEG_COLORS[name]) for name in cycle.leg_names))
    parts = [f"**Cycle: {cycle.cycle_time_s:.2f} s** ({names} {legs} s)",
             f"{round(cycle.payload_kg, 1):g} kg a cycle"
             + ("" if cycle.passes_per_truck is None else f" ({cycle.passes_per_truck} to fill the truck)"),
             f"**{cycle.tonnes_per_hour:.2f} t/h**"]
    if cycle.energy_per_tonne is not None:
        per_tonne = cycle.energy_per_tonne / 1e3 if measure == "hydraulic" else cycle.energy_per_tonne
        parts.append(f"energy {per_tonne:.3g} {unit}/t")
    if cycle.pump_energy_kj_per_tonne is not None:
        parts.append(f"pump {cycle.pump_energy_kj_per_tonne:.0f} kJ/t")
    return " · ".join(parts)


def _pct(ratio: float) -> str:
    return f"{100 * ratio:.0f} %"


def readout_markdown(view: PlanView, joint_labels: tuple[str, ...], reference: PlanView | None = None) -> str:
    """Duration, energy, peaks as % of the limits, solver figures and verification of the plan on screen."""
    out = view.outcome
    ver, sol = out.verification, out.solver
    assert ver is not None and sol is not None, "a plan view is made of a solved and checked plan"
    measure = out.request.energy
    lines = [
        f"**Duration: {view.duration:.2f} s** · Energy: {view.energy:.3f} s "
        f"(optimised: {ENERGY_NAMES.get(measure, measure)})"
    ]
    metrics = cycle_metrics(out)
    if metrics is not None:
        lines.append(cycle_line(metrics, measure))
    if out.energies:
        lines.append(energies_line(out.energies))
    if view.ratios is not None:
        lines.append(binding_text(binding_shares(view.ratios)))
    if reference is not None:
        dt = view.duration - reference.duration
        de = view.energy - reference.energy
        lines.append(
            f"vs reference ({reference.duration:.2f} s, {reference.energy:.3f} s): ΔT {signed(dt)} s · ΔE {signed(de, 3)} s"
        )
    req = out.request
    lines.append(
        f"payload {req.payload_kg:g} kg · η₁ {req.eta:g} · gravity {req.gravity} · "
        f"{req.limit_set} limits · jerk {'limited' if req.jerk else 'free'} · grid {req.grid}"
        + (f" · pump power {out.power_w / 1e3:g} kW" if out.power_w is not None else " · no hydraulic limits")
        + (f" · cutting {req.soil}" if req.soil != "none" else "")
        + (" (preview)" if view.preview else "")
    )
    lines.append("")
    lines.append("| peak / limit | " + " | ".join(h for _, h in KIND_HEADERS) + " |")
    lines.append("|---|" + "---:|" * len(KIND_HEADERS))
    limits = out.limits
    free = {kind: without_limit(limits, kind) if limits is not None else [False] * len(joint_labels)
            for kind, _ in KIND_HEADERS}
    for j, name in enumerate(joint_labels):
        cells = " | ".join("no limit" if free[kind][j] else _pct(ver.ratios[kind][j]) for kind, _ in KIND_HEADERS)
        lines.append(f"| {name} | {cells} |")
    if "pressure" in ver.ratios:
        pressure = " / ".join(_pct(r) for r in ver.ratios["pressure"])
        names = " / ".join(actuator_label(n) for n in view.actuator_names) or "per actuator"
        lines.append("")
        lines.append(
            f"Hydraulic peaks: pressure {pressure} of relief ({names}) · "
            f"pump flow {_pct(ver.ratios['pump_flow'][0])} · pump power {_pct(ver.ratios['pump_power'][0])}"
        )
    lines.append("")
    lines.append(
        f"Solver {sol.backend}: {sol.plan_time_s:.2f} s · jerk-loop iterations {sol.scp_iterations} · "
        f"{sol.solves} solves"
    )
    verdict = "**Verification: passed**" if ver.passed else "**Verification: FAILED** — " + "; ".join(ver.failures())
    lines.append(f"{verdict} · path error {1000 * ver.path_error_m:.2f} mm")
    return _join(lines)


def _join(lines: list[str]) -> str:
    """Markdown with each line on its own line (hard breaks), tables left alone."""
    out = []
    for i, line in enumerate(lines):
        table = line.startswith("|")
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        out.append(line if table or not line or not nxt or nxt.startswith("|") else line + "  ")
    return "\n".join(out)


STATUS_LINE = '<div style="white-space:nowrap;overflow:hidden;text-overflow:ellipsis;line-height:1.5em">{}</div>'
"""One line of the status: never wrapped (a long one ends in "…"), so the status is always two lines high."""


def status_markdown(busy: str | None, fault: Fault | None, have_plan: bool) -> str:
    """Always two one-line rows above the controls, so they never move: planning or ready, then the fault's title
    (its message is in the tab's notification) or that the plan on screen is the current one."""
    first = f"<b>{busy}</b>" if busy else (
        "Ready: the plan on screen is verified." if have_plan else "Waiting for the first plan…")
    second = (f"<b>⚠ {fault.title}</b>: the last good plan stays on screen" if fault is not None
              else "The settings shown are planned." if have_plan else "&nbsp;")
    return STATUS_LINE.format(first) + STATUS_LINE.format(second)
