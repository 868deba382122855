"""Thesis §3.3.1: two particles collide head-on along x, linear law (eq. 3.3) without damping,
dimensionless.

m = 1, R_1 = R_2 = 10, k = 1, x_1 = 0, x_2 = 55.5, v_1 = 2, v_2 = −2, Δt = 1e-3, t_f = 20 (the
parameter table; the prose and Appendix A.3.1 start x_2 at 50 with t_f = 15, Δt = 0.1). The gap
35.5 closes at 4: contact from t₀ = 8.875 for π/ω = π/√2 = 2.221 (ω = sqrt(k/m_ij), m_ij = ½),
largest overlap v_n/ω = 2.83; the particles then exchange their velocities (e = 1).
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools

import graindem

MASS, RADIUS = 1.0, 10.0
MATERIAL = graindem.Material("§3.3.1", density=1.0, stiffness=1.0, damping=0.0)
X1, X2, SPEED = 0.0, 55.5, 2.0
DT, TOTAL_TIME = 1e-3, 20.0
EVERY = 10
"""Sampling period of the record [steps] (every step around the contact ends)."""


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    run = tools.collision_run([[X1, 0, 0], [X2, 0, 0]], [[SPEED, 0, 0], [-SPEED, 0, 0]],
                              [RADIUS, RADIUS], MATERIAL, DT, TOTAL_TIME, mass=[MASS, MASS],
                              units=graindem.SI, every=EVERY)
    delta = tools.overlap(run.rec, [RADIUS, RADIUS])
    notes = (f"contact [{run.exact.contact_start:.4f}, {run.exact.contact_end:.4f}], largest "
             f"overlap {delta.max():.4f}",
             "x_2 = 55.5, t_f = 20, dt = 1e-3 from the parameter table (prose and A.3.1: "
             "x_2 = 50)")
    tools.print_checks("§3.3.1 two particles 1D without damping (k = 1, Δt = 1e-3)", run.checks,
                       notes)
    tools.plot_panels(out_dir / "s3_3_1_collision_1d.png", "§3.3.1 collision, undamped",
                      tools.standard_panels(run.rec, ("1", "2"), (0,), run.exact))
    return run.checks


if __name__ == "__main__":
    tools.cli(main)
