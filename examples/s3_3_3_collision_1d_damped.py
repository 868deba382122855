"""Thesis §3.3.3: two particles collide head-on along x, linear spring-dashpot (eq. 3.3),
dimensionless.

m = 1, R_1 = R_2 = 10, k = 100, γ = 1, x_1 = 0, x_2 = 30, v_1 = 2, v_2 = −2, Δt = 1e-4, t_f = 5.
m_ij = ½, η₀ = γ/(2 m_ij) = 1, ω = sqrt(k/m_ij − η₀²) = sqrt(199): contact from t₀ = 2.5 for
t_c = π/ω = 0.2227 (eq. 3.4), restitution e = exp(−η₀ t_c) = 0.8004 (eq. 3.5). The force turns
attractive at the end of the contact (the dashpot pulls while δ̇ < 0), as in the thesis.
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools
import numpy as np

import graindem

MASS, RADIUS = 1.0, 10.0
MATERIAL = graindem.Material("§3.3.3", density=1.0, stiffness=100.0, damping=1.0)
X1, X2, SPEED = 0.0, 30.0, 2.0
DT, TOTAL_TIME = 1e-4, 5.0
EVERY = 20
"""Sampling period of the record [steps] (every step around the contact ends)."""


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    run = tools.collision_run([[X1, 0, 0], [X2, 0, 0]], [[SPEED, 0, 0], [-SPEED, 0, 0]],
                              [RADIUS, RADIUS], MATERIAL, DT, TOTAL_TIME, mass=[MASS, MASS],
                              units=graindem.SI, every=EVERY)
    delta = tools.overlap(run.rec, [RADIUS, RADIUS])
    f_min = float(np.min(-run.rec.force[:, 0, 0]))
    notes = (f"contact [{run.exact.contact_start:.4f}, {run.exact.contact_end:.4f}], largest "
             f"overlap {delta.max():.4f}, most attractive normal force {f_min:.4f}",
             f"energy dissipated {run.rec.total[0] - run.rec.total[-1]:.4f} of "
             f"{run.rec.total[0]:.4f} (exact {run.exact.total[0] - run.exact.total[-1]:.4f})")
    tools.print_checks("§3.3.3 two particles 1D with damping (k = 100, γ = 1, Δt = 1e-4)",
                       run.checks, notes)
    panels = tools.standard_panels(run.rec, ("1", "2"), (0,), run.exact)
    tools.plot_panels(out_dir / "s3_3_3_collision_1d_damped.png", "§3.3.3 collision, γ = 1",
                      panels)
    inside = delta > 0
    d = delta[inside]
    tools.plot_panels(out_dir / "s3_3_3_force_vs_overlap.png",
                      "§3.3.3 normal force vs overlap (Fig. 3.19)",
                      {"normal force": [
                          tools.Curve(d, -run.rec.force[inside, 0, 0], "k δ + γ δ̇ (engine)"),
                          tools.Curve(np.sort(d), MATERIAL.stiffness * np.sort(d),
                                      "k δ (no damping)", "k--")]},
                      xlabel="overlap")
    return run.checks


if __name__ == "__main__":
    tools.cli(main)
