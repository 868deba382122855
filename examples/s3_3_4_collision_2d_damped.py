"""Thesis §3.3.4: the oblique collision of §3.3.2 with k = 100 and a dashpot γ = 1,
dimensionless.

m = 1, R_1 = R_2 = 10, (x_1, y_1) = (0, 0), (x_2, y_2) = (50, 50), v_1 = (2, 2), v_2 = (−2, −2),
Δt = 1e-4, t_f = 15 (the parameter table; Appendix A.3.4 starts body 2 at (30, 30) with t_f = 6,
Δt = 1e-3). The contact starts between steps at t₀ = 8.9645 and lasts π/sqrt(199) = 0.2227,
e = 0.8004.
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools

import graindem

MASS, RADIUS = 1.0, 10.0
MATERIAL = graindem.Material("§3.3.4", density=1.0, stiffness=100.0, damping=1.0)
P2, SPEED = 50.0, 2.0
DT, TOTAL_TIME = 1e-4, 15.0
EVERY = 50
"""Sampling period of the record [steps] (every step around the contact ends)."""


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    run = tools.collision_run([[0, 0, 0], [P2, P2, 0]], [[SPEED, SPEED, 0], [-SPEED, -SPEED, 0]],
                              [RADIUS, RADIUS], MATERIAL, DT, TOTAL_TIME, mass=[MASS, MASS],
                              units=graindem.SI, every=EVERY)
    notes = (f"contact [{run.exact.contact_start:.6f}, {run.exact.contact_end:.6f}]; t0 is step "
             f"{run.exact.contact_start / DT:.3f}",
             "body 2 at (50, 50), t_f = 15, dt = 1e-4 from the parameter table (A.3.4: (30, 30))")
    tools.print_checks("§3.3.4 two particles 2D with damping (k = 100, γ = 1, Δt = 1e-4)",
                       run.checks, notes)
    tools.plot_panels(out_dir / "s3_3_4_collision_2d_damped.png",
                      "§3.3.4 oblique collision, γ = 1",
                      tools.standard_panels(run.rec, ("1", "2"), (0, 1), run.exact))
    return run.checks


if __name__ == "__main__":
    tools.cli(main)
