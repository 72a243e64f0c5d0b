"""Writes the example recordings in ``examples/recordings/``: the planner's own optimum, changed the way
an operator's run differs from it.

Each recording is the verified time-optimal plan (η₁ = 1, grid 200) of a built-in scenario under
the machine's own limits, sampled at 50 Hz, with every joint given white encoder noise of 5e-5 rad
(seeded), and then:

- ``truck-loading-no-dig-slow-hold.csv``: the cycle slowed uniformly ×1.3, and in the loaded leg, 3 s
  in, its clock slowed to a stop over 0.5 s (a raised-cosine ramp), held still 1 s and sped up
  again over 0.5 s: the same path, 1.3 × the optimum plus 1.5 s;
- ``truck-loading-no-dig-jab.csv``: the cycle slowed ×1.2 (within every limit) with a jab of the
  bucket: +0.05 rad and back, a raised cosine of 0.3 s starting 3 s in;
- ``lift-slow.csv``: the arm's ``lift`` (three joints, one phase) slowed ×1.25;
- ``truck-loading-slow-dig.csv``: the closed cycle with its dig (``truck-loading``, cutting loam), the
  dig slowed ×1.6 and the rest of the cycle ×1.1.

Scored under the machine's limits, the first has lost 30 % and the 1.5 s of the hold on top, all
of that in its loaded phase; the second is flagged for the bucket's jerk around 3.0–3.3 s; the
third has lost 25 %; the fourth 60 % of its dig's time and 10 % of the rest, with the fill of the
optimum's own dig (the same cut).

Run: python examples/make_recordings.py [FOLDER]   (FOLDER: where to write, by default
``examples/recordings``; then e.g. ``workbench score
examples/recordings/truck-loading-no-dig-slow-hold.csv --scenario truck-loading-no-dig --limits machine``)
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from workbench import CycleOutcome, load_robot, load_scenario, plan

HERE = Path(__file__).resolve().parent / "recordings"
RATE_HZ = 50.0
NOISE_RAD = 5e-5


def planned(name: str) -> tuple[np.ndarray, np.ndarray, tuple[str, ...], list[float]]:
    """Time (K,), joint angles (K, n), joint names and each leg's duration (s; one for a single path) of the
    verified optimum of scenario ``name``."""
    out = plan(load_scenario(name).updated(eta=1.0, grid=200, limit_set="machine"), load_robot())
    if not out.ok or out.samples is None or out.robot is None:
        raise SystemExit(f"{name}: {out.message}")
    legs = [leg.time_s for leg in out.legs] if isinstance(out, CycleOutcome) else [out.time_s]
    return out.samples.t, out.samples.q, out.robot.joint_names, legs


def resampled(t: np.ndarray, q: np.ndarray, clock: np.ndarray) -> np.ndarray:
    """q (K, n) at times t read at ``clock`` (M,) of the same motion (linear between 100 Hz samples)."""
    return np.column_stack([np.interp(clock, t, q[:, j]) for j in range(q.shape[1])])


def held(t: np.ndarray, at: float, hold: float, ramp: float) -> tuple[np.ndarray, np.ndarray]:
    """A 50 Hz clock (M,) of a run that stops smoothly at ``at`` for ``hold`` s, and the motion's own time (M,)
    at each tick: its speed falls to 0 over ``ramp`` (raised cosine) and comes back over ``ramp``."""
    fine = 1.0 / (8 * RATE_HZ)
    wall = np.arange(0.0, t[-1] + hold + ramp + 1.0, fine)
    still = np.zeros_like(wall)
    up = (wall >= at) & (wall < at + ramp)
    still[up] = (1 - np.cos(np.pi * (wall[up] - at) / ramp)) / 2
    still[(wall >= at + ramp) & (wall < at + ramp + hold)] = 1.0
    down = (wall >= at + ramp + hold) & (wall < at + 2 * ramp + hold)
    still[down] = (1 + np.cos(np.pi * (wall[down] - at - ramp - hold) / ramp)) / 2
    motion = np.concatenate([[0.0], np.cumsum((1 - still[:-1]) * fine)])
    keep = motion <= t[-1]
    return wall[keep][::8], motion[keep][::8]


def write(path: Path, t: np.ndarray, q: np.ndarray, joints: tuple[str, ...], seed: int) -> None:
    noisy = q + np.random.default_rng(seed).normal(0.0, NOISE_RAD, q.shape)
    with path.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["t", *(f"q_{j}" for j in joints)])
        w.writerows([f"{t[k]:.4f}", *(f"{v:.8f}" for v in noisy[k])] for k in range(len(t)))
    print(f"wrote {path} ({len(t)} samples, {t[-1]:.2f} s)")


def main() -> None:
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE
    folder.mkdir(exist_ok=True)
    t, q, joints, _ = planned("truck-loading-no-dig")
    wall, motion = held(1.3 * t, at=3.0, hold=1.0, ramp=0.5)
    write(folder / "truck-loading-no-dig-slow-hold.csv", wall, resampled(1.3 * t, q, motion), joints, seed=1)
    clock = np.arange(0.0, 1.2 * t[-1], 1 / RATE_HZ)
    jabbed = resampled(1.2 * t, q, clock)
    inside = (clock >= 3.0) & (clock <= 3.3)
    jabbed[inside, joints.index("bucket_joint")] += 0.05 * (1 - np.cos(2 * np.pi * (clock[inside] - 3.0) / 0.3)) / 2
    write(folder / "truck-loading-no-dig-jab.csv", clock, jabbed, joints, seed=2)
    t, q, joints, _ = planned("lift")
    clock = np.arange(0.0, 1.25 * t[-1], 1 / RATE_HZ)
    write(folder / "lift-slow.csv", clock, resampled(1.25 * t, q, clock), joints, seed=3)
    t, q, joints, legs = planned("truck-loading")
    # The run's own time of each planned instant: ×1.6 through the dig, ×1.1 after it (the legs meet at rest).
    dig = legs[0]
    run_t = np.where(t <= dig, 1.6 * t, 1.6 * dig + 1.1 * (t - dig))
    clock = np.arange(0.0, run_t[-1], 1 / RATE_HZ)
    write(folder / "truck-loading-slow-dig.csv", clock, resampled(run_t, q, clock), joints, seed=4)


if __name__ == "__main__":
    main()
