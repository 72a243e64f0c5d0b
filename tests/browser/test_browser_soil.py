"""The Task folder's Soil dropdown in a real headless browser (Debian chromium through Playwright): on the
dig, a user picks a soil too strong to cut and is told why while the last good plan stays; a weaker soil
replans with less torque on the bucket.

Run only these: ``pytest -m browser``.
"""

from __future__ import annotations

import pytest
from _app import WAIT_S, choose, dropdown, duration_text, served, skip_without_browser, wait_for, workbench_page

from workbench.task.scenario import load_scenario

pytestmark = pytest.mark.browser
skip_without_browser()


@pytest.fixture(scope="module")
def app():
    request = load_scenario("dig").updated(grid=200)
    with served(request) as (server, workbench):
        yield server, workbench


def bucket_torque_share(workbench) -> float:
    out = workbench.view.outcome
    return float(out.verification.ratios["effort"][out.robot.joint_names.index("bucket_joint")])


def test_a_soil_too_strong_is_refused_and_a_weaker_one_replans(app):
    server, workbench = app
    with workbench_page(server.get_port()) as page:
        box = dropdown(page, "Soil")
        assert box.input_value() == "loam"
        wait_for(lambda: page.get_by_text("cutting loam").count() >= 1, what="the readout of the loam plan")
        loam_share, loam_time = bucket_torque_share(workbench), workbench.view.duration
        choose(page, "Soil", "clay")
        wait_for(lambda: page.get_by_text("soil 'clay' cannot be cut").count() >= 1, what="the refusal")
        assert workbench.wait_idle(WAIT_S)
        # Planned and found impossible: the fault says why, the last good plan stays on screen, and the dropdown
        # keeps what was asked (as the payload's box does with a payload found too heavy).
        assert workbench.fault is not None and "soil 'clay' cannot be cut" in workbench.fault.message
        assert "bucket_joint" in workbench.fault.message
        assert workbench.view.outcome.request.soil == "loam" and workbench.view.duration == loam_time
        assert box.input_value() == "clay"
        choose(page, "Soil", "loose-sand")
        wait_for(lambda: workbench.state.request.soil == "loose-sand", what="the choice to arrive")
        assert workbench.wait_idle(WAIT_S) and workbench.fault is None
        wait_for(lambda: page.get_by_text("cutting loose-sand").count() >= 1, what="the readout of the sand plan")
        assert workbench.view.outcome.verification.passed
        assert bucket_torque_share(workbench) < 0.9 * loam_share
        wait_for(lambda: duration_text(page) == pytest.approx(workbench.view.duration, abs=0.006), what="the duration")
