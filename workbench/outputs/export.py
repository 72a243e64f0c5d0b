"""Trajectory file (JSON, ``excavator-workbench/trajectory@1``) and CSV, from a plan outcome."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from workbench.planner.outcome import CycleOutcome, PlanOutcome
from workbench.task.scenario import TRAJECTORY_FORMAT as FORMAT


class ExportError(ValueError):
    """A trajectory cannot be written as strict JSON or CSV (a non-finite value); the message says where."""


def trajectory_document(outcome: PlanOutcome, joint_names: tuple[str, ...]) -> dict[str, Any]:
    """The trajectory file as a dict (its fields: docs/trajectory.md); the outcome must hold samples."""
    sm, ver, solver, req = outcome.samples, outcome.verification, outcome.solver, outcome.request
    problem, path, limits, b = outcome.problem, outcome.path, outcome.limits, outcome.b
    if sm is None or ver is None or solver is None or problem is None or path is None or limits is None or b is None:
        raise ValueError(f"no trajectory to export: {outcome.message}")
    s_grid = problem.s
    q_grid = path.evaluate(s_grid)[0]
    return {
        "format": FORMAT,
        "joint_names": list(joint_names),
        "duration_s": outcome.time_s,
        "sample_rate_hz": sm.rate_hz,
        "t": sm.t.tolist(),
        "q": sm.q.tolist(),
        "qd": sm.qd.tolist(),
        "qdd": sm.qdd.tolist(),
        "qddd": sm.qddd.tolist(),
        "tau": sm.tau.tolist(),
        "limits": limits.as_dict(),
        "limit_set": req.limit_set,
        "gravity": req.gravity,
        "payload_kg": req.payload_kg,
        "eta": req.eta,
        "grid": req.grid,
        "path": {"s": s_grid.tolist(), "q": q_grid.tolist(), "b": b.tolist()},
        "metrics": {
            "time_s": outcome.time_s,
            "energy": outcome.energy,
            **{f"peak_{k}": ver.peaks[k].tolist() for k in ("velocity", "acceleration", "jerk", "effort")},
            "ratios": {k: v.tolist() for k, v in ver.ratios.items()},
            "path_error_m": ver.path_error_m,
            "verified": ver.passed,
            "energies": {k: _finite_or_none(v) for k, v in outcome.energies.items()},
            "hydraulic_energy_j": _finite_or_none(outcome.energies.get("hydraulic_j", float("nan"))),
            "peak_pump_power_w": None if outcome.hydraulic is None else float(outcome.hydraulic.pump_power.max()),
        },
        "objective": {
            "measure": req.energy,
            "eta": req.eta,
            "solver_weight": problem.eta,
            **(outcome.reference.as_dict() if outcome.reference is not None else {}),
        },
        **({"hydraulics": hydraulics_block(outcome)} if outcome.hydraulic is not None else {}),
        **({"cycle": cycle_block(outcome)} if isinstance(outcome, CycleOutcome) else {}),
        **({"soil": soil_block(outcome)} if req.soil_cut is not None else {}),
        "solver": {
            "backend": solver.backend,
            "status": solver.status,
            "iterations": solver.iterations,
            "scp_iterations": solver.scp_iterations,
            "solves": solver.solves,
            "jerk_method": solver.jerk_method,
            "plan_time_s": solver.plan_time_s,
        },
        "request": req.to_dict(),
    }


def cycle_block(outcome: CycleOutcome) -> dict[str, Any]:
    """A loading cycle's metrics and where each leg starts on the joined clock."""
    if outcome.cycle is None or outcome.samples is None:
        raise ValueError(f"not a planned cycle: {outcome.message}")
    starts = outcome.leg_starts_s()
    names = outcome.cycle.leg_names
    return {
        **outcome.cycle.as_dict(),
        "legs": [{"name": name, "start_s": float(start), "duration_s": leg.time_s, "payload_kg": leg.request.payload_kg,
                  "waypoints": [list(w) for w in leg.request.waypoints], "energy": leg.energy}
                 for name, start, leg in zip(names, starts, outcome.legs)],
    }


def soil_samples(outcome: PlanOutcome) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample of a plan that cuts soil: the teeth's depth in it (K,) (m), its force on them (K, 3) (N,
    against their motion) and the soil in the bucket (K,) (kg); in a cycle only its dig cuts."""
    cut, sm = outcome.request.soil_cut, outcome.samples
    if cut is None or sm is None or outcome.robot is None:
        raise ValueError(f"no soil cut to export: {outcome.message}")
    if not isinstance(outcome, CycleOutcome) or outcome.cycle is None:
        depth, force, _ = cut.along(outcome.robot, sm.q, sm.qd)
        fill = cut.fill_kg(outcome.robot, sm.q)
    else:  # the dig cuts; the loaded leg and the dump carry what it took in; the return is empty
        rows, names = outcome.leg_rows(), outcome.cycle.leg_names
        depth, force, fill = np.zeros(len(sm.t)), np.zeros((len(sm.t), 3)), np.zeros(len(sm.t))
        dig = rows[names.index("dig")]
        depth[dig], force[dig], _ = cut.along(outcome.robot, sm.q[dig], sm.qd[dig])
        fill[dig] = cut.fill_kg(outcome.robot, sm.q[dig])
        carried = outcome.cycle.payload_kg - outcome.request.payload_kg
        for name in ("loaded", "dump"):
            fill[rows[names.index(name)]] = carried
    return depth, force, fill


def soil_block(outcome: PlanOutcome) -> dict[str, Any]:
    """The soil the path (or a cycle's dig) cuts, where, with which blade, and per sample the teeth's depth in
    it, its force on them (against their motion) and the soil in the bucket (:func:`soil_samples`)."""
    depth, force, fill = soil_samples(outcome)
    cut = outcome.request.soil_cut
    assert cut is not None  # soil_samples refused a plan without one
    soil = cut.soil
    return {
        "name": soil.name,
        "unit_weight_n_m3": soil.unit_weight_n_m3,
        "cohesion_pa": soil.cohesion_pa,
        "friction_deg": math.degrees(soil.friction_rad),
        "metal_friction_deg": math.degrees(soil.metal_friction_rad),
        "adhesion_pa": soil.adhesion_pa,
        "surcharge_pa": soil.surcharge_pa,
        "surface_z_m": cut.region.surface_z_m,
        "x_m": list(cut.region.x_m),
        "y_m": list(cut.region.y_m),
        "bucket_width_m": cut.width_m,
        "rake_deg": math.degrees(cut.rake_rad),
        "capacity_m3": cut.capacity_m3,
        "fill_kg": fill.tolist(),
        "depth_m": depth.tolist(),
        "tip_force_n": force.tolist(),
        "peak_tip_force_n": float(np.linalg.norm(force, axis=1).max(initial=0.0)),
    }


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def hydraulics_block(outcome: PlanOutcome) -> dict[str, Any]:
    """Cylinder and pump samples of the plan (rows per sample, SI units) and the limits they respect."""
    hyd, model = outcome.hydraulic, outcome.hydraulic_model
    if hyd is None or model is None:
        raise ValueError(f"no hydraulic samples to export: {outcome.message}")
    return {
        "cylinder_names": list(model.actuator_names),
        "length": hyd.length.tolist(),
        "cap_pressure": hyd.cap_pressure.tolist(),
        "rod_pressure": hyd.rod_pressure.tolist(),
        "flow": hyd.flow.tolist(),
        "pump_pressure": hyd.pump_pressure.tolist(),
        "pump_flow": hyd.pump_flow.tolist(),
        "pump_power": hyd.pump_power.tolist(),
        "limits": {
            "relief_pa": model.pump.relief_pa,
            "actuator_relief_pa": model.relief_pa.tolist(),
            "max_flow_m3s": model.pump.max_flow_m3s,
            "margin_pa": model.pump.margin_pa,
            "power_w": outcome.power_w,
            "limited": outcome.request.hydraulics,
        },
    }


def trajectory_json(outcome: PlanOutcome, joint_names: tuple[str, ...]) -> str:
    """The trajectory file's text: strict JSON; a non-finite value is an :class:`ExportError` naming its key."""
    return strict_json(trajectory_document(outcome, joint_names), "trajectory")


def strict_json(document: Any, what: str, indent: int | None = None) -> str:
    """``json.dumps(document, allow_nan=False)``; :class:`ExportError` names the first non-finite value."""
    try:
        return json.dumps(document, allow_nan=False, indent=indent)
    except ValueError:
        where = first_non_finite(document)
        raise ExportError(f"{what}: {where or 'a value'} is not finite, so it cannot be written as JSON") from None


def first_non_finite(node: Any, where: str = "") -> str | None:
    """JSON-path-like name of the first NaN or ±inf in a document of dicts, lists and numbers, or None."""
    if isinstance(node, float):
        return (where or "the value") + f" = {node}" if not math.isfinite(node) else None
    if isinstance(node, dict):
        items = ((f"{where}.{k}" if where else str(k), v) for k, v in node.items())
    elif isinstance(node, (list, tuple)):
        if node and all(isinstance(v, float) for v in node):  # rows of numbers: one vectorised check
            bad = np.flatnonzero(~np.isfinite(np.asarray(node)))
            return f"{where}[{bad[0]}] = {node[bad[0]]}" if len(bad) else None
        items = ((f"{where}[{k}]", v) for k, v in enumerate(node))
    else:
        return None
    for key, value in items:
        found = first_non_finite(value, key)
        if found:
            return found
    return None


def trajectory_csv(outcome: PlanOutcome, joint_names: tuple[str, ...]) -> str:
    """Columns ``t``, then ``q_<joint>``, ``qd_<joint>``, ``qdd_<joint>``, ``qddd_<joint>``, ``tau_<joint>``."""
    sm = outcome.samples
    if sm is None:
        raise ValueError(f"no trajectory to export: {outcome.message}")
    blocks = [("q", sm.q), ("qd", sm.qd), ("qdd", sm.qdd), ("qddd", sm.qddd), ("tau", sm.tau)]
    header = ["t"] + [f"{name}_{j}" for name, _ in blocks for j in joint_names]
    table = np.column_stack([sm.t] + [values for _, values in blocks])
    bad = np.argwhere(~np.isfinite(table))
    if len(bad):
        row, col = bad[0]
        raise ExportError(f"trajectory CSV: {header[col]} at row {row} is {table[row, col]}, not a finite number")
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[repr(float(v)) for v in row] for row in table])
    return buf.getvalue()


def write_text_atomically(path: str | Path, text: str | bytes) -> None:
    """Write via ``<name>.part`` renamed into place: a failure leaves neither half a file nor the ``.part``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    try:
        if isinstance(text, bytes):
            tmp.write_bytes(text)
        else:
            tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
