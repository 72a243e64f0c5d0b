"""How duration and energy move with η₁, for both gravity settings.

With gravity included the static load dominates τ, so the energy optimum is the
time optimum and η₁ changes little; with gravity compensated only τ − g counts
and the trade-off opens up (η₁ = 0 is refused there: infinitely slow).

Run: python examples/02_eta_tradeoff.py
"""

from __future__ import annotations

from workbench.config import load_scenario
from workbench.planner.pipeline import plan
from workbench.robot import load_robot


def main() -> None:
    robot = load_robot()
    for gravity in ("included", "compensated"):
        print(f"gravity {gravity}")
        for eta in (0.0, 0.05, 0.5, 1.0):
            out = plan(load_scenario("lift").updated(grid=200, eta=eta, gravity=gravity), robot)
            if out.ok:
                print(f"  η₁ = {eta:4.2f}: T = {out.time_s:7.3f} s, E = {out.energy:.4f} s")
            else:
                print(f"  η₁ = {eta:4.2f}: {out.message}")


if __name__ == "__main__":
    main()
