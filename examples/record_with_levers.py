"""Writes the lever-driven example recordings in ``examples/recordings/``: runs driven through the workbench's
own recorder (the Score tab's "Record a run"), in-process, with a scripted sequence of lever commands.

The workbench is started on ``truck-loading-no-dig`` under the machine's limits; each run starts at the plan's
start pose and is stepped at 50 Hz by the same drive the page's levers move (velocity and acceleration
limits, the URDF ranges); each lever is set again every 0.5 s, as a trainee holding it would, so the
dead-man does not spring it back. The script is a loading cycle by hand: curl and lift out of the trench,
swing to the truck while raising, open the bucket over it, swing back while lowering, lower into the
trench, all levers released at the end.

- ``levers-cycle.csv``: that cycle;
- ``levers-cycle-hesitant.csv``: the same with every lever released for 2 s before the swing back (a
  trainee waiting for the truck's driver).

Run: python examples/record_with_levers.py   (then e.g. ``workbench score
examples/recordings/levers-cycle.csv --scenario truck-loading-no-dig --limits machine``)
"""

from __future__ import annotations

from pathlib import Path

from workbench.app.lever_drive import STEP_S
from workbench.app.server import start_workbench
from workbench.task.scenario import load_scenario

HERE = Path(__file__).resolve().parent / "recordings"
HOLD_S = 0.5
"""How often the script sets its levers again (s): under the dead-man's second."""

# (seconds, (swing, boom, arm, bucket) lever commands, each −1 to 1 of the joint's full speed)
CURL_AND_LIFT = (4.0, (0.0, 1.0, 0.0, -1.0))
SWING_TO_TRUCK = (2.0, (1.0, 0.3, 0.3, 0.0))
DUMP = (3.0, (0.0, 0.0, 0.0, 1.0))
SWING_BACK = (2.0, (-1.0, -0.4, 0.0, 0.0))
LOWER = (3.0, (0.0, -0.7, -0.2, 0.3))
RELEASE = (2.0, (0.0, 0.0, 0.0, 0.0))
WAIT = (2.0, (0.0, 0.0, 0.0, 0.0))
RUNS = {
    "levers-cycle.csv": (CURL_AND_LIFT, SWING_TO_TRUCK, DUMP, SWING_BACK, LOWER, RELEASE),
    "levers-cycle-hesitant.csv": (CURL_AND_LIFT, SWING_TO_TRUCK, DUMP, WAIT, SWING_BACK, LOWER, RELEASE),
}


def main() -> None:
    request = load_scenario("truck-loading-no-dig").updated(grid=100, limit_set="machine", eta=1.0)
    server, workbench = start_workbench(request, port=0, analysis=False)
    try:
        if not (workbench.wait_published(1, 120.0) and workbench.wait_idle(120.0)):
            raise SystemExit("the workbench never showed its plan")
        rec = workbench.recorder
        for name, script in RUNS.items():
            rec.start(run_thread=False)
            for seconds, levers in script:
                for _ in range(round(seconds / HOLD_S)):
                    for joint, command in enumerate(levers):
                        rec.set_lever(joint, command)
                    rec.advance(round(HOLD_S / STEP_S))
            rec.stop()
            if rec.last_csv is None:
                raise SystemExit(f"{name}: nothing recorded")
            (HERE / name).write_bytes(rec.last_csv)
            print(f"wrote {HERE / name}")
    finally:
        workbench.close()
        server.stop()


if __name__ == "__main__":
    main()
