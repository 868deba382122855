"""Thesis §4.2.1: two glass beads collide head-on, linear law without damping, in SI with the
thesis's mm/µg/µs engine units; run along x, then only along y and only along z.

R = 1 mm, ρ = 2000 kg/m³, k = 1e8 N/m, x_1 = 0.048891 m, x_2 = 0.0509 m, v = ±1 m/s,
Δt = 1e-9 s, t_f = 1e-5 s (1e4 steps). The contact starts at t₀ = gap/v_n = 4.5 µs and lasts
π/ω = 0.643 µs.

The thesis's "highest relative error" (2.0454e-8 for x_1, 1.9648e-8 for x_2) compares its MATLAB
script with the MSM code. It is exactly v Δt/x: the two series are one step apart (a 1 nm
offset at 1 m/s), largest during the approach, when x_1 is smallest (t = 0) and x_2 is smallest
(contact start). This script rebuilds that number from the Appendix A.4.1 loop and this engine
shifted by one step, and reports the engine's own error against the exact solution, which is
three orders of magnitude smaller.
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools
import numpy as np

import graindem

RADIUS = 1e-3
MATERIAL = graindem.Material("glass (§4.2)", density=2000.0, stiffness=1e8, damping=0.0)
X1, X2, SPEED = 0.048891, 0.0509, 1.0
DT, TOTAL_TIME = 1e-9, 1e-5
THESIS_ERROR = (2.0454e-8, 1.9648e-8)
"""The thesis's highest relative errors of x_1 and x_2 (also for y and z)."""
THESIS_DIGIT = 1e-12
"""One unit of the last digit the thesis prints (x.xxxx e-8)."""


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
        # The engine treats the axes alike: the same floating-point operations on another
        # component give the same bits.
        pos = runs[a].rec.position
        other = np.delete(pos, a, axis=2)
        checks[f"{name} run = x run (bitwise)"] = tools.check(
            float(np.max(np.abs(pos[:, :, a] - base)) + np.max(np.abs(other))), 0.0, 0.0)
    mass = float(runs[0].sim.mass[0])
    for a, name in enumerate("xyz"):
        run = runs[a]
        ours = tools.relative_position_error(run.rec, run.exact)[:, a]
        thesis_style = tools.thesis_comparison(run.rec, np.eye(3)[a], mass, (RADIUS, RADIUS),
                                               MATERIAL.stiffness, 0.0, DT)
        for b in range(2):
            label = f"{name}{b + 1}"
            notes.append(f"{label}: highest relative error vs the exact solution {ours[b]:.4e}; "
                         f"thesis (script vs code) {THESIS_ERROR[b]:.4e}")
            checks[f"thesis's error rebuilt, {label}"] = tools.check(
                thesis_style[b], THESIS_ERROR[b], THESIS_DIGIT)
    ours = np.max(tools.relative_position_error(runs[0].rec, runs[0].exact))
    notes.append(f"the thesis's number is v·Δt/x: its script and code samples are one step "
                 f"apart; the engine is {THESIS_ERROR[0] / ours:.0f} times closer to the exact "
                 "solution")
    tools.print_checks("§4.2.1 two particles 1D without damping (k = 1e8 N/m, Δt = 1 ns)",
                       checks, tuple(notes))
    run = runs[0]
    tools.plot_panels(out_dir / "s4_2_1_collision_1d.png", "§4.2.1 collision along x, undamped",
                      tools.standard_panels(run.rec, ("1", "2"), (0,), run.exact,
                                            time_unit=1e-6, si=True, displacement=True),
                      xlabel="time [µs]")
    return checks


if __name__ == "__main__":
    tools.cli(main)
