"""Snapshot tests: pictures of the workbench at fixed scenarios and times against stored references.

Each case renders the page with :func:`workbench.app.snapshot.snapshot` at the default
1600×900, halves it to 800×450 (box filter; the references stay small) and compares
it with ``tests/browser/snapshots/<case>.png``: the test fails if more than
``MAX_DIFFERING`` (0.5 %) of the pixels differ by more than ``THRESHOLD`` (32 of
255) in any channel. The rendering, the reference and the difference mask of a
failing case are written to ``artifacts/``.

Why 0.5 %: run to run on one machine the pictures are identical apart from the
solver-time digits in the readout (measured over three runs: below 0.01 % of the
pixels), while a real change is small at 800×450 — pausing at 4.0 s instead of
3.6 s (the arm a little further along) changes 0.8 % of the pixels, at 6.0 s 1.3 %.
A few percent would miss those. A change of numbers alone (payload 70 → 20 kg
with gravity included: 0.06 %) is below the limit; the in-process tests read those
numbers. On a machine with other fonts, loosen the limit with
``SNAPSHOT_MAX_DIFFERING=0.03`` (a fraction) or refresh the references there.

Refresh the references after an intended change to the look, then look at them
before committing::

    UPDATE_SNAPSHOTS=1 python -m pytest tests/browser/test_snapshot.py -m browser

The command-line tests at the end check ``workbench snapshot`` itself: one run as
a subprocess (PNG of the requested size), and bad input in-process (exit 2, no browser).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench.app.snapshot import colour_count, find_chromium, parse_size, snapshot
from workbench.cli import main
from workbench.task.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
REFERENCES = Path(__file__).resolve().parent / "snapshots"
ARTIFACTS = ROOT / "artifacts"
REFERENCE_SIZE = (800, 450)
THRESHOLD = 32
MAX_DIFFERING = float(os.environ.get("SNAPSHOT_MAX_DIFFERING", "0.005"))
UPDATE = os.environ.get("UPDATE_SNAPSHOTS", "") not in ("", "0")

CASES = {
    # The default task at 40 % of its duration (mid-lift), the Plan tab: readout and the four plots.
    "lift_plan": (load_scenario("lift"), None, "Plan"),
    # Table 3's torques on τ − g at t = 6 s, the Trade-off tab: the T–E front over η₁ (not flat here).
    "lift_compensated_tradeoff": (load_scenario("lift").updated(gravity="compensated"), 6.0, "Trade-off"),
    # The closed cycle with its dig under the machine's limits, 1.5 s in (cutting): the work site, the four legs'
    # colours, and plots that span the motion (the arm has no velocity or acceleration limit to draw).
    "truck_loading_machine_plan": (load_scenario("truck-loading").updated(limit_set="machine", eta=1.0, grid=300),
                                   1.5, "Plan"),
}

def image_difference(a, b, threshold: int = 40) -> float:
    """Fraction of pixels whose largest channel difference exceeds ``threshold`` (0–255); same-size RGB arrays."""
    a = np.asarray(a, np.int16)
    b = np.asarray(b, np.int16)
    if a.shape != b.shape:
        raise ValueError(f"images differ in size: {a.shape} vs {b.shape}")
    return float((np.abs(a - b).max(axis=-1) > threshold).mean())


needs_browser = pytest.mark.skipif(find_chromium() is None, reason="no chromium on PATH")


def _image(path: Path):
    from PIL import Image

    return Image.open(path).convert("RGB")


@pytest.mark.browser
@needs_browser
@pytest.mark.parametrize("case", sorted(CASES))
def test_workbench_looks_like_its_reference(case, tmp_path):
    from PIL import Image

    request, time_s, tab = CASES[case]
    shot = snapshot(request, tmp_path / "full.png", time_s=time_s, tab=tab)
    assert shot.size == (1600, 900)
    if time_s is not None:
        assert shot.time_s == pytest.approx(time_s)
    else:
        assert shot.time_s == pytest.approx(0.4 * shot.duration_s)
    full = _image(shot.path)
    assert full.size == shot.size
    small = full.resize(REFERENCE_SIZE, Image.BOX)
    reference = REFERENCES / f"{case}.png"
    if UPDATE or not reference.exists():
        REFERENCES.mkdir(exist_ok=True)
        small.save(reference, optimize=True)
        if not UPDATE:
            pytest.fail(f"no reference for {case}: wrote {reference}; check it and commit it")
        return
    expected = _image(reference)
    assert expected.size == REFERENCE_SIZE, f"{reference} is {expected.size}, expected {REFERENCE_SIZE}"
    differing = image_difference(np.asarray(small), np.asarray(expected), THRESHOLD)
    print(f"{case}: {100 * differing:.4f} % of pixels differ from the reference by more than {THRESHOLD}")
    if differing > MAX_DIFFERING:
        ARTIFACTS.mkdir(exist_ok=True)
        small.save(ARTIFACTS / f"snapshot_{case}_actual.png")
        expected.save(ARTIFACTS / f"snapshot_{case}_reference.png")
        mask = np.abs(np.asarray(small, np.int16) - np.asarray(expected, np.int16)).max(axis=-1) > THRESHOLD
        Image.fromarray((mask * 255).astype(np.uint8)).save(ARTIFACTS / f"snapshot_{case}_diff.png")
    assert differing <= MAX_DIFFERING, (
        f"{case}: {100 * differing:.2f} % of pixels differ by more than {THRESHOLD} (allowed "
        f"{100 * MAX_DIFFERING:g} %); see artifacts/snapshot_{case}_*.png, or refresh with UPDATE_SNAPSHOTS=1"
    )


def test_image_difference_counts_pixels_beyond_the_threshold():
    a = np.zeros((10, 10, 3), np.uint8)
    b = a.copy()
    b[0, :5] = (0, 0, 41)
    b[1, :5] = (40, 40, 40)  # at the threshold: not counted
    assert image_difference(a, b, 40) == pytest.approx(0.05)
    with pytest.raises(ValueError):
        image_difference(a, np.zeros((5, 5, 3)))


# -- the command line ----------------------------------------------------------------------


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "workbench", "snapshot", *args], capture_output=True, text=True, timeout=300, check=False
    )


@pytest.mark.browser
@needs_browser
def test_snapshot_command_writes_a_png_of_the_requested_size(tmp_path):
    out = tmp_path / "X.png"
    proc = run("--size", "640x360", "--out", str(out), "--grid", "200")
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {out}" in proc.stdout and "640x360" in proc.stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = _image(out)
    assert image.size == (640, 360)
    assert colour_count(np.asarray(image)) > 50  # a drawn page, not a blank one


def test_colour_count_counts_the_distinct_colours_in_steps_of_8():
    rng = np.random.default_rng(7)
    for _ in range(30):
        image = rng.integers(0, 256, (int(rng.integers(1, 50)), int(rng.integers(1, 50)), 3), dtype=np.uint8)
        if rng.random() < 0.5:
            image = image // 96 * 96  # few colours
        assert colour_count(image) == len(np.unique(image.reshape(-1, 3) // 8, axis=0))


@pytest.mark.parametrize(
    "args, words",
    [
        (["--scenario", "nope"], "no such built-in scenario"),
        (["--size", "640by360"], "expected WIDTHxHEIGHT"),
        (["--size", "64x36"], "out of range"),
        (["--time", "-1"], "--time"),
        (["--eta", "2"], "eta"),
        (["--out", "/nonexistent-dir/x.png"], "no such directory"),
        (["--tab", "Settings"], "--tab: expected one of ('Plan', 'Hydraulics', 'Trade-off', 'Jerk', 'Score')"),
    ],
)
def test_snapshot_command_bad_input_exits_2(tmp_path, capsys, args, words):
    if "--out" not in args:
        args = [*args, "--out", str(tmp_path / "x.png")]
    assert main(["snapshot", *args]) == 2  # in-process: what the console script runs
    assert words in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_snapshot_command_refused_plan_exits_2_before_any_browser(tmp_path, capsys):
    assert main(["snapshot", "--payload", "5000", "--grid", "100", "--out", str(tmp_path / "x.png")]) == 2
    assert "too heavy" in capsys.readouterr().err and not (tmp_path / "x.png").exists()


def test_parse_size():
    assert parse_size("1600x900") == (1600, 900) and parse_size(" 640 X 360 ") == (640, 360)
    for bad in ("", "1600", "x900", "1600x", "1.5x2", "-640x360"):
        with pytest.raises(ValueError):
            parse_size(bad)
