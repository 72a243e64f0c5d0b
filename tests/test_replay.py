"""An exported replay plays from disk in a real headless browser, without Python behind it."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _core import wait_until

from workbench.snapshot import LAUNCH_ARGS, find_chromium

ARTIFACTS = Path(__file__).resolve().parent.parent / "artifacts"


@pytest.mark.browser
def test_exported_replay_opens_from_disk_and_the_excavator_moves(tmp_path):
    from PIL import Image
    from playwright.sync_api import sync_playwright

    out = tmp_path / "replay.html"
    proc = subprocess.run([sys.executable, "-m", "workbench", "export-replay", "--grid", "100", "--fps", "20",
                           "--out", str(out)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 100_000  # the viewer is embedded, not linked
    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=find_chromium(), headless=True,
            args=list(LAUNCH_ARGS),
        )
        try:
            page = browser.new_page(viewport={"width": 900, "height": 600})
            page.goto(out.as_uri())
            page.wait_for_selector("canvas", timeout=60_000)
            # The scene is drawn (not blank) and it changes later: the arm moves. Only the 3D view
            # counts: not the playback bar at the bottom or the notice at the top left.
            def view(k: int) -> np.ndarray:
                path = ARTIFACTS / f"replay_{k}.png"
                page.screenshot(path=str(path))
                v = np.asarray(Image.open(path).convert("L"), float)[:-80].copy()
                v[:170, :340] = 0
                return v

            shown = {}

            def drawn() -> bool:
                shown["first"] = view(0)
                return shown["first"].std() > 10

            assert wait_until(drawn, 60.0, interval=0.5), "the replay's scene was never drawn"
            moved = []

            def changed() -> bool:
                moved.append((np.abs(shown["first"] - view(1)) > 20).mean())
                return moved[-1] > 0.002

            assert wait_until(changed, 60.0, interval=0.5), moved[-1]
        finally:
            browser.close()


def test_a_loading_cycle_replays_every_leg_and_frame():
    """The truck-loading cycle (four joints, three legs on one clock) records one pose per frame: the
    recording grows by about the same amount per extra frame."""
    from _core import robot

    from workbench.planner.pipeline import plan
    from workbench.replay import replay_html
    from workbench.scenario import load_scenario

    out = plan(load_scenario("truck-loading").updated(grid=100), robot())
    assert out.ok and len(out.legs) == 3, out.message
    dump = out.legs[1].samples.q
    assert np.degrees(dump[[0, -1], 0]) == pytest.approx([90.0, 90.0])  # the truck is 90° to the left
    sizes = [len(replay_html(out, robot(), fps=fps)) for fps in (1.0, 2.0, 4.0)]
    per_frame = np.diff(sizes) / (np.diff([1.0, 2.0, 4.0]) * out.time_s)
    assert per_frame.min() > 100 and per_frame.max() / per_frame.min() < 1.5
