"""Ctrl-C (SIGINT) to a ``workbench serve`` process while it plans: it finishes the plan under way, stops and
joins its threads, and exits 0 with nothing on stderr (no thread is left inside the solver's compiled code
while the interpreter shuts down, which aborts the process with "FATAL: exception not rethrown")."""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from _core import wait_until

from workbench.task.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


# Slow: the plan under way at the signal is a grid-4000 cycle, finished before serve stops; in one full-suite run
# on a loaded machine serve had not stopped after 300 s (alone it stops in about 5 s). Its stderr was then read
# only once it had exited (a full pipe blocks the server's next write); it is now read as it comes, and a hang
# reports both streams. Kept out of the default run until a hang is seen with them;
# `python -m pytest -m slow tests/app/test_serve_sigint.py` runs it.
@pytest.mark.slow
def test_ctrl_c_while_a_plan_is_under_way_stops_cleanly(tmp_path):
    # A cycle on a fine grid: its first plans (the coarse one, then the full one with its references) take seconds.
    scenario = tmp_path / "fine.json"
    scenario.write_text(json.dumps(load_scenario("truck-loading-no-dig").updated(grid=4000).to_dict()))
    proc = subprocess.Popen([sys.executable, "-m", "workbench", "serve", "--port", "0", "--scenario", str(scenario)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue[str] = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True)
    reader.start()
    errors: list[str] = []  # stderr read as it comes: a full pipe would block the server's next write
    err_reader = threading.Thread(target=lambda: errors.extend(proc.stderr), daemon=True)
    err_reader.start()
    seen: list[str] = []

    def serving() -> bool:
        while not lines.empty():
            seen.append(lines.get())
        return any("Excavator workbench: http" in line for line in seen)

    try:
        assert wait_until(serving, 120.0, interval=0.05), seen
        proc.send_signal(signal.SIGINT)
        stopped = wait_until(lambda: proc.poll() is not None, 300.0, interval=0.1)
        assert stopped, f"serve did not stop; stdout {''.join(seen)[-2000:]!r}, stderr {''.join(errors)[-2000:]!r}"
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(10)
    err_reader.join(10)
    err = "".join(errors)
    while not lines.empty():
        seen.append(lines.get())
    out = "".join(seen)
    assert proc.returncode == 0, (out, err)
    assert "stopping (finishing the plan under way)" in out, out  # the signal came while a plan was under way
    assert out.index("stopping") < out.index("stopped"), out  # ... and serve returned after its threads ended
    assert err.strip() == "", err
