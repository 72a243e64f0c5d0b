"""The Task folder's Limits dropdown driven in a real headless browser (Debian chromium through Playwright):
a user picks the machine's own limits with the mouse and the page replans and shows the faster plan.

Run only these: ``pytest -m browser``; skip them: ``pytest -m "not browser"``.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _app import (
    WAIT_S,
    choose,
    dropdown,
    duration_text,
    served,
    skip_without_browser,
    wait_for,
    workbench_page,
)

from workbench.task.scenario import load_scenario

pytestmark = pytest.mark.browser
skip_without_browser()

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


@pytest.fixture(scope="module")
def app():
    request = load_scenario("lift").updated(grid=200)
    with served(request) as (server, workbench):
        yield server, workbench


def test_choosing_the_machines_limits_replans_faster_and_back(app):
    server, workbench = app
    with workbench_page(server.get_port()) as page:
        box = dropdown(page, "Limits")
        assert box.input_value() == "paper"
        wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006), what="the readout")
        paper = duration_text(page)
        choose(page, "Limits", "machine")
        wait_for(lambda: workbench.state.request.limit_set == "machine", what="the choice to arrive")
        assert workbench.wait_idle(WAIT_S) and workbench.fault is None
        wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006), what="the replan")
        machine = duration_text(page)
        assert workbench.view.outcome.request.limit_set == "machine" and workbench.view.outcome.verification.passed
        assert machine < 0.8 * paper
        assert page.get_by_text("machine limits").count() >= 1 and page.get_by_text("no limit").count() >= 1
        assert box.input_value() == "machine"
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "browser_limits_machine.png"))
        choose(page, "Limits", "paper")
        wait_for(lambda: workbench.state.request.limit_set == "paper", what="paper again")
        assert workbench.wait_idle(WAIT_S)
        wait_for(lambda: duration_text(page) == pytest.approx(paper, abs=0.006), what="the paper plan again")
