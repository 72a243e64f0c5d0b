"""An operator's run scored against the fastest the machine could have done the same path.

Reads ``examples/recordings/truck-loading-no-dig-slow-hold.csv`` (made by ``examples/make_recordings.py``:
the cycle's optimum slowed ×1.3 with a 1 s hold in the loaded leg, sampled at 50 Hz with encoder
noise), finds its phases from the motion, plans each phase's own path rest to rest under the
machine's limits at η₁ = 1, and prints where the time went, the limits broken, and what the path
chosen cost against the optimum on the scenario's own waypoints.

Run: python examples/04_score_a_run.py
"""

from __future__ import annotations

from pathlib import Path

from workbench import load_machine, load_robot, load_scenario, read_recording, score_run
from workbench.outputs.text import signed

RECORDING = Path(__file__).resolve().parent / "recordings" / "truck-loading-no-dig-slow-hold.csv"


def main() -> None:
    arm = load_robot()
    run = read_recording(RECORDING, load_machine())
    request = load_scenario("truck-loading-no-dig").updated(eta=1.0, grid=200, limit_set="machine").validate()
    report = score_run(run, request, arm).document()
    print(f"score {report['score']:.1f}: {report['operator_time_s']:.2f} s against {report['optimal_time_s']:.2f} s "
          f"on the same path ({signed(report['time_lost_s'])} s lost)")
    for p in report["phases"]:
        print(f"  {p['name']:7s} run {p['operator_time_s']:5.2f} s, optimum {p['optimal_time_s']:5.2f} s, "
              f"lost {signed(p['time_lost_s']):>5} s")
    print(f"  limits broken: {len(report['violations']) or 'none'}")
    cost = report["scenario_optimum"]["path_choice_cost_s"]
    print(f"  the path chosen cost {signed(cost)} s against the optimum on the task's own waypoints")


if __name__ == "__main__":
    main()
