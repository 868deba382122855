"""Thesis §4.2.4: the oblique collision of §4.2.2 with a dashpot, γ = 1 kg/s (thesis units in
the engine).

R = 1 mm, ρ = 2000 kg/m³, k = 1e8 N/m, γ = 1 kg/s, x_1 = y_1 = 0.049288 m,
x_2 = y_2 = 0.050712 m, v_1 = (1, 1) m/s, v_2 = (−1, −1) m/s, Δt = 1e-9 s, t_f = 1e-5 s; the
contact starts between steps, at t₀ = 4.8932 µs, and lasts π/ω = 0.643 µs, e = 0.9261.

The thesis's "biggest relative error" (3.4118e-7 for x_1, y_1 and 3.3161e-7 for x_2, y_2) is,
as in §4.2.3, the first-order error of its MATLAB loop for damped contacts (the scheme of
Appendix A.3 gains ≈ π ω₀Δt/4 in exit speed) plus a one-step offset; rebuilt with this engine in
place of the MSM code it agrees within the engine's own distance from the exact solution.
"""

from __future__ import annotations

import math
from pathlib import Path

import _scene_tools as tools
import numpy as np

import graindem

RADIUS = 1e-3
MATERIAL = graindem.Material("glass (§4.2)", density=2000.0, stiffness=1e8, damping=1.0)
P1, P2, SPEED = 0.049288, 0.050712, 1.0
DT, TOTAL_TIME = 1e-9, 1e-5
THESIS_ERROR = (3.4118e-7, 3.3161e-7)
"""The thesis's biggest relative errors of body 1 (x and y) and body 2."""
DIAGONAL = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    d = np.array([1.0, 1.0, 0.0])
    run = tools.collision_run([P1 * d, P2 * d], [SPEED * d, -SPEED * d], [RADIUS, RADIUS],
                              MATERIAL, DT, TOTAL_TIME)
    checks = dict(run.checks)
    pos = run.rec.position
    # x and y see the same floating-point operations.
    checks["x = y (bitwise)"] = tools.check(float(np.max(np.abs(pos[:, :, 0] - pos[:, :, 1]))),
                                            0.0, 0.0)
    ours = tools.relative_position_error(run.rec, run.exact)
    rebuilt = tools.thesis_comparison(run.rec, DIAGONAL, float(run.sim.mass[0]),
                                      (RADIUS, RADIUS), MATERIAL.stiffness, MATERIAL.damping, DT)
    notes = [f"contact starts at t0 = {run.exact.contact_start:.6e} s = step "
             f"{run.exact.contact_start / DT:.3f}"]
    for b in range(2):
        for c, name in enumerate("xy"):
            notes.append(f"{name}{b + 1}: highest relative error vs the exact solution "
                         f"{ours[b, c]:.4e}; thesis (script vs code) {THESIS_ERROR[b]:.4e}")
        # The MSM code is replaced by this engine: two first-order DEM codes may differ by up to
        # the engine's own distance from the exact solution.
        checks[f"thesis's error rebuilt, body {b + 1}"] = tools.check(
            rebuilt[b], THESIS_ERROR[b], ours[b, 0])
    tools.print_checks("§4.2.4 two particles 2D with damping (γ = 1 kg/s, Δt = 1 ns)", checks,
                       tuple(notes))
    tools.plot_panels(out_dir / "s4_2_4_collision_2d_damped.png",
                      "§4.2.4 oblique collision, γ = 1 kg/s",
                      tools.standard_panels(run.rec, ("1", "2"), (0, 1), run.exact,
                                            time_unit=1e-6, si=True, displacement=True),
                      xlabel="time [µs]")
    return checks


if __name__ == "__main__":
    tools.cli(main)
