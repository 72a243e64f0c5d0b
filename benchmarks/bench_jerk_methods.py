"""The jerk methods side by side: ``scp`` (quintic reconstruction) and ``tangent`` (s̈ linear between the rows' points).

Usage: python benchmarks/bench_jerk_methods.py [--runs 3] [--grids 300,1000] [--eta 0.5] [--seeds 3]

For ``lift``, ``lift-to-truck``, each leg of ``truck-loading-no-dig`` and ``--seeds`` random lift paths (the
lift's waypoints moved by up to 8 cm, as the tests' random paths), at each grid: per method the
median wall time of a fresh ``plan()``, its duration, solves, whether it verified, and the
time-domain jerk peak of the loop's first linearised pass over the limit (the check passes up
to 1.001). The last columns
are tangent's duration over scp's and toppra's time-optimal solve on the same path (velocity and
acceleration only). A second table says where a fresh ``lift`` plan's time goes per stage, with the
timers of ``bench_cycle.py``: path and IK, references, path dynamics, rows, tangent's margins (the
timed trajectory they are measured on counts as verification), solves, verification passes,
sampling and energies. The machine may be shared: compare within one run.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from workbench.model.robot import load_robot
from workbench.planner import caches, leg, pipeline, scp
from workbench.planner.outcome import CycleOutcome
from workbench.planner.trajectory import TimedTrajectory
from workbench.task.scenario import load_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "oracles"))  # the toppra reference is a test oracle
sys.path.insert(0, str(Path(__file__).resolve().parent))  # the stage timers are bench_cycle's
from _core import random_waypoints  # noqa: E402
from _toppra_reference import toppra_problem  # noqa: E402
from bench_cycle import StageTimers  # noqa: E402

METHODS = ("scp", "tangent")
LIFT_STAGES = ("path/IK", "references", "dynamics", "rows", "margins", "solver", "verification", "sampling", "energies")


def first_pass_ratios() -> tuple[list[float], object]:
    """A list that fills, per convex loop run, with its first pass's time-domain jerk peak over the limit;
    and the wrapper of :func:`scp.run` that fills it (install it as ``scp.run``)."""
    ratios: list[float] = []
    run = scp.run

    def recording(problem, solve, check, **kwargs):
        seen: list[float] = []

        def recorded(b):
            done = check(b)
            if not seen and problem.jerk is not None:
                seen.append(float(done[2].ratios["jerk"].max()))
                ratios.append(seen[0])
            return done

        return run(problem, solve, recorded, **kwargs)

    return ratios, recording


def timed(request, robot, runs: int):
    """(median s, last outcome, first passes' jerk peaks over the limit in the last run) of fresh plans."""
    pipeline.plan(request, robot)  # warm-up: imports, path caches
    times, out, ratios = [], None, []
    run = scp.run
    for _ in range(runs):
        ratios, recording = first_pass_ratios()
        scp.run = recording  # type: ignore[assignment]
        try:
            start = time.perf_counter()
            out = pipeline.plan(request, robot)
            times.append(time.perf_counter() - start)
        finally:
            scp.run = run
    return statistics.median(times), out, ratios


def toppra_time(path, limits, grid: int) -> float:
    start = time.perf_counter()
    toppra_problem(path, limits, grid).compute_trajectory(0, 0)
    return time.perf_counter() - start


def cases(args, robot):
    lift = load_scenario("lift")
    yield "lift", lift
    yield "lift-to-truck", load_scenario("lift-to-truck")
    yield "truck-loading-no-dig", load_scenario("truck-loading-no-dig")
    rng = np.random.default_rng(7)
    for k in range(args.seeds):
        yield f"random {k}", lift.updated(waypoints=tuple(map(tuple, random_waypoints(rng))))


def stage_table(robot, eta: float, runs: int) -> None:
    """Where a fresh lift plan's time goes (grid 1000, each method), the median run's stages."""
    print(f"\nwhere a fresh lift plan's time goes (grid 1000, η₁ {eta:g}; s of the median run and share)")
    print(f"{'method':>8} " + " ".join(f"{s:>17}" for s in (*LIFT_STAGES, "other", "total")))
    for method in METHODS:
        request = load_scenario("lift").updated(grid=1000, eta=eta, jerk_method=method)
        pipeline.plan(request, robot)
        done = []
        for _ in range(runs):
            timers = StageTimers()
            sample = TimedTrajectory.sample
            targets = [(caches, "joint_path", "path/IK"), (leg, "task_reference", "references"),
                       (caches, "path_on_grid", "dynamics"), (leg, "build_problem", "rows"),
                       (leg, "tangent_jerk_scale", "margins"),
                       (leg, "timed_trajectory", "verification"), (leg, "verify", "verification"),
                       (leg, "path_deviation", "verification"), (leg, "energy_measures", "energies"),
                       (leg, "hydraulic_state", "energies")]
            saved = [(m, n, getattr(m, n)) for m, n, _ in targets]
            backend = leg.backend_solve
            for m, n, stage in targets:
                setattr(m, n, timers.wrap(stage, getattr(m, n)))
            leg.backend_solve = lambda name: timers.wrap("solver", backend(name))  # type: ignore[assignment]
            TimedTrajectory.sample = timers.wrap("sampling", sample)  # type: ignore[method-assign]
            caches.CACHES.clear()  # a fresh plan: its path, dynamics and references not cached
            try:
                start = time.perf_counter()
                pipeline.plan(request, robot)
                done.append((time.perf_counter() - start, dict(timers.seconds)))
            finally:
                for m, n, fn in saved:
                    setattr(m, n, fn)
                leg.backend_solve = backend  # type: ignore[assignment]
                TimedTrajectory.sample = sample  # type: ignore[method-assign]
        total, st = sorted(done, key=lambda d: d[0])[(len(done) - 1) // 2]
        cells = [st.get(s, 0.0) for s in LIFT_STAGES]
        cells += [total - sum(cells), total]
        print(f"{method:>8} " + " ".join(f"{v:7.4f} ({100 * v / total:5.1f} %)" for v in cells))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--grids", default="300,1000")
    parser.add_argument("--eta", type=float, default=0.5)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    robot = load_robot()
    print(f"jerk methods, η₁ {args.eta:g}, banded back end, medians of {args.runs} fresh plans "
          "(first: the first pass's time-domain jerk peak over the limit, per leg)")
    head = " ".join(f"{m + ' ' + c:>{w}}" for m in METHODS for c, w in (("s", 10), ("T s", 12), ("solves", 13),
                                                                       ("ok", 9), ("first", 18)))
    print(f"{'task':>14} {'grid':>5} {head} {'T tan/scp':>9} {'toppra s':>8}")
    for grid in (int(g) for g in args.grids.split(",")):
        for name, base in cases(args, robot):
            request = base.updated(grid=grid, eta=args.eta)
            cells, durations, out = [], {}, None
            for method in METHODS:
                wall, out, ratios = timed(request.updated(jerk_method=method), robot, args.runs)
                durations[method] = out.time_s
                first = "/".join(f"{r:.3f}" for r in ratios)
                cells.append(f"{wall:10.3f} {out.time_s:12.3f} {out.solver.solves:13d} {out.ok!s:>9} {first:>18}")
            top = "" if isinstance(out, CycleOutcome) else f"{statistics.median(toppra_time(out.path, out.limits, grid) for _ in range(3)):8.4f}"
            print(f"{name:>14} {grid:5d} {' '.join(cells)} {durations['tangent'] / durations['scp']:9.4f} {top:>8}")
    stage_table(robot, args.eta, args.runs)


if __name__ == "__main__":
    main()
