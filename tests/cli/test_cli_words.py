"""What the command line says: units on every figure, every choice in its help, defaults and the files written."""

from __future__ import annotations

import re

import pytest
from _core import robot, run_cli

from workbench.task.request import ENERGY_MEASURES


@pytest.fixture(autouse=True)
def wide_help(monkeypatch):
    """argparse wraps help to the terminal's width: one line per option here."""
    monkeypatch.setenv("COLUMNS", "1000")


def option_help(text: str, option: str) -> str:
    """The help of ``option`` in an argparse ``--help`` text: its line, and the next one when argparse puts the
    help under a long metavar."""
    lines = text.splitlines()
    (k,) = [k for k, line in enumerate(lines) if line.strip().startswith(option + " ")]
    following = lines[k + 1] if k + 1 < len(lines) else ""
    under = following.startswith(" " * 8) and not following.strip().startswith("-")
    return lines[k] + (" " + following.strip() if under else "")


def test_a_cycles_energy_per_tonne_has_its_unit():
    """``plan --scenario truck-loading-no-dig`` prints the energy per tonne in s/t (the effort measure is in seconds),
    the same figure the planner's cycle metrics hold."""
    from workbench.planner.pipeline import plan
    from workbench.task.scenario import load_scenario

    code, out, err = run_cli("plan", "--scenario", "truck-loading-no-dig", "--grid", "100")
    assert code == 0, err
    printed = float(re.search(r"energy (\d+\.\d+) s/t \(effort\)", out).group(1))
    outcome = plan(load_scenario("truck-loading-no-dig").updated(grid=100), robot())
    assert printed == pytest.approx(outcome.cycle.energy_per_tonne, abs=5e-4)
    assert not re.search(r"\d/t", out.replace(" s/t", "").replace(" kJ/t", ""))  # no figure per tonne without a unit


def test_plan_help_lists_every_energy_measure_and_etas_range():
    code, out, _ = run_cli("plan", "--help")
    assert code == 0
    energy = option_help(out, "--energy")
    assert all(measure in energy for measure in ENERGY_MEASURES)
    assert "hydraulic (" in energy  # named and described, not only in the metavar
    eta = option_help(out, "--eta")
    assert "[0, 1]" not in eta and "above 0 and at most 1" in eta


def test_sweep_help_shows_the_defaults_and_the_files_a_sweep_writes(tmp_path):
    code, out, _ = run_cli("sweep", "--help")
    assert code == 0
    for option, default in (("--payloads", "53,70,79"), ("--etas", "0.1,0.25,0.5,0.75,1"), ("--scenario", "lift"),
                            ("--backend", "banded"), ("--out", "./sweep")):
        assert f"(default: {default})" in option_help(out, option), option
    folder = tmp_path / "sw"
    code, _, err = run_cli("sweep", "--payloads", "70", "--etas", "1", "--grid", "60", "--workers", "1",
                           "--out", folder)
    assert code == 0, err
    written = sorted(p.name for p in folder.iterdir())
    assert written and all(name in out for name in written), (written, out)
