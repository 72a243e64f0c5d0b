"""A loading cycle about the swing axis without its dig: swing 90° to a truck, dump, swing back.

The built-in ``truck-loading-no-dig`` scenario (the bucket filled at the start; ``truck-loading`` is
the closed cycle with its dig, ``examples/05_dig_and_load.py``) has ``[x, y, z, pitch]`` waypoints, so it is planned on
the four-joint machine (swing, boom, arm, bucket), and a ``dump_waypoint``, so it is planned as
a cycle: the loaded leg, the dump and the empty return, each rest to rest and verified. This
prints what a cycle yields against η₁ (tonnes per hour; the dynamic effort per tonne falls as the
cycle slows, the pump's energy per tonne hardly moves: the oil moved is the path's), and what a waypoint
moved into the truck's side gets: a refusal naming the leg, segment, obstacle and clearance.

Run: python examples/03_truck_loading.py
"""

from __future__ import annotations

from workbench import load_robot, load_scenario, plan


def main() -> None:
    robot = load_robot()
    cycle = load_scenario("truck-loading-no-dig").updated(grid=200)
    for eta in (1.0, 0.5, 0.25):
        out = plan(cycle.updated(eta=eta), robot)
        if not out.ok:
            print(f"η₁ = {eta:4.2f}: {out.message}")
            continue
        c = out.cycle
        legs = " + ".join(f"{t:.2f}" for t in c.leg_times_s)
        print(f"η₁ = {eta:4.2f}: cycle {c.cycle_time_s:6.2f} s ({legs} s), {c.tonnes_per_hour:.2f} t/h, "
              f"effort {c.energy_per_tonne:.2f} s/t, pump {c.pump_energy_kj_per_tonne:.0f} kJ/t, "
              f"swing up to {out.verification.ratios['velocity'][0]:.0%} of its speed limit")
    # The return swung back low from over the bed: through the truck's near side.
    low = cycle.waypoints[:5] + ((0.5, 1.4, 0.2, -1.4), (1.45, 0.0, -1.05, -1.6))
    print(plan(cycle.updated(waypoints=low), robot).message)


if __name__ == "__main__":
    main()
