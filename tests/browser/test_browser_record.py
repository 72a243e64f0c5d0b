"""Recording a run in a real headless browser (Debian chromium through Playwright): "Record a run" pressed,
the bucket's lever dragged with the mouse, "Stop and score" pressed, the phase table read from the page.

Run only these: ``pytest -m browser``.
"""

from __future__ import annotations

import pytest
from _app import WAIT_S, client_of, close_notices, served, skip_without_browser, wait_for, workbench_page

from workbench.outputs.text import signed
from workbench.scoring.recording import parse_recording
from workbench.task.scenario import load_scenario

pytestmark = pytest.mark.browser
skip_without_browser()


@pytest.fixture(scope="module")
def app():
    request = load_scenario("truck-loading-no-dig").updated(grid=100, limit_set="machine", eta=1.0)
    with served(request) as (server, workbench):
        yield server, workbench


def test_a_run_driven_with_the_mouse_is_recorded_and_scored(app):
    server, workbench = app
    rec = workbench.recorder
    with workbench_page(server.get_port()) as page:
        client_of(server)
        wait_for(lambda: page.get_by_role("tab", name="Score").count() > 0, what="the Score tab")
        close_notices(page)
        page.get_by_role("tab", name="Score").click()
        page.get_by_role("button", name="Record a run").click()
        wait_for(lambda: rec.recording, what="the recording to start")
        # The bucket's lever (the fourth of four sliders from −1 to 1), dragged right with the mouse and let go.
        levers = page.locator('[role="slider"][aria-valuemin="-1"][aria-valuemax="1"]')
        wait_for(lambda: levers.count() == 4 and levers.nth(3).get_attribute("data-disabled") is None,
                 what="the levers to be enabled")
        thumb = levers.nth(3)
        thumb.scroll_into_view_if_needed()
        box = thumb.bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x + 60, y, steps=8)
        page.mouse.up()
        # The command moves the bucket the way the lever was pushed (the lever itself may have sprung back by the
        # time this looks: on a loaded machine the drive's clock catches up past its dead-man time in one go).
        wait_for(lambda: rec.drive is not None and rec.drive.q[3] > rec.drive.samples[0][1][3] + 0.02,
                 what="the bucket to move as its lever was pushed")
        start = rec.drive.samples[0][1][3]
        page.get_by_role("button", name="Stop and score").click()
        assert workbench.scoring.wait_scored(1, WAIT_S), "the recorded run was never scored"
        assert workbench.scoring.error is None, workbench.scoring.error
        doc = workbench.scoring.view.document
        read = parse_recording(rec.last_csv, "'recorded-run.csv'", workbench.robot)
        assert read.rate_hz == pytest.approx(50.0) and read.q[:, 3].max() > start + 0.02
        table = page.locator("table").filter(has_text="Optimum (s)")
        wait_for(lambda: table.count() == 1 and table.locator("tbody tr").count() == len(doc["phases"]),
                 what="the phase table")
        rows = [[cell.inner_text().strip() for cell in row.locator("td").all()] for row in table.locator("tbody tr").all()]
        for row, p in zip(rows, doc["phases"]):
            assert row == [p["name"], f"{p['operator_time_s']:.2f}", f"{p['optimal_time_s']:.2f}",
                           signed(p["time_lost_s"])]
        assert sum(float(r[1]) for r in rows) == pytest.approx(read.duration_s, abs=0.02 * len(rows))
