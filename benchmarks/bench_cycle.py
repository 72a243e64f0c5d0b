"""Plan time of a whole loading cycle (four joints; ``truck-loading-no-dig``'s three legs by default,
``--scenario truck-loading`` for the closed cycle with its dig), banded beside Clarabel.

Usage: python benchmarks/bench_cycle.py [--scenario NAME] [--runs 5] [--grid 1000] [--eta 0.5]
                                        [--backends banded,clarabel] [--profile 0]

The cycle (its legs: :mod:`workbench.planner.cycle`) is planned jerk-limited with
the hydraulic rows and verified, by each back end in the same run; the banded back end's legs both
one by one and at once (in threads, as :func:`workbench.planner.cycle.leg_threads` plans them at
this grid; the banded/Clarabel ratios are of each back end's default). Three cases per back end:

- **cold**: the first plan of the task, the task references (an η₁ = 1 plan of each leg,
  kept in :data:`workbench.planner.caches.CACHES`), nor anything else of the paths (joint paths,
  clearance, dynamics on the grid);
- **warm**: the same request planned again, the per-path results cached (as every replan of a
  session after its first) but its convex loop started afresh;
- **last**: as warm, and each leg's convex loop started from the previous cycle plan's legs
  (``plan(..., warm=previous)``, as the workbench's replans while a slider or a waypoint moves).

Printed as medians over ``--runs`` runs: each leg's plan time (its ``solver.plan_time_s``: path,
clearance, dynamics, every solve and the verification of that leg), the whole cycle's wall time of
``plan()`` (the legs plus the cycle's references and the join), the banded/Clarabel ratio, each
plan's status, cycle time and solves. A second table says where the time goes with the legs one by one, per stage, from timers
put around the pipeline's stages from outside the package (module attributes wrapped, nothing
added to the package): path and IK, the clearance check, the task references (their own path, rows
and solves), the convex problem's build (path dynamics and rows), the solves, the verification of each
pass (timing, resampling and the time-domain check), the samples' energies and hydraulic state, and
the rest. A stage's time excludes the stages called inside it, except the references, which include
theirs. A third table times a drag of one waypoint (``--drag-steps``), each plan from the previous,
at the preview grid and the full one. ``--profile N`` adds cProfile's N costliest functions
(cumulative) of one warm banded plan.

The machine may be shared: compare medians and ratios within one run.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time
import warnings
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from typing import Any

from workbench.app.state import COARSE_GRID  # the workbench's grid while a waypoint is dragged
from workbench.model.robot import load_robot
from workbench.planner import caches, cycle, leg, pipeline
from workbench.task.scenario import load_scenario

TARGET_S = 0.15  # issue #12: the banded cycle plan's median
STAGES = ("path/IK", "clearance", "references", "problem build", "solver", "verification", "energies/hydraulic")


class StageTimers:
    """Exclusive wall time (s) per stage of the plans made while :meth:`installed`.

    A stage entered inside another is charged to itself and taken off the outer one, except inside
    ``references``, which keeps everything it calls (a reference is its own small plan).
    """

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self._stack: list[list[Any]] = []  # [stage, start, time of the stages inside]

    def wrap(self, stage: str, fn: Callable) -> Callable:
        def timed(*args, **kwargs):
            if self._stack and self._stack[-1][0] == "references":
                return fn(*args, **kwargs)
            frame = [stage, time.perf_counter(), 0.0]
            self._stack.append(frame)
            try:
                return fn(*args, **kwargs)
            finally:
                self._stack.pop()
                elapsed = time.perf_counter() - frame[1]
                self.seconds[stage] += elapsed - frame[2]
                if self._stack:
                    self._stack[-1][2] += elapsed

        return timed

    @contextmanager
    def installed(self) -> Iterator[StageTimers]:
        """Wrap the pipeline's stages (module attributes, restored on exit)."""
        backend = leg.backend_solve
        targets = [
            (caches, "joint_path", "path/IK"), (caches, "path_clearance", "clearance"),
            (leg, "task_reference", "references"), (cycle, "task_reference", "references"),
            (leg, "build_problem", "problem build"), (caches, "path_on_grid", "problem build"),
            (leg, "timed_trajectory", "verification"), (leg, "verify", "verification"),
            (leg, "path_deviation", "verification"),
            (leg, "energy_measures", "energies/hydraulic"), (leg, "hydraulic_state", "energies/hydraulic"),
        ]
        targets = [(module, name, stage) for module, name, stage in targets if hasattr(module, name)]
        saved = [(module, name, getattr(module, name)) for module, name, _ in targets]
        for module, name, stage in targets:
            setattr(module, name, self.wrap(stage, getattr(module, name)))
        leg.backend_solve = cycle.backend_solve = lambda name: self.wrap("solver", backend(name))  # type: ignore[assignment]
        try:
            yield self
        finally:
            for module, name, fn in saved:
                setattr(module, name, fn)
            leg.backend_solve = cycle.backend_solve = backend  # type: ignore[assignment]


def timed_plan(request, robot, backend: str, at_once: bool, cold: bool,
               warm=None) -> tuple[float, Any, dict[str, float]]:
    """(wall s, outcome, seconds per stage) of one cycle plan; ``at_once``: the legs in threads (as
    :func:`workbench.planner.cycle.leg_threads` decides; no stages then: the timers of concurrent legs
    would overlap), else one by one; ``cold``: with the references not cached; ``warm``: a previous
    outcome to start from."""
    if cold:
        caches.CACHES.clear()
    cycle.LEG_THREADS = None if at_once else 1
    timers = StageTimers()
    try:
        with timers.installed() if not at_once else nullcontext():
            start = time.perf_counter()
            out = pipeline.plan(request, robot, backend=backend, warm=warm)
            wall = time.perf_counter() - start
    finally:
        cycle.LEG_THREADS = None
    return wall, out, dict(timers.seconds)


def dragged_waypoint(request) -> int:
    """The waypoint (0-based) a drag moves: one inside the loaded leg, two after its first if the leg has it."""
    first = cycle.leg_firsts(request)[cycle.leg_names(request).index("loaded leg")]
    return min(first + 2, request.dump_waypoint - 1)


def drag_times(request, robot, steps: int) -> tuple[list[float], bool]:
    """Seconds per plan of a drag of :func:`dragged_waypoint` along x, 5 mm a step, and whether all verified."""
    caches.CACHES.clear()  # no step's path met before (another grid's drag moved the same waypoint)
    planner = pipeline.WarmPlanner(robot)
    planner(request)  # the plan on screen when the drag starts
    times, ok = [], True
    i = dragged_waypoint(request)
    for k in range(1, steps + 1):
        wps = list(request.waypoints)
        wps[i] = (wps[i][0] + 0.005 * k,) + tuple(wps[i][1:])
        start = time.perf_counter()
        out = planner(request.updated(waypoints=tuple(wps)))
        times.append(time.perf_counter() - start)
        ok = ok and out.ok
    return times, ok


def median(values) -> float:
    values = [v for v in values if v == v]
    return statistics.median(values) if values else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="truck-loading-no-dig", help="a built-in loading cycle")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--grid", type=int, default=1000)
    parser.add_argument("--eta", type=float, default=0.5)
    parser.add_argument("--backends", default="banded,clarabel", help="comma-separated back ends, side by side")
    parser.add_argument("--drag-steps", type=int, default=8, help="steps of the drag table (0: none)")
    parser.add_argument("--profile", type=int, default=0, help="print cProfile's N costliest functions of a warm banded plan")
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # cvxpy's "solution may be inaccurate": the status column says it
    robot = load_robot()
    request = load_scenario(args.scenario).updated(grid=args.grid, eta=args.eta)
    names = [name.removesuffix(" leg") for name in cycle.leg_names(request)]
    backends = args.backends.split(",")
    pipeline.plan(request, robot, backend=backends[0])  # warm-up: imports, geometry and kernel caches
    print(f"{args.scenario} cycle ({', '.join(names)}): 4 joints, grid {args.grid}, jerk-limited, η₁ {args.eta:g}, "
          f"{request.payload_kg:g} kg; medians of {args.runs} runs (target: banded ≤ {TARGET_S} s)")
    threads = cycle.leg_threads(request)
    print(f"legs planned at once at grid {args.grid}: {threads} (cycle.leg_threads)")
    print(f"{'backend':>8} {'legs':>7} {'case':>4} " + " ".join(f"{name + ' s':>8}" for name in names) + f" {'cycle s':>8} "
          f"{'status':>16} {'verified':>8} {'T cycle s':>9} {'t/h':>6} {'solves':>6}")
    medians: dict[tuple[str, str], float] = {}
    succeeded: dict[str, bool] = {}
    stages: dict[tuple[str, str], dict[str, float]] = {}
    # Clarabel's solves are one at a time in a process (cvxpy is not thread-safe): its legs one by one.
    modes = [(b, at_once) for b in backends for at_once in ((False, True) if b == "banded" and threads > 1 else (False,))]
    for backend, at_once in modes:
        runs: dict[str, list[tuple[float, Any, dict[str, float]]]] = {"cold": [], "warm": [], "last": []}
        for _ in range(args.runs):
            runs["cold"].append(timed_plan(request, robot, backend, at_once, cold=True))
            runs["warm"].append(timed_plan(request, robot, backend, at_once, cold=False))
            previous = runs["warm"][-1][1]
            runs["last"].append(timed_plan(request, robot, backend, at_once, cold=False,
                                           warm=previous if previous.ok else None))
        legs_label = "at-once" if at_once else "1-by-1"
        for case, done in runs.items():
            out = done[-1][1]
            legs = [median([o.legs[k].solver.plan_time_s if len(o.legs) > k and o.legs[k].solver else float("nan")
                            for _, o, _ in done]) for k in range(len(names))]
            wall = median([w for w, _, _ in done])
            if at_once or threads == 1 or backend != "banded":  # each back end's default
                medians[backend, case] = wall
            if not at_once:  # the stages of the median run (medians per stage would not add up to a plan)
                mid_wall, _, mid_stages = sorted(done, key=lambda run: run[0])[(len(done) - 1) // 2]
                stages[backend, case] = {s: mid_stages.get(s, 0.0) for s in STAGES} | {"total": mid_wall}
            ok = all(o.ok for _, o, _ in done)
            succeeded[backend] = succeeded.get(backend, True) and ok
            tph = out.cycle.tonnes_per_hour if out.cycle else float("nan")
            solves = out.solver.solves if out.solver else 0
            print(f"{backend:>8} {legs_label:>7} {case:>4} " + " ".join(f"{t:8.3f}" for t in legs) + f" {wall:8.3f} "
                  f"{out.status.value:>16} {ok!s:>8} {out.time_s:9.3f} {tph:6.2f} {solves:6d}")
            if not out.ok:
                print(f"{'':>14}{out.message[:150]}")
    if "banded" in backends and "clarabel" in backends:
        for case in ("cold", "warm", "last"):
            ratio = medians["banded", case] / medians["clarabel", case]
            if all(succeeded.values()):
                print(f"banded/clarabel {case}: {ratio:.3f}")
            else:  # the time to a failure is no plan time
                failed = ", ".join(b for b, ok in succeeded.items() if not ok)
                print(f"banded/clarabel {case}: none ({failed} did not plan the cycle; {ratio:.3f} against its time to fail)")
    print("\nwhere the time goes, legs one by one (s per cycle plan: the stages of the median run, and their share of it)")
    print(f"{'backend':>8} {'case':>4} " + " ".join(f"{s:>18}" for s in (*STAGES, "other", "outside solver")))
    for (backend, case), st in stages.items():
        other = st["total"] - sum(st[s] for s in STAGES)
        outside = st["total"] - st["solver"]
        cells = [st[s] for s in STAGES] + [other, outside]
        print(f"{backend:>8} {case:>4} " + " ".join(f"{v:8.3f} ({100 * v / st['total']:5.1f} %)" for v in cells))
    if args.drag_steps and "banded" in backends:
        print(f"\na drag of waypoint {dragged_waypoint(request) + 1} (in the loaded leg) by 5 mm a step, each plan from "
              f"the previous (WarmPlanner, as the workbench's previews; only the loaded leg's path changes): median of "
              f"{args.drag_steps} steps, banded")
        for grid in sorted({COARSE_GRID, args.grid}):
            times, ok = drag_times(request.updated(grid=grid), robot, args.drag_steps)
            print(f"  grid {grid:>5}: {median(times):.3f} s per step, all verified: {ok}")
    if args.profile:
        profile = cProfile.Profile()
        profile.enable()
        pipeline.plan(request, robot, backend="banded")
        profile.disable()
        text = io.StringIO()
        pstats.Stats(profile, stream=text).sort_stats("cumulative").print_stats(args.profile)
        print("\ncProfile of one warm banded cycle plan\n" + text.getvalue())


if __name__ == "__main__":
    main()
