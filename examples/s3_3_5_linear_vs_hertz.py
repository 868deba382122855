"""Thesis §3.3.5: two glass beads collide head-on without damping, Hertz law (eq. 3.6) and the
linear law whose stiffness is the Hertz slope at 40 % of the largest Hertz overlap.

ρ = 2540 kg/m³, R = 1 mm, G = 29 GPa, ν = 0.2 (E* = 2G/(3(1 − ν)) = 2.4167e10 Pa, eq. 3.7;
k_H = sqrt(d_eff) E*, d_eff = 2 mm), x_1 = 48.891 mm, x_2 = 50.9 mm, v = ±1 m/s, Δt = 1e-8 s,
t_f = 1.5e-5 s (the prose and Appendix A.3.5; the parameter table repeats the dimensionless
values of §3.3.1). The Hertz collision lasts t_c = 3.2181 (m_ij/k_H)^{2/5} v^{−1/5} (eq. 3.9 with
the exact constant) and reaches δ_max = (5 m_ij v²/(4 k_H))^{2/5}; as in A.3.5 the linear
stiffness is k = (3/2) k_H (0.4 δ_max)^{1/2}, δ_max measured on the Hertz run.
"""

from __future__ import annotations

import math
from pathlib import Path

import _scene_tools as tools
import numpy as np

import graindem
from graindem import analytic

RADIUS = 1e-3
GLASS = graindem.Material("glass (§3.3.5)", density=2540.0, shear_modulus=29e9, poisson=0.2)
X1, X2, SPEED = 0.048891, 0.0509, 1.0
DT, TOTAL_TIME = 1e-8, 1.5e-5
SLOPE_AT = 0.4
"""The linear stiffness is the Hertz slope at this fraction of δ_max."""


def hertz_checks(rec: tools.Record, k_h: float, m_ij: float, v_n: float
                 ) -> tuple[dict[str, tools.Check], float]:
    """Duration (eq. 3.9), largest overlap, restitution and energy of the Hertz run, and the
    measured δ_max. The tolerances are those of velocity Verlet on a harmonic oscillator at the
    stiffest point of the contact, ω_max² = (3/2) k_H δ_max^{1/2}/m_ij (the Hertz force is C¹ at
    δ = 0, so entering and leaving the contact between steps costs less than for the linear law)."""
    delta = tools.overlap(rec, [RADIUS, RADIUS])
    start, end = tools.contact_interval(rec.t, delta)
    tc = analytic.hertz_contact_time(k_h, m_ij, v_n)
    d_max = analytic.hertz_max_overlap(k_h, m_ij, v_n)
    h2 = 1.5 * k_h * math.sqrt(d_max) / m_ij * DT * DT
    measured = float(np.max(delta))
    e = -tools.normal_speed(rec, -1) / tools.normal_speed(rec, 0)
    e_rel = 0.5 * m_ij * v_n**2
    checks = {
        # Verlet's phase error (ωΔt)²/24 per unit time, doubled.
        "Hertz duration vs 3.2181 (m/k_H)^0.4 v^-0.2": tools.check(end - start, tc, tc * h2 / 12),
        # Amplitude error (ωΔt)²/8 plus the sampled peak, below the true one by at most
        # δ̈ Δt²/8 = δ_max (ωΔt)²/12, doubled.
        "Hertz max overlap vs (5 m v^2/(4 k_H))^0.4": tools.check(
            measured, d_max, 2 * d_max * h2 * (1 / 8 + 1 / 12)),
        # The shadow-energy fluctuation (ωΔt)²/4 bounds the exit speed error.
        "Hertz restitution (undamped: 1)": tools.check(e, 1.0, h2 / 4),
        "Hertz max |E - E(0)| / E_rel": tools.check(
            float(np.max(np.abs(rec.total - rec.total[0]))) / e_rel, 0.0, h2 / 4),
    }
    return checks, measured


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    position = [[X1, 0, 0], [X2, 0, 0]]
    velocity = [[SPEED, 0, 0], [-SPEED, 0, 0]]
    sim = graindem.Simulation(radius=[RADIUS, RADIUS], position=position, velocity=velocity,
                              materials=[GLASS], law="hertz", dt=DT, threads=1)
    m_ij = analytic.reduced_mass(*sim.mass)
    k_h = analytic.hertz_stiffness(graindem.effective_modulus(GLASS, GLASS), RADIUS, RADIUS)
    hertz = tools.record(sim, tools.steps_for(TOTAL_TIME, DT))
    checks, d_max = hertz_checks(hertz, k_h, m_ij, 2 * SPEED)

    k_lin = 1.5 * k_h * math.sqrt(SLOPE_AT * d_max)
    k_exact = 1.5 * k_h * math.sqrt(SLOPE_AT * analytic.hertz_max_overlap(k_h, m_ij, 2 * SPEED))
    # k ∝ δ_max^{1/2}: half the relative tolerance of δ_max.
    tol = checks["Hertz max overlap vs (5 m v^2/(4 k_H))^0.4"][2]
    checks["k_linear vs 1.5 k_H sqrt(0.4 delta_max exact)"] = tools.check(
        k_lin, k_exact, 0.5 * k_exact * tol / analytic.hertz_max_overlap(k_h, m_ij, 2 * SPEED))
    linear = tools.collision_run(position, velocity, [RADIUS, RADIUS],
                                 GLASS.replace(name="glass, linear", stiffness=k_lin), DT,
                                 TOTAL_TIME)
    checks.update({f"linear: {k}": c for k, c in linear.checks.items()})

    d_lin = tools.overlap(linear.rec, [RADIUS, RADIUS])
    t_lin = np.diff(tools.contact_interval(linear.rec.t, d_lin))[0]
    t_hz = np.diff(tools.contact_interval(hertz.t, tools.overlap(hertz, [RADIUS, RADIUS])))[0]
    notes = (f"k_H = {k_h:.5e} N/m^1.5, m_ij = {m_ij:.5e} kg, δ_max (Hertz) = {d_max:.5e} m",
             f"k_linear = {k_lin:.5e} N/m (slope at {SLOPE_AT:.0%} of δ_max)",
             f"contact: Hertz {t_hz:.4e} s, linear {t_lin:.4e} s; largest overlap: Hertz "
             f"{d_max:.4e} m, linear {d_lin.max():.4e} m")
    tools.print_checks("§3.3.5 linear vs Hertz, glass beads at ±1 m/s (Δt = 10 ns)", checks,
                       notes)
    _plots(out_dir, hertz, linear)
    return checks


def _plots(out_dir: Path, hertz: tools.Record, linear: tools.CollisionRun) -> None:
    us = 1e-6
    panels = {}
    for (label, key), unit in zip((("position − initial [m]", "position"),
                                   ("velocity [m/s]", "velocity"), ("force [N]", "force")),
                                  (True, False, False), strict=True):
        curves = []
        for rec, law, style in ((hertz, "Hertz", "-"), (linear.rec, "linear", "--")):
            data = getattr(rec, key)[:, :, 0]
            if unit:
                data = data - data[0]
            curves += [tools.Curve(rec.t / us, data[:, b], f"x {b + 1} {law}", style)
                       for b in range(2)]
        panels[label] = curves
    panels["energy [J]"] = [
        tools.Curve(hertz.t / us, hertz.kinetic, "kinetic Hertz"),
        tools.Curve(hertz.t / us, hertz.potential, "potential Hertz"),
        tools.Curve(hertz.t / us, hertz.total, "total Hertz"),
        tools.Curve(linear.rec.t / us, linear.rec.potential, "potential linear", "--"),
        tools.Curve(linear.rec.t / us, linear.rec.total, "total linear", "--")]
    tools.plot_panels(out_dir / "s3_3_5_linear_vs_hertz.png", "§3.3.5 linear vs Hertz",
                      panels, xlabel="time [µs]")
    curves = []
    for rec, law in ((hertz, "Hertz"), (linear.rec, "linear")):
        d = tools.overlap(rec, [RADIUS, RADIUS])
        inside = d > 0
        curves.append(tools.Curve(d[inside], -rec.force[inside, 0, 0], f"{law}, particle 1"))
    tools.plot_panels(out_dir / "s3_3_5_force_vs_overlap.png", "§3.3.5 normal force vs overlap",
                      {"normal force [N]": curves}, xlabel="overlap [m]")


if __name__ == "__main__":
    tools.cli(main)
