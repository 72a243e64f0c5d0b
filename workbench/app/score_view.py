"""What the Score tab shows of a scored run, as arrays: the run and its optimum on one clock, the
phase table, the speed chart's columns and where the limits were broken on the path.

Pure numpy and text (:class:`ScoreView`, :func:`score_view`, :func:`phase_table`); the viser handles
are :mod:`workbench.app.score_tab`'s and :mod:`workbench.app.score_scene`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from workbench.model.kinematics import machine_tip_pose
from workbench.outputs.text import signed
from workbench.scoring.comparison import Score

CHART_POINTS = 600
"""Columns of the speed chart (the run's samples thinned to about this many)."""


@dataclass(frozen=True)
class ScoreView:
    """A scored run ready to draw.

    Attributes:
        score: the score itself.
        document: its report (:meth:`Score.document`).
        t: (K,) the run's clock (s).
        run_q: (K, 4) the run's joint angles (swing, boom, arm, bucket; rad).
        run_tip: (K, 3) its bucket tip in base_link (m).
        optimum_t: (M,) the optimum's clock: its phases one after another from 0 (s).
        optimum_q: (M, 4) its joint angles.
        phase_starts: (P,) each phase's start on the run's clock (s).
        violation_t: (V,) when each limit broken peaked (s); violation_tip (V, 3) the tip there (m);
            violation_labels (V,) what was broken (``jerk of bucket_joint``).
        chart: the speed chart's columns, each (C,): time (s), the run's tip speed, the optimum's,
            and the run's where a limit was broken (NaN elsewhere), m/s.
    """

    score: Score
    document: dict
    t: npt.NDArray[np.float64]
    run_q: npt.NDArray[np.float64]
    run_tip: npt.NDArray[np.float64]
    optimum_t: npt.NDArray[np.float64]
    optimum_q: npt.NDArray[np.float64]
    phase_starts: npt.NDArray[np.float64]
    violation_t: npt.NDArray[np.float64]
    violation_tip: npt.NDArray[np.float64]
    violation_labels: tuple[str, ...]
    chart: tuple[npt.NDArray[np.float64], ...]

    @property
    def duration(self) -> float:
        """The longer of the two clocks (s): the run's (the optimum waits at its end pose)."""
        return float(max(self.t[-1], self.optimum_t[-1]))

    def run_at(self, t: float) -> int:
        """Index of the run's sample at time t (s), clamped to the run."""
        return int(np.clip(np.searchsorted(self.t, t), 0, len(self.t) - 1))

    def optimum_at(self, t: float) -> int:
        """Index of the optimum's sample at time t (s): at rest at its end once it is done."""
        return int(np.clip(np.searchsorted(self.optimum_t, t), 0, len(self.optimum_t) - 1))


def _tip_speed(tip: npt.NDArray[np.float64], t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return np.linalg.norm(np.gradient(tip, t, axis=0), axis=1)


def score_view(score: Score) -> ScoreView:
    """The :class:`ScoreView` of a scored run of the machine (four joints)."""
    doc = score.document()
    robot = score.robot
    t, q = score.motion.t, score.motion.q
    tip = machine_tip_pose(robot, q)[:, :3]
    samples = score.optimum_samples()
    if samples:
        opt_q = np.concatenate([samples[0].q] + [s.q[1:] for s in samples[1:]])
        opt_t = np.arange(len(opt_q)) / samples[0].rate_hz
    else:  # the run never moved: the optimum stands where it stood
        opt_q, opt_t = q[[0, -1]], np.array([0.0, 0.0])
    opt_tip = machine_tip_pose(robot, opt_q)[:, :3]
    violations = [v for v in doc["violations"]]
    v_t = np.array([float(v["t_s"]) for v in violations])
    v_tip = tip[np.clip(np.searchsorted(t, v_t), 0, len(t) - 1)] if len(v_t) else np.zeros((0, 3))
    labels = tuple(f"{v['kind'].replace('_', ' ')} of {v['joint']}" for v in violations)
    step = max(1, len(t) // CHART_POINTS)
    ct = t[::step]
    run_speed = _tip_speed(tip, t)[::step]
    opt_speed = np.interp(ct, opt_t, _tip_speed(opt_tip, opt_t), right=np.nan) if len(opt_t) > 2 else np.zeros_like(ct)
    broken = np.full_like(ct, np.nan)
    for v in violations:
        inside = (ct >= float(v.get("start_s", v["t_s"])) - step / score.run.rate_hz) & (
            ct <= float(v.get("end_s", v["t_s"])) + step / score.run.rate_hz)
        broken[inside] = run_speed[inside]
    starts = np.array([p.start_s for p in score.phases])
    return ScoreView(score, doc, t, q, tip, opt_t, opt_q, starts, v_t, v_tip, labels,
                     (ct, run_speed, opt_speed, broken))


def phase_table(doc: dict) -> str:
    """The score, the phase table with the time lost, and the limits broken (markdown)."""
    lines = [
        f"**Score {doc['score']:.1f} / 100**: run {doc['operator_time_s']:.2f} s, optimum on its path "
        f"{doc['optimal_time_s']:.2f} s, lost {signed(doc['time_lost_s'])} s"
        + ("" if doc.get("fill_kg") is None else f"; the dig filled the bucket with {doc['fill_kg']:.1f} kg"),
        "",
        "| Phase | Run (s) | Optimum (s) | Lost (s) |",
        "|---|---:|---:|---:|",
    ]
    for p in doc["phases"]:
        lines.append(f"| {p['name']} | {p['operator_time_s']:.2f} | {p['optimal_time_s']:.2f} | {signed(p['time_lost_s'])} |")
    lines.append("")
    violations = doc["violations"]
    if violations:
        shown = ", ".join(f"{v['kind'].replace('_', ' ')} of {v['joint']} at {v['t_s']:.2f} s" for v in violations[:6])
        more = f" and {len(violations) - 6} more" if len(violations) > 6 else ""
        lines.append(f"Limits broken: {shown}{more}.")
    else:
        lines.append("No limit broken.")
    so = doc["scenario_optimum"]
    if so is not None and so["time_s"] is not None:
        lines.append(f"On the task's own waypoints the optimum takes {so['time_s']:.2f} s "
                     f"(the path chosen cost {signed(so['path_choice_cost_s'])} s).")
    return "\n".join(lines)
