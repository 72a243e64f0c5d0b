"""The score's outputs beside its JSON: the trainer's page (markdown) and the plot of path speed.

:func:`score_markdown` renders a report document (:meth:`workbench.scoring.comparison.Score.document`);
:func:`score_png` draws, along the bucket tip's path, the tip speed of the run and of the
optimum (top) and the time each has taken to get there (bottom), the gap between them, the time
lost, shaded in each phase's colour. matplotlib is imported when a plot is drawn.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from workbench.outputs.text import signed

PNG_SIZE_PX = (1200, 800)
PNG_DPI = 100
PHASE_COLOURS = {"dig": "#8c5a28", "loaded": "#d95f02", "dump": "#7570b3", "return": "#1b9e77", "path": "#1f78b4"}
KIND_WORDS = {"pump_flow": "pump flow", "pump_power": "pump power"}


def _s(x: float | None, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def score_markdown(doc: dict[str, Any]) -> str:
    """The trainer's page of a score report ``doc``."""
    req = doc["request"]
    lost_share = doc["time_lost_fraction"]
    lines = [
        "# Run scored against the optimum on its own path",
        "",
        f"**Score {doc['score']:.1f} / 100** — the run took **{doc['operator_time_s']:.2f} s**; the fastest the machine "
        f"could have done the same path is **{doc['optimal_time_s']:.2f} s**, so **{doc['time_lost_s']:.2f} s** were "
        f"lost to timing" + ("" if lost_share is None else f" ({100 * lost_share:.1f} % over the optimum)") + ".",
        "",
        f"Planned with limits `{req.get('limit_set', 'paper')}`, payload {req['payload_kg']:g} kg, η₁ = {req['eta']:g}, "
        f"grid {req['grid']}; score = `{doc['score_formula']}`."
        + ("" if doc.get("fill_kg") is None else f" The run's dig filled the bucket with {doc['fill_kg']:.1f} kg of "
           f"{req['soil']}, carried with the payload to the dump by the run and its optimum alike."),
        "",
        "## Phases",
        "",
        "| phase | from (s) | to (s) | run (s) | optimum (s) | time lost (s) | found by |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for p in doc["phases"]:
        lines.append(f"| {p['name']} | {p['start_s']:.2f} | {p['end_s']:.2f} | {p['operator_time_s']:.2f} | "
                     f"{p['optimal_time_s']:.2f} | {p['time_lost_s']:.2f} | {p['found_by']} |")
    lines += ["", "## Limits broken", ""]
    if not doc["violations"]:
        lines.append("None: the run stayed within every limit the optimum was held to.")
    else:
        lines += ["| at (s) | what | limit | peak (× limit) |", "|---:|---|---|---:|"]
        for v in doc["violations"]:
            if v["kind"] == "clearance":
                lines.append(f"| {v['t_s']:.2f} | {v['joint']} near the {v['obstacle']} | clearance "
                             f"{v['margin_m']:.3f} m | {v['clearance_m']:+.3f} m |")
            else:
                lines.append(f"| {v['t_s']:.2f} | {v['joint']} | {KIND_WORDS.get(v['kind'], v['kind'])} | "
                             f"{v['ratio']:.2f} |")
    run, opt = doc["energies"]["run"], doc["energies"]["optimum"]
    lines += [
        "", "## Energy and smoothness", "",
        "| measure | run | optimum |", "|---|---:|---:|",
        f"| dynamic effort (s) | {_s(run['effort'], 4)} | {_s(opt['effort'], 4)} |",
        f"| torque² (s) | {_s(run['torque'], 4)} | {_s(opt['torque'], 4)} |",
        f"| pump energy (kJ) | {_s(None if run['hydraulic_j'] is None else run['hydraulic_j'] / 1e3)} | "
        f"{_s(None if opt['hydraulic_j'] is None else opt['hydraulic_j'] / 1e3)} |",
    ]
    if doc["tonnes_per_hour"] is not None:
        tph, ept = doc["tonnes_per_hour"], doc["energy_per_tonne"]
        pump = [None if e["hydraulic_j"] is None else e["hydraulic_j"] / 1e3 for e in (ept["run"], ept["optimum"])]
        lines.append(f"| output (t/h) | {_s(tph['run'])} | {_s(tph['optimum'])} |")
        lines.append(f"| pump energy per tonne (kJ/t) | {_s(pump[0], 1)} | {_s(pump[1], 1)} |")
    jerk = doc["rms_jerk"]
    for j, name in enumerate(jerk["joint_names"]):
        opt_j = None if jerk["optimum"] is None else jerk["optimum"][j]
        lines.append(f"| RMS jerk {name} (rad/s³) | {jerk['run'][j]:.3f} | {_s(opt_j, 3)} |")
    lines += ["", "## Path", ""]
    clearance = doc["least_clearance_m"]
    lines.append(f"The optimum follows the run's own path to within {doc['path_error_mm']:.2f} mm of the recorded "
                 "bucket tip" + ("" if clearance is None else f"; the least clearance to the scene was {clearance:.3f} m")
                 + ".")
    so = doc["scenario_optimum"]
    if so is not None and so["time_s"] is not None:
        cost = so["path_choice_cost_s"]
        lines.append(f"On the task's own waypoints the optimum takes {so['time_s']:.2f} s: the path chosen cost "
                     f"{signed(cost)} s against it.")
    elif so is not None:
        lines.append(f"The optimum on the task's own waypoints could not be planned ({so['status']}: {so['message']}).")
    rec, sm = doc["recording"], doc["smoothing"]
    windows = ", ".join(f"{k} {v:g} s" for k, v in sm["window_s"].items())
    lines += ["", f"Recording: {rec['source']}, {rec['samples']} samples at {rec['rate_hz']:.1f} Hz, "
              f"{rec['duration_s']:.2f} s. Derivatives by Savitzky–Golay filters of order {sm['polyorder']} "
              f"(windows: {windows}); a limit counts as broken above {1 + sm['finding_tolerance']:g} × it.", ""]
    return "\n".join(lines)


def tip_travel(tip: npt.NDArray[np.float64], t: npt.NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray]:
    """Distance travelled (K,) (m) and speed (K,) (m/s) of tip positions (K, d) at times t (K,)."""
    step = np.linalg.norm(np.diff(tip, axis=0), axis=1)
    travel = np.concatenate([[0.0], np.cumsum(step)])
    return travel, np.abs(np.gradient(travel, t))


def score_png(score: Any, path: str | Path) -> None:
    """Write the plot of ``score`` (a :class:`workbench.scoring.comparison.Score`) to ``path`` as a PNG of
    :data:`PNG_SIZE_PX`, via ``<name>.part`` renamed into place."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.outputs.export import write_text_atomically
    from workbench.scoring.comparison import tip_poses

    robot = score.robot
    t = score.motion.t
    tip = tip_poses(robot, score.motion.q)[:, :-1]
    travel, speed = tip_travel(tip, t)
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(PNG_SIZE_PX[0] / PNG_DPI, PNG_SIZE_PX[1] / PNG_DPI),
                                      dpi=PNG_DPI)
    top.plot(travel, speed, color="black", lw=1.2, label="run")
    bottom.plot(travel, t, color="black", lw=1.2, label="run")
    labelled: set[str] = set()
    for p in score.phases:
        colour = PHASE_COLOURS.get(p.phase.name, "grey")
        a, b = p.phase.start, p.phase.end
        start_d, start_t = travel[a], t[a]
        pieces = p.optimum_samples()
        if pieces:  # one after another, each from the last one's end pose at rest
            q = np.concatenate([pieces[0].q] + [sm.q[1:] for sm in pieces[1:]])
            clock = np.arange(len(q)) / pieces[0].rate_hz
            o_travel, o_speed = tip_travel(tip_poses(robot, q)[:, :-1], clock)
            o_travel = start_d + o_travel * ((travel[b] - start_d) / max(o_travel[-1], 1e-12))
            o_time = start_t + clock
        else:
            o_travel, o_speed, o_time = np.array([start_d, travel[b]]), np.zeros(2), np.array([start_t, start_t])
        top.plot(o_travel, o_speed, color=colour, lw=1.5, ls="--",
                 label="optimum" if "optimum" not in labelled else None)
        labelled.add("optimum")
        bottom.plot(o_travel, o_time, color=colour, lw=1.5, ls="--")
        run_d, run_t = travel[a : b + 1], t[a : b + 1]
        # The optimum's clock restarts at each phase's start in the run, so the gap is the phase's own time lost.
        bottom.fill_between(run_d, np.interp(run_d, o_travel, o_time), run_t, color=colour, alpha=0.3,
                            label=f"{p.phase.name}: {signed(p.operator_time_s - p.optimal_time_s)} s lost")
        top.axvspan(start_d, travel[b], color=colour, alpha=0.08)
    top.set_ylabel("bucket tip speed (m/s)")
    top.set_title(f"Run {score.operator_time_s:.2f} s against the optimum on its path {score.optimal_time_s:.2f} s "
                  f"(score {score.score:.1f})")
    top.legend(loc="upper right")
    bottom.set_xlabel("distance along the bucket tip's path (m)")
    bottom.set_ylabel("time (s)")
    bottom.legend(loc="upper left")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=PNG_DPI)
    plt.close(fig)
    write_text_atomically(path, buf.getvalue())
