"""Durations and energies of a fixed set of plans, to show that a change of the code's layout changed no plan.

The set: the built-in ``lift``, ``lift-to-truck``, ``dig``, ``truck-loading`` and ``truck-loading-no-dig``, and 20
seeded random planar paths (three waypoints, the tip poses of joint angles drawn inside the ranges, each step at most 0.4 rad a joint).

    python benchmarks/plan_fingerprint.py --write before.json      # on the old code
    python benchmarks/plan_fingerprint.py --against before.json    # on the new: the largest relative change

Exit 1 if any plan's status, duration or energy differs by more than ``--rtol`` (default 1e-9).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from workbench import load_robot, load_scenario, plan
from workbench.model.kinematics import tip_pose

SEED = 20261225
RANDOM_PATHS = 20
GRID = 200


def random_requests(robot, count: int = RANDOM_PATHS, seed: int = SEED):
    """``count`` planar requests through three reachable waypoints each (seeded)."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.limits.lower + 0.1, robot.limits.upper - 0.1  # the steps stay inside: 0.4 from each end
    base = load_scenario("lift").updated(grid=GRID)
    for k in range(count):
        q = np.cumsum([rng.uniform(lo + 0.4, hi - 0.4), *rng.uniform(-0.4, 0.4, size=(2, robot.dof))], axis=0)
        pose = tip_pose(robot, q)
        yield f"random-{k:02d}", base.updated(waypoints=tuple(tuple(float(v) for v in p) for p in pose))


def fingerprint() -> dict[str, dict]:
    """name → {status, time_s, energies} of every plan of the set."""
    robot = load_robot()
    names = ("lift", "lift-to-truck", "dig", "truck-loading", "truck-loading-no-dig")
    requests = [(name, load_scenario(name).updated(grid=GRID)) for name in names]
    requests += list(random_requests(robot))
    out = {}
    for name, request in requests:
        o = plan(request, robot)
        out[name] = {"status": o.status.value, "time_s": o.time_s, "energies": dict(o.energies)}
    return out


def largest_change(old: dict, new: dict) -> tuple[float, list[str]]:
    """The largest relative change of a duration or energy, and the plans whose status or set differs."""
    worst, differ = 0.0, []
    for name in sorted(set(old) | set(new)):
        a, b = old.get(name), new.get(name)
        if a is None or b is None or a["status"] != b["status"] or set(a["energies"]) != set(b["energies"]):
            differ.append(name)
            continue
        pairs = [(a["time_s"], b["time_s"])] + [(a["energies"][k], b["energies"][k]) for k in a["energies"]]
        for x, y in pairs:
            if math.isnan(x) and math.isnan(y):
                continue
            worst = max(worst, abs(x - y) / max(abs(x), 1e-300))
    return worst, differ


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", help="write the fingerprint to this JSON file")
    parser.add_argument("--against", help="compare with a fingerprint written before")
    parser.add_argument("--rtol", type=float, default=1e-9)
    args = parser.parse_args()
    now = fingerprint()
    ok = sum(v["status"] == "ok" for v in now.values())
    print(f"{len(now)} plans, {ok} ok")
    if args.write:
        with open(args.write, "w") as f:
            json.dump(now, f, indent=1)
    if args.against:
        with open(args.against) as f:
            before = json.load(f)
        worst, differ = largest_change(before, now)
        print(f"largest relative change of a duration or energy: {worst:.3g}; plans whose status differs: {differ}")
        return 0 if worst <= args.rtol and not differ else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
