"""An exported replay plays from disk in a real headless browser, without Python behind it."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _core import wait_until

from workbench.app.snapshot import LAUNCH_ARGS, find_chromium

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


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
    """The truck-loading-no-dig cycle (four joints, three legs on one clock) records one pose per frame: the
    recording grows by about the same amount per extra frame."""
    from _core import robot

    from workbench.outputs.replay import replay_html
    from workbench.planner.pipeline import plan
    from workbench.task.scenario import load_scenario

    out = plan(load_scenario("truck-loading-no-dig").updated(grid=100), robot())
    assert out.ok and len(out.legs) == 3, out.message
    dump = out.legs[1].samples.q
    assert np.degrees(dump[[0, -1], 0]) == pytest.approx([90.0, 90.0])  # the truck is 90° to the left
    sizes = [len(replay_html(out, robot(), fps=fps)) for fps in (1.0, 2.0, 4.0)]
    per_frame = np.diff(sizes) / (np.diff([1.0, 2.0, 4.0]) * out.time_s)
    assert per_frame.min() > 100 and per_frame.max() / per_frame.min() < 1.5


def recording(html: str) -> tuple[list, list[bytes]]:
    """The messages (time, message) of a replay HTML's embedded recording, and its binary buffers: base64 of
    8 bytes of inner size and zstd; inside, 8 bytes of msgpack length, the msgpack, then the buffers (each
    starting at a multiple of 8 bytes)."""
    import base64
    import re

    import msgspec
    import zstandard

    raw = base64.b64decode(re.search(r'__VISER_EMBED_DATA__\s*=\s*"([^"]+)"', html).group(1))
    inner = zstandard.ZstdDecompressor().decompress(raw[8:], max_output_size=int.from_bytes(raw[:8], "little"))
    length = int.from_bytes(inner[:8], "little")
    doc = msgspec.msgpack.decode(inner[8 : 8 + length])
    buffers, at = [], 8 + length
    for size in doc["binaryBufferLengths"]:
        at += -at % 8
        buffers.append(inner[at : at + size])
        at += size
    return doc["messages"], buffers


def test_the_replay_draws_what_the_workbench_shows():
    """truck-loading-no-dig's replay, decoded: the truck's and the dig area's boxes, a barrel and a rod per hydraulic
    cylinder (its barrel recoloured by its pressure), and the path in the three legs' colours."""
    from _core import robot

    from workbench.outputs.cylinder_look import PRESSURE_COLORS
    from workbench.outputs.look import LEG_COLORS
    from workbench.outputs.replay import replay_html
    from workbench.planner.pipeline import plan
    from workbench.task.scenario import load_scenario

    request = load_scenario("truck-loading-no-dig").updated(grid=100)
    out = plan(request, robot())
    assert out.ok, out.message
    messages, buffers = recording(replay_html(out, robot(), fps=2.0))
    drawn: dict[str, set[str]] = {}
    for _, m in messages:
        drawn.setdefault(m["type"], set()).add(m.get("name"))
    trucks = [b for b in request.scene.boxes() if b.drawn and b.group == "truck"]
    assert trucks and {f"/worksite/truck_{k}" for k in range(len(trucks))} <= drawn["BoxMessage"]
    assert "/worksite/dig_area" in drawn["BoxMessage"]
    names = [c.name for c in robot().hydraulics.cylinders]
    assert {f"/cylinders/{n}/{part}" for n in names for part in ("barrel", "rod")} == drawn["CylinderMessage"]
    recoloured = [m["updates"]["color"] for _, m in messages
                  if m["type"] == "SceneNodeUpdateMessage" and m["name"].endswith("/barrel") and "color" in m["updates"]]
    assert any(tuple(c) != PRESSURE_COLORS[0] for c in recoloured)  # the pressure shows
    (path,) = [m for _, m in messages if m["type"] == "LineSegmentsMessage"]
    colors = path["props"]["colors"]
    rows = np.frombuffer(buffers[colors["__binary_index"]], np.dtype(colors["dtype"])).reshape(-1, 3)
    assert {tuple(int(c) for c in row) for row in rows} == {LEG_COLORS[n] for n in ("loaded", "dump", "return")}
