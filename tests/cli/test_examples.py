"""The examples run as a user runs them (``python examples/NN_*.py``) and say what their docstrings promise;
``make_recordings.py`` writes the committed recordings again."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
DEADLINE_S = 600.0
"""A run that takes longer has hung: each takes seconds."""


def run_example(name: str, *args: str, cwd: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(EXAMPLES.parent)}
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=DEADLINE_S)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    return done.stdout


@pytest.mark.parametrize(("name", "words"), [
    ("01_plan_lift.py", ["ok - verified", "jerk passes"]),
    ("02_eta_tradeoff.py", ["energy effort", "energy torque"]),
    ("03_truck_loading.py", ["η₁ = 1.00: cycle", "the bucket passes into the truck's left side"]),
    ("04_score_a_run.py", ["loaded  run", "the path chosen cost +0.00 s"]),
    ("05_dig_and_load.py", ["machine limits, η₁ 1, loam: cycle", "soil 'clay' cannot be cut along this path"]),
])
def test_an_example_runs_and_prints_what_it_says(tmp_path, name, words):
    out = run_example(name, cwd=tmp_path)
    for w in words:
        assert w in out, out
    assert "-0.00" not in out


def _rows(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], float)


def test_make_recordings_writes_the_committed_recordings_again(tmp_path):
    out = run_example("make_recordings.py", str(tmp_path / "rec"), cwd=tmp_path)
    written = sorted((tmp_path / "rec").glob("*.csv"))
    assert [p.name for p in written] == sorted(
        ["truck-loading-no-dig-slow-hold.csv", "truck-loading-no-dig-jab.csv", "lift-slow.csv",
         "truck-loading-slow-dig.csv"])
    assert out.count("wrote") == len(written)
    for path in written:
        header, values = _rows(path)
        committed_header, committed = _rows(EXAMPLES / "recordings" / path.name)
        assert header == committed_header and values.shape == committed.shape, path.name
        assert np.array_equal(values[:, 0], committed[:, 0]), path.name
        # Angles to a micro-radian: the plans are the same up to floating point on another machine.
        assert np.abs(values[:, 1:] - committed[:, 1:]).max() < 1e-6, path.name
