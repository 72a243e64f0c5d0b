"""What the command line prints for people to read: a plan's summary and a score's."""

from __future__ import annotations

from typing import Any

import numpy as np

from workbench.model.robot import JointLimits, RobotModel
from workbench.outputs.export import soil_samples
from workbench.outputs.text import signed
from workbench.planner.outcome import PlanOutcome, cycle_metrics
from workbench.planner.verify import ratio_names
from workbench.task.request import LIMIT_UNITS, PlanRequest, without_limit


def _per_tonne(energy: float, measure: str) -> str:
    """A cycle's energy per tonne in its unit: kJ/t for the pump's energy (J), s/t for the effort and torque
    measures (normalised: seconds)."""
    return f"{energy / 1e3:.3f} kJ/t" if measure == "hydraulic" else f"{energy:.3f} s/t"


def not_held(request: PlanRequest, limits: JointLimits) -> dict[str, np.ndarray]:
    """{kind: (n,) bool} the joint limits the plan is not held to: every joint's jerk with ``jerk`` off, its
    effort with ``ignore_torque``, and the joints ``limits`` hold to none (:func:`without_limit`)."""
    out = {}
    for kind in ("velocity", "acceleration", "jerk", "effort"):
        off = (kind == "jerk" and not request.jerk) or (kind == "effort" and request.ignore_torque)
        out[kind] = without_limit(limits, kind) | off
    return out


def plan_text(outcome: PlanOutcome, robot: RobotModel) -> str:
    """What ``workbench plan`` prints of an outcome planned on ``robot``: a few lines for the terminal."""
    joint_names = robot.joint_names
    lines = [f"status: {outcome.status.value}: {outcome.message}"]
    if outcome.samples is not None:
        ver, sol, ref = outcome.verification, outcome.solver, outcome.reference
        assert ver is not None and sol is not None and ref is not None, "a plan with samples was verified"
        energy = f"{outcome.energy:.1f} J" if outcome.request.energy == "hydraulic" else f"{outcome.energy:.4f} s"
        lines.append(
            f"duration {outcome.time_s:.3f} s, energy {energy} "
            f"(payload {outcome.request.payload_kg:g} kg, η₁ = {outcome.request.eta:g}, gravity {outcome.request.gravity})"
        )
        cut = outcome.request.soil_cut
        if cut is not None and outcome.robot is not None:
            depth, force, fill = soil_samples(outcome)
            lines.append(f"soil {outcome.request.soil}: the teeth up to {depth.max():.2f} m deep, the soil's force on "
                         f"them up to {np.linalg.norm(force, axis=1).max():.0f} N; the bucket took in {fill.max():.1f} kg "
                         f"(full: {cut.capacity_m3 * cut.density_kg_m3(outcome.robot):.0f} kg)")
        kinds = ("velocity", "acceleration", "jerk", "effort")
        lines.append(f"{'joint':14s} {'velocity':>9s} {'accel':>9s} {'jerk':>9s} {'effort':>9s}  (peak, % of limit)")
        assert outcome.limits is not None, "a plan with samples has its limits"
        free = not_held(outcome.request, outcome.limits)
        for i, name in enumerate(joint_names):
            cells = " ".join(f"{'—':>9s}" if free[k][i] else f"{100 * ver.ratios[k][i]:8.1f}%" for k in kinds)
            lines.append(f"{name:14s} {cells}")
        for kind in kinds:
            if free[kind].any():
                peaks = ", ".join(f"{joint_names[i]} {ver.peaks[kind][i]:.4g}" for i in np.flatnonzero(free[kind]))
                lines.append(f"{kind} not limited: peaks {peaks} {LIMIT_UNITS[kind]}")
        en = outcome.energies
        lines.append(
            f"energies: effort {en['effort']:.4f} s, torque {en['torque']:.4f} s, hydraulic {en['hydraulic_j'] / 1e3:.2f} kJ"
            f" (optimised: {outcome.request.energy}; objective references T {ref.time_s:.3f} s, "
            f"E {ref.energy:.4f})"
        )
        if "pump_power" in ver.ratios and outcome.power_w is not None:
            pressure = ", ".join(f"{100 * r:.0f}%" for r in ver.ratios["pressure"])
            lines.append(
                f"hydraulics: pressure {pressure} of relief, pump flow {100 * ver.ratios['pump_flow'][0]:.1f}%, "
                f"pump power {100 * ver.ratios['pump_power'][0]:.1f}% of {outcome.power_w / 1e3:g} kW"
            )
        c = cycle_metrics(outcome)
        if c is not None:
            legs = " + ".join(f"{t:.2f}" for t in c.leg_times_s)
            per_tonne = "" if c.energy_per_tonne is None else (
                f", energy {_per_tonne(c.energy_per_tonne, outcome.request.energy)} ({outcome.request.energy})"
                + ("" if c.pump_energy_kj_per_tonne is None else f", pump {c.pump_energy_kj_per_tonne:.1f} kJ/t"))
            passes = "" if c.passes_per_truck is None else f" ({c.passes_per_truck} to fill the truck)"
            lines.append(f"cycle: {c.cycle_time_s:.2f} s ({' + '.join(c.leg_names)}: {legs} s), "
                         f"{round(c.payload_kg, 1):g} kg per cycle{passes}, {c.tonnes_per_hour:.2f} t/h{per_tonne}")
        names = ratio_names(robot)
        unheld = {f"{names[k][i]} {k}" for k, mask in free.items() for i in np.flatnonzero(mask)}
        binding = [b for b in ver.binding(names) if b not in unheld]
        lines.append("binding: " + (", ".join(binding) if binding else "no limit within 1 %"))
        lines.append(
            f"solver {sol.backend}: {sol.solves} solves, {sol.scp_iterations} convex passes, "
            f"{sol.iterations} iterations, plan time {sol.plan_time_s:.3f} s; "
            f"path error {1000 * ver.path_error_m:.3f} mm"
        )
    return "\n".join(lines)


def score_text(doc: dict[str, Any]) -> str:
    """What ``workbench score`` prints of a score report ``doc`` (the report JSON's fields)."""
    lines: list[str] = []
    lost = doc["time_lost_fraction"]
    lines.append(f"score {doc['score']:.1f}: run {doc['operator_time_s']:.2f} s, optimum on its path "
                 f"{doc['optimal_time_s']:.2f} s, lost {signed(doc['time_lost_s'])} s"
                 + ("" if lost is None else f" ({100 * lost:.1f} %)"))
    for p in doc["phases"]:
        lines.append(f"  {p['name']:8s} {p['start_s']:7.2f}–{p['end_s']:7.2f} s: run {p['operator_time_s']:6.2f} s, "
                     f"optimum {p['optimal_time_s']:6.2f} s, lost {signed(p['time_lost_s']):>6} s ({p['found_by']})")
    for v in doc["violations"]:
        what = f"{v['ratio']:.2f} × its limit" if v["ratio"] is not None else f"clearance {v['clearance_m']:+.3f} m"
        lines.append(f"  broke {v['kind']} of {v['joint']} at t = {v['t_s']:.2f} s ({what})")
    if doc.get("fill_kg") is not None:
        lines.append(f"  the dig filled the bucket with {doc['fill_kg']:.1f} kg of {doc['request']['soil']}")
    lines.append(f"  path followed to {doc['path_error_mm']:.3f} mm")
    so = doc["scenario_optimum"]
    if so is not None and so["time_s"] is not None:
        lines.append(f"  optimum on the scenario's own waypoints {so['time_s']:.2f} s: the path chosen cost "
                     f"{signed(so['path_choice_cost_s'])} s")
    return "\n".join(lines)
