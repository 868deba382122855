"""Thesis §4.2.2: two glass beads collide head-on along the diagonal of the xy plane, linear law
without damping, in SI with the thesis's mm/µg/µs engine units.

R = 1 mm, ρ = 2000 kg/m³, k = 1e8 N/m, x_1 = y_1 = 0.049288 m, x_2 = y_2 = 0.050712 m,
v_1 = (1, 1) m/s, v_2 = (−1, −1) m/s, Δt = 1e-9 s, t_f = 1e-5 s. The gap, 1.38e-5 m, closes at
2√2 m/s: the contact starts at t₀ = 4.8932 µs, between steps 4893 and 4894, and the closed form
uses that exact t₀.

The thesis's "highest relative error" (2.0289e-8 for x_1, y_1 and 1.9721e-8 for x_2, y_2) is
again v Δt/x, a one-step offset between its script and code samples (see §4.2.1); it is rebuilt
here, next to the engine's own error against the exact solution.
"""

from __future__ import annotations

import math
from pathlib import Path

import _scene_tools as tools
import numpy as np

import graindem

RADIUS = 1e-3
MATERIAL = graindem.Material("glass (§4.2)", density=2000.0, stiffness=1e8, damping=0.0)
P1, P2, SPEED = 0.049288, 0.050712, 1.0
DT, TOTAL_TIME = 1e-9, 1e-5
THESIS_ERROR = (2.0289e-8, 1.9721e-8)
"""The thesis's highest relative errors of body 1 (x and y) and body 2."""
THESIS_DIGIT = 1e-12
"""One unit of the last digit the thesis prints (x.xxxx e-8)."""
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
                                      (RADIUS, RADIUS), MATERIAL.stiffness, 0.0, DT)
    notes = [f"contact starts at t0 = {run.exact.contact_start:.6e} s = step "
             f"{run.exact.contact_start / DT:.3f}"]
    for b in range(2):
        for c, name in enumerate("xy"):
            notes.append(f"{name}{b + 1}: highest relative error vs the exact solution "
                         f"{ours[b, c]:.4e}; thesis (script vs code) {THESIS_ERROR[b]:.4e}")
        checks[f"thesis's error rebuilt, body {b + 1}"] = tools.check(
            rebuilt[b], THESIS_ERROR[b], THESIS_DIGIT)
    tools.print_checks("§4.2.2 two particles 2D without damping (k = 1e8 N/m, Δt = 1 ns)",
                       checks, tuple(notes))
    tools.plot_panels(out_dir / "s4_2_2_collision_2d.png", "§4.2.2 oblique collision, undamped",
                      tools.standard_panels(run.rec, ("1", "2"), (0, 1), run.exact,
                                            time_unit=1e-6, si=True, displacement=True),
                      xlabel="time [µs]")
    return checks


if __name__ == "__main__":
    tools.cli(main)
