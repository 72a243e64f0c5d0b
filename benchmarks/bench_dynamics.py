"""The machine's link frames and inverse dynamics: the compiled chain (``_chain.c``) beside the numpy rows.

Usage: python benchmarks/bench_dynamics.py [--runs 5] [--rounds 3] [--samples 200 1000 3000 10000] [--drag-steps 8]

Two tables, each as medians with compiled/numpy ratios:

- **one call** on the four-joint machine with the rated payload, at K seeded random states: of
  the link frames (computed afresh, ``kinematics._frames``) and of
  :meth:`SpatialDynamics.inverse_dynamics` (the link frames kept from a first call, as the
  planner's repeated calls find them, so the two columns time the recursion and its glue);
- **whole plans** of the ``truck-loading-no-dig`` cycle at η₁ 0.5, the chain's C switched on and off
  (``--rounds`` interleaved rounds, so the machine's load falls on both alike): a replan from the last plan at grid
  1000, and a drag step of waypoint 3 (5 mm a step, each plan from the previous, the per-path
  caches emptied before each drag) at the preview grid and the full one.

The machine may be shared: compare medians and ratios within one run.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from workbench.app.state import COARSE_GRID
from workbench.model import kinematics, spatial_dynamics
from workbench.model.robot import load_machine, load_robot
from workbench.planner import caches, pipeline
from workbench.task.scenario import load_scenario


def median_call(fn, runs: int) -> float:
    """Median wall time (s) of ``runs`` calls of ``fn()``, after one untimed call."""
    fn()
    walls = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - start)
    return statistics.median(walls)


def calls_table(samples: list[int], runs: int) -> None:
    machine = load_machine()
    dyn = spatial_dynamics.SpatialDynamics(machine, machine.rated_payload_kg)
    rng = np.random.default_rng(7)
    print("one call, four-joint machine (ms, median)")
    print(f"{'samples':>8} {'frames numpy':>13} {'compiled':>9} {'ratio':>6} {'dynamics numpy':>15} {'compiled':>9} "
          f"{'ratio':>6}")
    for k in samples:
        q, qd, qdd = (rng.uniform(-2, 2, (k, 4)) for _ in range(3))
        frames, dynamics = {}, {}
        for compiled in (False, True):
            kinematics.COMPILED = compiled
            frames[compiled] = median_call(lambda: kinematics._frames(machine, q), 10 * runs)
            dynamics[compiled] = median_call(lambda: dyn.inverse_dynamics(q, qd, qdd), 10 * runs)
        print(f"{k:>8} {frames[False] * 1e3:>13.3f} {frames[True] * 1e3:>9.3f} {frames[True] / frames[False]:>6.2f} "
              f"{dynamics[False] * 1e3:>15.3f} {dynamics[True] * 1e3:>9.3f} {dynamics[True] / dynamics[False]:>6.2f}")


def plans_table(runs: int, rounds: int, drag_steps: int) -> None:
    robot = load_robot()
    request = load_scenario("truck-loading-no-dig").updated(eta=0.5)
    previous = pipeline.plan(request, robot)

    def from_last() -> float:
        return median_call(lambda: pipeline.plan(request, robot, warm=previous), runs)

    def drag(grid: int) -> float:
        dragged = request.updated(grid=grid)
        caches.CACHES.clear()  # each round's drag meets new paths, as the first did
        planner = pipeline.WarmPlanner(robot)
        planner(dragged)
        walls = []
        for step in range(1, drag_steps + 1):
            waypoints = list(dragged.waypoints)
            waypoints[2] = (waypoints[2][0] + 0.005 * step, *waypoints[2][1:])
            start = time.perf_counter()
            out = planner(dragged.updated(waypoints=tuple(waypoints)))
            walls.append(time.perf_counter() - start)
            if not out.ok:
                raise SystemExit(f"drag step {step} did not plan: {out.message}")
        return statistics.median(walls)

    cases = {"from the last plan, grid 1000": from_last, f"drag step, grid {COARSE_GRID}": lambda: drag(COARSE_GRID),
             f"drag step, grid {request.grid}": lambda: drag(request.grid)}
    seconds: dict[tuple[str, bool], list[float]] = {}
    for _ in range(rounds):
        for compiled in (False, True):
            kinematics.COMPILED = compiled
            for name, case in cases.items():
                seconds.setdefault((name, compiled), []).append(case())
    print(f"\nwhole plans of the truck-loading-no-dig cycle, η₁ 0.5 (s, median of each of {rounds} interleaved rounds)")
    width = 8 * rounds
    print(f"{'case':<32} {'numpy':>{width}} {'compiled':>{width}} {'ratios':>{5 * rounds}}")
    for name in cases:
        numpy_s, compiled_s = seconds[(name, False)], seconds[(name, True)]
        ratios = " ".join(f"{c / n:.2f}" for n, c in zip(numpy_s, compiled_s))
        print(f"{name:<32} {' / '.join(f'{s:.3f}' for s in numpy_s):>{width}} "
              f"{' / '.join(f'{s:.3f}' for s in compiled_s):>{width}} {ratios:>{5 * rounds}}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--samples", type=int, nargs="+", default=[200, 1000, 3000, 10000])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--drag-steps", type=int, default=8)
    args = parser.parse_args()
    if kinematics.EXTENSION is None:
        raise SystemExit("the compiled chain workbench.model._chain is not built (pip install -e . with a C compiler)")
    calls_table(args.samples, args.runs)
    plans_table(args.runs, args.rounds, args.drag_steps)


if __name__ == "__main__":
    main()
