"""The closed cycle with the dig: cut loam, swing to the truck, dump, swing back to where the dig began.

The built-in ``truck-loading`` scenario starts with a digging stroke (``dig_waypoint``): the soil resists the
teeth by the earthmoving equation and the bucket fills with what they sweep, so what a cycle loads, its
tonnes per hour and the passes that fill the truck follow from the cut. This prints them per soil, under
the paper's limits and under the machine's own, and what a soil too strong for the machine gets: a refusal
naming the soil, the joint and where.

Run: python examples/05_dig_and_load.py
"""

from __future__ import annotations

from workbench import load_robot, load_scenario, plan


def main() -> None:
    robot = load_robot()
    cycle = load_scenario("truck-loading").updated(grid=200)
    for limit_set, eta in (("paper", 0.5), ("machine", 1.0)):
        for soil in ("loose-sand", "loam"):
            out = plan(cycle.updated(soil=soil, limit_set=limit_set, eta=eta), robot)
            if not out.ok:
                print(f"{limit_set} limits, {soil}: {out.message}")
                continue
            c = out.cycle
            legs = " + ".join(f"{name} {t:.2f}" for name, t in zip(c.leg_names, c.leg_times_s))
            print(f"{limit_set} limits, η₁ {eta:g}, {soil}: cycle {c.cycle_time_s:5.2f} s ({legs} s), "
                  f"{c.payload_kg:.1f} kg a cycle, {c.tonnes_per_hour:.2f} t/h, {c.passes_per_truck} passes a truck")
    print(plan(cycle.updated(soil="clay"), robot).message)


if __name__ == "__main__":
    main()
