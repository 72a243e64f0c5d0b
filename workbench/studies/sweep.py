"""Trade-off sweeps: plan every payload × η₁, with the baselines; :mod:`workbench.studies.sweep_report` writes their
table, CSV and plot.

Rows carry a ``method``: ``optimal`` (jerk-limited, the verified SCP loop),
``one-pass`` (the paper's secondary optimization), ``jerk-free`` (the SOCP
without a jerk limit, the paper's Tables 5–7 comparison) and ``manual`` (the
steady-joystick operator model of :mod:`workbench.studies.baselines`, one per payload).

A loading cycle (a request with ``dump_waypoint``, e.g. ``--scenario truck-loading``) is swept
the same way, each row a whole cycle (:mod:`workbench.planner.cycle`: loaded leg, dump, return leg
empty) with its cycle metrics in the columns of :data:`CYCLE_COLUMNS` (empty for a single path):
cycle time, the legs' times, tonnes per hour and energy per tonne; the manual row drives each leg
(:func:`workbench.studies.baselines.manual_baseline`: payload 0 on the return, times summed). Its markdown
(:func:`~workbench.studies.sweep_report.table4_markdown`) and plot (:func:`~workbench.studies.sweep_report.tradeoff_png`) are
then the cycle's: cycle time against energy per tonne instead of the paper's Table 4, which is for one lift.

The plans run in local worker processes, or on a dask.distributed cluster (:mod:`workbench.studies.sweep_cluster`, the
optional ``[cluster]`` extra) with the same rows in the same order.
"""

from __future__ import annotations

import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

from workbench.task.request import PlanRequest, RequestError

CYCLE_COLUMNS = ("cycle_time_s", "dig_s", "loaded_s", "dump_s", "return_s", "tonnes_per_hour", "energy_per_tonne",
                 "pump_energy_kj_per_tonne")
"""A cycle row's metrics: cycle time, dig (NaN without one), loaded leg, dump and return leg (s), t/h, energy per
tonne (the measure's unit per t) and the pump's energy per tonne (kJ/t); absent from a single path's rows."""


@dataclass(frozen=True)
class Job:
    method: str
    request: PlanRequest
    backend: str


def run_job(job: Job) -> dict:
    """Plan one row (in a worker process, or in this one with one worker)."""
    from workbench.model.robot import bundled_robot
    from workbench.planner.outcome import cycle_metrics
    from workbench.planner.pipeline import plan
    from workbench.planner.verify import ratio_names

    robot = bundled_robot()  # one model for this process's jobs: the planner's caches serve them
    row = {"method": job.method, "payload_kg": job.request.payload_kg, "gravity": job.request.gravity,
           "limit_set": job.request.limit_set,
           "eta": "" if job.method == "manual" else job.request.eta, "cycle": job.request.dump_waypoint is not None}
    if job.method == "manual":
        return {**row, **manual_row(job.request, robot)}
    out = plan(job.request, robot, backend=job.backend)
    ver = out.verification
    return {
        **row,
        **(cycle_columns(cycle_metrics(out)) if row["cycle"] else {}),
        "time_s": out.time_s,
        "energy": out.energy,
        "hydraulic_energy_j": out.energies.get("hydraulic_j", math.nan),
        # The plan's own model: the four-joint machine for (x, y, z, pitch) waypoints.
        "binding": "; ".join(ver.binding(ratio_names(out.robot or robot))) if ver else "",
        "peak_velocity_ratio": float(ver.ratios["velocity"].max()) if ver else math.nan,
        "peak_acceleration_ratio": float(ver.ratios["acceleration"].max()) if ver else math.nan,
        "peak_jerk_ratio": float(ver.ratios["jerk"].max()) if ver else math.nan,
        # A cycle that stopped at a leg has that leg's verification: it is no verified cycle.
        "verified": bool(ver is not None and ver.passed and (not row["cycle"] or cycle_metrics(out) is not None)),
        "plan_time_s": out.solver.plan_time_s if out.solver else math.nan,
        "scp_iterations": out.solver.scp_iterations if out.solver else 0,
        "status": out.status.value,
        "message": out.message,
    }


def cycle_columns(metrics) -> dict:
    """The :data:`CYCLE_COLUMNS` of a cycle's :class:`~workbench.planner.outcome.CycleMetrics` (NaN for
    a cycle that has none: a leg failed; and for a metric per tonne without a payload)."""
    if metrics is None:
        return dict.fromkeys(CYCLE_COLUMNS, math.nan)

    def number(x: float | None) -> float:
        return math.nan if x is None else float(x)

    times = dict(zip(metrics.leg_names, metrics.leg_times_s))
    return {"cycle_time_s": metrics.cycle_time_s, "dig_s": times.get("dig", math.nan),
            "loaded_s": times.get("loaded", math.nan), "dump_s": times.get("dump", math.nan),
            "return_s": times.get("return", math.nan),
            "tonnes_per_hour": metrics.tonnes_per_hour, "energy_per_tonne": number(metrics.energy_per_tonne),
            "pump_energy_kj_per_tonne": number(metrics.pump_energy_kj_per_tonne)}


def manual_row(request: PlanRequest, robot) -> dict:
    """Time, energy and peaks of the manual-operation baseline for the request's path and payload
    (for a loading cycle: every leg driven so, the return empty, times and energies summed, and the
    cycle's columns)."""
    from workbench.studies.baselines import MANUAL_MESSAGE, manual_baseline
    from workbench.task.curves import PathError

    try:
        manual = manual_baseline(request, robot)
    except (RequestError, PathError) as exc:  # the plans of this path say the same
        return {"time_s": math.nan, "energy": math.nan, "verified": False, "status": "unreachable",
                "message": str(exc), **(cycle_columns(None) if request.dump_waypoint is not None else {})}
    failures = manual.failures()
    return {
        "time_s": manual.time_s,
        "energy": manual.energy,
        "hydraulic_energy_j": manual.energies["hydraulic_j"],
        "peak_velocity_ratio": manual.peak_ratio("velocity"),
        "peak_acceleration_ratio": manual.peak_ratio("acceleration"),
        "peak_jerk_ratio": manual.peak_ratio("jerk"),
        "verified": manual.verified,
        "plan_time_s": manual.plan_time_s,
        "scp_iterations": 0,
        "status": "ok" if manual.verified else "not verified",
        "message": MANUAL_MESSAGE if not failures else f"{MANUAL_MESSAGE}; " + "; ".join(failures),
        **(cycle_columns(manual.cycle) if request.dump_waypoint is not None else {}),
    }


def jobs_for(base: PlanRequest, payloads, etas, backend: str) -> list[Job]:
    """Every payload × η₁ for the three planned methods, plus one manual row per payload."""
    jobs = []
    for payload in payloads:
        jobs.append(Job("manual", base.updated(payload_kg=payload), backend))
        for eta in etas:
            req = base.updated(payload_kg=payload, eta=eta)
            jobs += [Job("optimal", req, backend), Job("one-pass", req.updated(jerk_method="one-pass"), backend),
                     Job("jerk-free", req.updated(jerk=False), backend)]
    return jobs


def refused_row(job: Job, reason: str) -> dict:
    cycle = job.request.dump_waypoint is not None
    return {"method": job.method, "payload_kg": job.request.payload_kg, "eta": job.request.eta,
            "gravity": job.request.gravity, "limit_set": job.request.limit_set, "time_s": math.nan, "energy": math.nan,
            "verified": False,
            "status": "invalid input", "message": reason, "cycle": cycle,
            **(dict.fromkeys(CYCLE_COLUMNS, math.nan) if cycle else {})}


def one_leg_at_a_time() -> None:
    """A sweep worker's initializer: its cycles' legs one after another (the workers already fill the CPUs)."""
    from workbench.planner import cycle

    cycle.LEG_THREADS = 1


def run_cluster_job(job: Job) -> dict:
    """One job's row on a cluster worker (:mod:`workbench.studies.sweep_cluster`): the local pool's initializer
    (:func:`one_leg_at_a_time`), then the job."""
    one_leg_at_a_time()
    return run_job(job)


def run_sweep(base: PlanRequest, payloads, etas, backend: str = "banded", workers: int | None = None,
              progress=None, cluster=None) -> list[dict]:
    """Plan all jobs in parallel across cores (``workers`` processes, default one per core; with one, in this
    process), with a progress bar on ``progress`` (default: ``sys.stderr`` as it is at the call); rows in job order.

    With ``cluster``, a ``distributed.Client`` (:func:`workbench.studies.sweep_cluster.connect`), the jobs are planned on
    its workers instead (``workers`` unused): the same rows in the same order.

    Jobs the request refuses (e.g. η₁ = 0 where it is ill-posed) get a row saying why and are not planned.
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    jobs = jobs_for(base, payloads, etas, backend)
    rows: list[dict | None] = [None] * len(jobs)
    runnable = []
    for k, job in enumerate(jobs):
        try:
            job.request.validate()
            runnable.append(k)
        except RequestError as exc:
            rows[k] = refused_row(job, str(exc))
    workers = workers or os.cpu_count() or 1
    bar = Progress(TextColumn("plans"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                   console=Console(file=progress or sys.stderr), transient=False)
    with bar:
        task = bar.add_task("plans", total=len(jobs), completed=len(jobs) - len(runnable))
        if cluster is not None:
            from workbench.studies.sweep_cluster import run_on_cluster

            planned = run_on_cluster(cluster, run_cluster_job, [jobs[k] for k in runnable],
                                     on_done=lambda: bar.advance(task))
            for k, row in zip(runnable, planned):
                rows[k] = row
        elif workers == 1:  # no process to start (seconds of imports) for plans that would run one by one anyway
            for k in runnable:
                rows[k] = run_job(jobs[k])
                bar.advance(task)
        else:
            with ProcessPoolExecutor(max_workers=workers, initializer=one_leg_at_a_time) as pool:
                futures = {pool.submit(run_job, jobs[k]): k for k in runnable}
                for fut in as_completed(futures):
                    rows[futures[fut]] = fut.result()
                    bar.advance(task)
    done = [row for row in rows if row is not None]
    assert len(done) == len(rows), "every job is refused or run"
    return done
