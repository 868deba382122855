"""Thesis §3.3.2: two particles collide head-on along the diagonal of the xy plane, linear law
without damping, dimensionless.

m = 1, R_1 = R_2 = 10, k = 1, (x_1, y_1) = (0, 0), (x_2, y_2) = (50, 50), v_1 = (2, 2),
v_2 = (−2, −2), Δt = 1e-4, t_f = 15. The gap 50√2 − 20 closes at 4√2: the contact starts at
t₀ = 8.9645, between two steps (the closed form uses the exact t₀), and lasts π/√2.
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools

import graindem

MASS, RADIUS = 1.0, 10.0
MATERIAL = graindem.Material("§3.3.2", density=1.0, stiffness=1.0, damping=0.0)
P2, SPEED = 50.0, 2.0
DT, TOTAL_TIME = 1e-4, 15.0
EVERY = 50
"""Sampling period of the record [steps] (every step around the contact ends)."""


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    run = tools.collision_run([[0, 0, 0], [P2, P2, 0]], [[SPEED, SPEED, 0], [-SPEED, -SPEED, 0]],
                              [RADIUS, RADIUS], MATERIAL, DT, TOTAL_TIME, mass=[MASS, MASS],
                              units=graindem.SI, every=EVERY)
    notes = (f"contact [{run.exact.contact_start:.6f}, {run.exact.contact_end:.6f}]; t0 is step "
             f"{run.exact.contact_start / DT:.3f}",)
    tools.print_checks("§3.3.2 two particles 2D without damping (k = 1, Δt = 1e-4)", run.checks,
                       notes)
    tools.plot_panels(out_dir / "s3_3_2_collision_2d.png", "§3.3.2 oblique collision, undamped",
                      tools.standard_panels(run.rec, ("1", "2"), (0, 1), run.exact))
    return run.checks


if __name__ == "__main__":
    tools.cli(main)
