"""The Score tab in a real headless browser (Debian chromium through Playwright): a recording uploaded
through the page's file chooser, its phase table read from the page, and the optimum's ghost found
on the canvas where the optimum is, away from the run's machine.

Run only these: ``pytest -m browser``.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pytest
from _app import (
    WAIT_S,
    client_of,
    close_notices,
    project,
    scene_box,
    served,
    skip_without_browser,
    wait_for,
    workbench_page,
)
from _core import wait_until
from PIL import Image

from workbench.app.scene import CAMERA_LOOK_AT, CAMERA_POSITION
from workbench.model.kinematics import link_frames
from workbench.model.robot import MACHINE_JOINT_NAMES
from workbench.outputs.text import signed
from workbench.planner.pipeline import plan
from workbench.task.scenario import load_scenario

pytestmark = pytest.mark.browser
skip_without_browser()

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
SLOWER = 3.0
"""The run is the optimum at a third of its speed: from a few seconds in until near its end, the ghost is far
ahead of it (or done, waiting at its end pose)."""


@pytest.fixture(scope="module")
def app():
    request = load_scenario("truck-loading-no-dig").updated(grid=100, limit_set="machine", eta=1.0)
    with served(request) as (server, workbench):
        yield server, workbench


@pytest.fixture(scope="module")
def recording(app, tmp_path_factory):
    _, workbench = app
    outcome = plan(workbench.state.request, workbench.robot)
    assert outcome.ok, outcome.message
    path = tmp_path_factory.mktemp("score") / "slow-run.csv"
    t, q = SLOWER * outcome.samples.t, outcome.samples.q
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["t", *(f"q_{j}" for j in MACHINE_JOINT_NAMES)])
    w.writerows([repr(float(t[k])), *(repr(float(v)) for v in q[k])] for k in range(len(t)))
    path.write_text(buf.getvalue())
    return path


def upload(page, workbench, recording: Path) -> None:
    """Open the Score tab and load ``recording`` through the page's file chooser, as a trainer does; wait until
    it is scored."""
    wait_for(lambda: page.get_by_role("tab", name="Score").count() > 0, what="the Score tab")
    close_notices(page)
    page.get_by_role("tab", name="Score").click()
    with page.expect_file_chooser(timeout=WAIT_S * 1000) as chooser:
        page.get_by_role("button", name="Load recording").click()
    chooser.value.set_files(str(recording))
    assert workbench.scoring.wait_scored(1, WAIT_S), "the upload was never scored"
    assert workbench.scoring.error is None, workbench.scoring.error


def view_duration(workbench) -> float:
    return workbench.scoring.view.duration


def patch_colour(image: np.ndarray, x: float, y: float, r: int = 1) -> np.ndarray:
    """Median RGB of the (2r+1)² pixels around page pixel (x, y) of a canvas screenshot."""
    xi, yi = int(round(x)), int(round(y))
    return np.median(image[yi - r : yi + r + 1, xi - r : xi + r + 1, :3].reshape(-1, 3), axis=0)


def test_a_recording_uploaded_shows_its_phase_table_and_the_ghost(app, recording):
    server, workbench = app
    with workbench_page(server.get_port()) as page:
        client = client_of(server)
        upload(page, workbench, recording)
        doc = workbench.scoring.view.document
        # The phase table as the page shows it.
        table = page.locator("table").filter(has_text="Optimum (s)")
        wait_for(lambda: table.count() == 1 and table.locator("tbody tr").count() == len(doc["phases"]),
                 what="the phase table")
        rows = [[cell.inner_text().strip() for cell in row.locator("td").all()] for row in table.locator("tbody tr").all()]
        assert [r[0] for r in rows] == ["loaded", "dump", "return"]
        for row, p in zip(rows, doc["phases"]):
            assert row[1:] == [f"{p['operator_time_s']:.2f}", f"{p['optimal_time_s']:.2f}", signed(p["time_lost_s"])]
            assert p["time_lost_s"] == pytest.approx((SLOWER - 1) * p["optimal_time_s"], rel=0.03, abs=0.05)
        # Scrubbed to 8 s with the keyboard: the ghost is over the truck, tipping the load out, while the run is
        # still lifting out of the trench. The optimum's arm is drawn in the ghost's light blue where it is,
        # the run's boom in the machine's yellow where the run's is.
        scrub_to = 8.0
        slider = page.locator(f'[role="slider"][aria-valuemax="{round(view_duration(workbench), 2):g}"]').first
        # Paused first, as a trainer would before scrubbing: the page's slider then shows where the run stopped
        # (no playback frame still on its way to overwrite a key press).
        page.get_by_role("button", name="Pause run").click()
        wait_for(lambda: not workbench.scoring.clock.playing, what="the run to pause")
        step = workbench.panels.score_tab.time.step
        wait_for(lambda: abs(float(slider.get_attribute("aria-valuenow")) - workbench.scoring.clock.t) <= step,
                 what="the page's slider to show the paused time")
        slider.focus()
        page.keyboard.press("Home")
        for _ in range(int(round(scrub_to / workbench.panels.score_tab.time.step))):
            page.keyboard.press("ArrowRight")
        wait_for(lambda: abs(workbench.scoring.clock.t - scrub_to) < 1e-3 and not workbench.scoring.clock.playing,
                 what="the scrub to arrive")
        # The arrow keys that scrubbed the slider also turn viser's camera, by how long each key was held over
        # how many frames: the view is put back where the workbench starts it, as a trainer would.
        client.camera.up_direction = (0.0, 0.0, 1.0)
        client.camera.position = CAMERA_POSITION
        client.camera.look_at = CAMERA_LOOK_AT
        wait_for(lambda: np.allclose(client.camera.position, CAMERA_POSITION, atol=1e-3)
                 and np.allclose(client.camera.look_at, CAMERA_LOOK_AT, atol=1e-3), what="the camera to be put back")
        view, t = workbench.scoring.view, workbench.scoring.clock.t

        def box_centre(q, link, centre):
            """A point of a link (its URDF visual box's centre, in the link's frame) at joint angles q."""
            rots, origins = link_frames(workbench.robot, q[None])
            return origins[0, link] + rots[0, link] @ np.asarray(centre)

        # Three points along each box: a waypoint's handle, drawn over everything, may cover one of them.
        ghost_at = [box_centre(view.optimum_q[view.optimum_at(t)], 2, (x, 0.0, 0.03)) for x in (0.28, 0.34, 0.40)]
        run_at = [box_centre(view.run_q[view.run_at(t)], 1, (x, 0.0, 0.15)) for x in (1.025, 1.085, 1.145)]
        assert np.linalg.norm(ghost_at[1] - run_at[1]) > 0.5  # the arm's box and the boom's outer box
        box = scene_box(page)
        seen: dict = {}

        def drawn() -> bool:
            """A screenshot with the paused frame drawn (software WebGL lags behind on a busy machine), the two
            points projected with the camera as the page reports it now (its report can trail the page's view)."""
            png = page.screenshot()
            image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(float)
            seen["ghost"] = [patch_colour(image, *project(client, p, box)) for p in ghost_at]
            seen["run"] = [patch_colour(image, *project(client, p, box)) for p in run_at]
            seen["png"] = png
            light_blue = sum(c[2] > c[0] + 20 for c in seen["ghost"])
            yellow = sum(c[0] > c[2] + 40 for c in seen["run"])
            return light_blue >= 2 and yellow >= 2

        drawn_in_time = wait_until(drawn, WAIT_S, interval=1.0)
        ARTIFACTS.mkdir(exist_ok=True)
        (ARTIFACTS / "browser_score.png").write_bytes(seen["png"])
        ghost, run = seen["ghost"], seen["run"]
        assert drawn_in_time, f"ghost's arm {ghost} not light blue, or the run's boom {run} not the machine's yellow"


def test_a_run_with_its_dig_shows_the_dig_phase_and_its_fill():
    """The closed cycle's example recording (its dig slowed ×1.6) uploaded against ``truck-loading``: the page's
    phase table starts with the dig, which lost the most, and the summary says what the dig put in the bucket."""
    recording = Path(__file__).resolve().parents[2] / "examples" / "recordings" / "truck-loading-slow-dig.csv"
    request = load_scenario("truck-loading").updated(grid=100, limit_set="machine", eta=1.0)
    with served(request) as (server, workbench), workbench_page(server.get_port()) as page:
        upload(page, workbench, recording)
        doc = workbench.scoring.view.document
        table = page.locator("table").filter(has_text="Optimum (s)")
        wait_for(lambda: table.count() == 1 and table.locator("tbody tr").count() == 4, what="the phase table")
        rows = [[cell.inner_text().strip() for cell in row.locator("td").all()] for row in table.locator("tbody tr").all()]
        assert [r[0] for r in rows] == ["dig", "loaded", "dump", "return"]
        lost = [float(r[3]) for r in rows]
        assert lost[0] == max(lost) and lost[0] > 1.0
        fill = f"the dig filled the bucket with {doc['fill_kg']:.1f} kg"
        wait_for(lambda: page.get_by_text(fill).count() >= 1, what="the fill in the summary")
        assert doc["fill_kg"] > 50.0
