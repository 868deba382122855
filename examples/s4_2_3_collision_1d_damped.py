"""Thesis §4.2.3: the collision of §4.2.1 with a dashpot, γ = 1 kg/s (thesis units in the engine);
run along x, then only along y and only along z.

R = 1 mm, ρ = 2000 kg/m³, k = 1e8 N/m, γ = 1 kg/s, x_1 = 0.048891 m, x_2 = 0.0509 m, v = ±1 m/s,
Δt = 1e-9 s, t_f = 1e-5 s. η₀ = γ/(2 m_ij) = 1.19e5 1/s, t_c = π/ω = 0.643 µs,
e = exp(−η₀ t_c) = 0.9261 (eqs. 3.4, 3.5).

The thesis's "highest relative error script vs code" (3.7248e-7 for x_1, 3.5778e-7 for x_2) is
the error of its MATLAB loop, not of the code: Appendix A.3 integrates damped contacts with
x_{n+1} = x_n + Δt v_n + ½Δt² a_n, v_{n+1} = v_n + Δt a_n, whose amplification per step has
determinant 1 + (ω₀Δt)²/2, so the spheres leave the contact faster by ≈ π ω₀Δt/4 = 3.8e-3
(relative) and drift 1.8e-8 m apart from the code by t_f. (The loop printed in A.4.3 has no
dashpot term at all; against a damped code it would differ by (1 − e) v (t_f − t₁) ≈ 3.6e-7 m,
a relative error of 7e-6, which is not what the thesis reports.) Rebuilt with this engine in
place of the MSM code and the same one-step offset as §4.2.1, the number agrees with the thesis
to within the engine's own distance from the exact solution.
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools
import numpy as np

import graindem

RADIUS = 1e-3
MATERIAL = graindem.Material("glass (§4.2)", density=2000.0, stiffness=1e8, damping=1.0)
X1, X2, SPEED = 0.048891, 0.0509, 1.0
DT, TOTAL_TIME = 1e-9, 1e-5
THESIS_ERROR = (3.7248e-7, 3.5778e-7)
"""The thesis's highest relative errors script vs code of x_1 and x_2."""


def run_along(axis: int) -> tools.CollisionRun:
    """The scene with the motion along coordinate ``axis``."""
    e = np.eye(3)[axis]
    return tools.collision_run([X1 * e, X2 * e], [SPEED * e, -SPEED * e], [RADIUS, RADIUS],
                               MATERIAL, DT, TOTAL_TIME)


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    runs = [run_along(a) for a in range(3)]
    checks = dict(runs[0].checks)
    notes = []
    base = runs[0].rec.position[:, :, 0]
    for a, name in ((1, "y"), (2, "z")):
        # The same floating-point operations on another component give the same bits.
        pos = runs[a].rec.position
        checks[f"{name} run = x run (bitwise)"] = tools.check(
            float(np.max(np.abs(pos[:, :, a] - base))
                  + np.max(np.abs(np.delete(pos, a, axis=2)))), 0.0, 0.0)
    mass = float(runs[0].sim.mass[0])
    for a, name in enumerate("xyz"):
        run = runs[a]
        ours = tools.relative_position_error(run.rec, run.exact)[:, a]
        rebuilt = tools.thesis_comparison(run.rec, np.eye(3)[a], mass, (RADIUS, RADIUS),
                                          MATERIAL.stiffness, MATERIAL.damping, DT)
        for b in range(2):
            label = f"{name}{b + 1}"
            notes.append(f"{label}: highest relative error vs the exact solution {ours[b]:.4e}; "
                         f"thesis (script vs code) {THESIS_ERROR[b]:.4e}")
            # The MSM code is replaced by this engine: two first-order DEM codes may differ by
            # up to the engine's own distance from the exact solution.
            checks[f"thesis's error rebuilt, {label}"] = tools.check(
                rebuilt[b], THESIS_ERROR[b], ours[b])
    notes.append("the thesis's number is the first-order error of its MATLAB loop for damped "
                 "contacts (plus a one-step offset), not the code's")
    tools.print_checks("§4.2.3 two particles 1D with damping (γ = 1 kg/s, Δt = 1 ns)", checks,
                       tuple(notes))
    run = runs[0]
    tools.plot_panels(out_dir / "s4_2_3_collision_1d_damped.png",
                      "§4.2.3 collision along x, γ = 1 kg/s",
                      tools.standard_panels(run.rec, ("1", "2"), (0,), run.exact,
                                            time_unit=1e-6, si=True, displacement=True),
                      xlabel="time [µs]")
    return checks


if __name__ == "__main__":
    tools.cli(main)
