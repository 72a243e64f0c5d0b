"""Trajectory file (JSON, ``excavator-workbench/trajectory@1``) and CSV, from a plan outcome."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from workbench.planner.pipeline import PlanOutcome

FORMAT = "excavator-workbench/trajectory@1"


def trajectory_document(outcome: PlanOutcome, joint_names: tuple[str, ...]) -> dict[str, Any]:
    """The trajectory file as a dict (SPEC §5); the outcome must hold samples."""
    if outcome.samples is None or outcome.verification is None or outcome.solver is None:
        raise ValueError(f"no trajectory to export: {outcome.message}")
    sm, ver, req = outcome.samples, outcome.verification, outcome.request
    s_grid = outcome.problem.s
    q_grid = outcome.path.evaluate(s_grid)[0]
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
        "limits": outcome.limits.as_dict(),
        "gravity": req.gravity,
        "payload_kg": req.payload_kg,
        "eta": req.eta,
        "grid": req.grid,
        "path": {"s": s_grid.tolist(), "q": q_grid.tolist(), "b": outcome.b.tolist()},
        "metrics": {
            "time_s": outcome.time_s,
            "energy": outcome.energy,
            **{f"peak_{k}": ver.peaks[k].tolist() for k in ("velocity", "acceleration", "jerk", "effort")},
            "ratios": {k: v.tolist() for k, v in ver.ratios.items()},
            "path_error_m": ver.path_error_m,
            "verified": ver.passed,
        },
        "solver": {
            "backend": outcome.solver.backend,
            "status": outcome.solver.status,
            "iterations": outcome.solver.iterations,
            "scp_iterations": outcome.solver.scp_iterations,
            "solves": outcome.solver.solves,
            "plan_time_s": outcome.solver.plan_time_s,
        },
        "request": req.to_dict(),
    }


def trajectory_json(outcome: PlanOutcome, joint_names: tuple[str, ...]) -> str:
    return json.dumps(trajectory_document(outcome, joint_names))


def trajectory_csv(outcome: PlanOutcome, joint_names: tuple[str, ...]) -> str:
    """Columns ``t``, then ``q_<joint>``, ``qd_<joint>``, ``qdd_<joint>``, ``qddd_<joint>``, ``tau_<joint>``."""
    sm = outcome.samples
    if sm is None:
        raise ValueError(f"no trajectory to export: {outcome.message}")
    blocks = [("q", sm.q), ("qd", sm.qd), ("qdd", sm.qdd), ("qddd", sm.qddd), ("tau", sm.tau)]
    header = ["t"] + [f"{name}_{j}" for name, _ in blocks for j in joint_names]
    table = np.column_stack([sm.t] + [values for _, values in blocks])
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[repr(float(v)) for v in row] for row in table])
    return buf.getvalue()


def write_text_atomically(path: str | Path, text: str) -> None:
    """Write via a temporary file so a failure never leaves half a file behind."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(text)
    tmp.replace(path)
