"""Tangential contact force with history (thesis §3.2.4, eqs. 3.14, 3.15; Luding 2008 §2.2).

f_t = −k_t ξ − γ_t v_t with the spring ξ accumulated over the life of the contact
(ξ ← ξ + v_t Δt each step), capped at |f_t| ≤ μ_s f_n; on sliding ξ is reset so that
|f_t| = μ_d f_n. Each step ξ is first turned into the current tangent plane keeping its length,
so a contact that rotates rigidly carries its spring along.

The probe: two fixed spheres (they keep their velocity and spin whatever the force) pressed
to a constant overlap δ₀, so f_n = k δ₀ exactly (no normal motion, no dashpot), while sphere 0
spins at a constant ω about z. The contact point of sphere 0 then slides past sphere 1 at
v_t = ω r ŷ and nothing else changes: the tangential displacement after time t is v_t t, and
f_t = −k_t v_t t until k_t |v_t| t reaches μ_s f_n.

Material: Table 5.1 glass (k = 1e8 N/m, k_t = 2e7 N/m), r = 1 mm, δ₀ = 1e-5 m (f_n = 1000 N),
ω = 1e4 rad/s (v_t = 10 m/s), Δt = 1e-8 s (Table 5.1): the spring grows by 1e-7 m per step and
reaches the Coulomb limit μ f_n/k_t = 2.5e-5 m after 250 steps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from graindem import LINEAR_GLASS, Simulation

R = 1e-3
DELTA0 = 1e-5
OMEGA = 1e4
DT = 1e-8
F_N = LINEAR_GLASS.stiffness * DELTA0
V_T = OMEGA * R
K_T = LINEAR_GLASS.tangential_stiffness
EPS = np.finfo(float).eps


def pressed_pair(mu_s: float, mu_d: float, gamma_t: float = 0.0, spin=(0.0, 0.0, OMEGA),
                 ) -> Simulation:
    """Two fixed spheres overlapping by δ₀ along x; sphere 0 spins at ``spin``."""
    mat = LINEAR_GLASS.replace(friction=mu_s, friction_dynamic=mu_d, tangential_damping=gamma_t)
    return Simulation(radius=[R, R], position=[[0, 0, 0], [2 * R - DELTA0, 0, 0]],
                      angular_velocity=[spin, (0, 0, 0)], fixed=[True, True],
                      materials=[mat], law="linear", tangential="linear", dt=DT, threads=1)


def tangential(sim: Simulation) -> tuple[np.ndarray, np.ndarray, float]:
    """Tangential force on sphere 0, the spring ξ and the normal force of the one contact."""
    c = sim.contacts()
    assert len(c["i"]) == 1 and c["i"][0] == 0
    n = c["branch"][0] / np.linalg.norm(c["branch"][0])
    f = c["force"][0]
    return f - (f @ n) * n, c["spring"][0], float(c["normal_force"][0])


def test_tangential_force_grows_elastically_then_caps_at_mu_fn():
    mu = 0.5
    sim = pressed_pair(mu, mu)
    cap = mu * F_N
    stuck = sliding = 0
    for step in range(600):
        f_t, xi, f_n = tangential(sim)
        # the normal force is the spring alone: k δ₀ up to the round-off of δ = 2r − |l|
        assert f_n == pytest.approx(F_N, rel=10 * EPS * R / DELTA0)
        displacement = V_T * step * DT
        if K_T * displacement < cap * (1 - 1e-9):
            # stick: ξ is the tangential displacement and f_t = −k_t ξ, along −ŷ
            assert xi == pytest.approx([0, displacement, 0], rel=1e-12, abs=1e-12 * R)
            assert f_t == pytest.approx([0, -K_T * displacement, 0], rel=1e-12, abs=1e-9 * cap)
            stuck += 1
        elif K_T * displacement > cap * (1 + 1e-9):
            # slide: |f_t| = μ f_n, still opposing the slip; the spring holds |ξ| = μ f_n/k_t
            assert f_t == pytest.approx([0, -cap, 0], rel=1e-12, abs=1e-12 * cap)
            assert np.linalg.norm(xi) == pytest.approx(cap / K_T, rel=1e-12)
            sliding += 1
        sim.run(1)
    assert stuck == 250 and sliding > 300


def test_static_above_dynamic_friction_gives_stick_slip_between_the_two_limits():
    # μ_s = 0.5, μ_d = 0.301: at each slip the spring is reset to μ_d f_n/k_t; the force then
    # grows by k_t v_t Δt = 2 N per step and slips again at the first step past μ_s f_n: a
    # sawtooth of period ⌈(μ_s − μ_d) f_n/(k_t v_t Δt)⌉ = ⌈99.5⌉ = 100 steps (μ_d is chosen so
    # that no step lands exactly on the limit) that never exceeds μ_s f_n.
    mu_s, mu_d = 0.5, 0.301
    sim = pressed_pair(mu_s, mu_d)
    m = []
    for _ in range(800):
        sim.run(1)
        m.append(np.linalg.norm(tangential(sim)[0]))
    m = np.array(m)
    assert m.max() <= mu_s * F_N * (1 + 1e-12)
    slips = np.flatnonzero(np.diff(m) < 0) + 1
    assert len(slips) >= 5
    assert m[slips] == pytest.approx(mu_d * F_N, rel=1e-12)
    period = math.ceil((mu_s - mu_d) * F_N / (K_T * V_T * DT))
    assert np.all(np.diff(slips) == period)
    between = m[slips[0]: slips[1]]
    assert np.diff(between) == pytest.approx(K_T * V_T * DT, rel=1e-9)


def test_tangential_dashpot_adds_gamma_t_times_slip_velocity():
    # Stick phase with γ_t = 0.2 kg/s (Table 5.1): f_t = −k_t ξ − γ_t v_t; the dashpot adds a
    # constant 2 N against the slip.
    gamma_t = LINEAR_GLASS.tangential_damping
    sim = pressed_pair(0.5, 0.5, gamma_t=gamma_t)
    for step in range(100):
        f_t, xi, _ = tangential(sim)
        expected = -K_T * V_T * step * DT - gamma_t * V_T
        assert f_t == pytest.approx([0, expected, 0], rel=1e-12, abs=1e-9 * F_N)
        sim.run(1)


def _rotated(points: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    centre = points.mean(axis=0)
    return (points - centre) @ rot.T + centre


@pytest.mark.parametrize("spin, in_plane", [((0.0, 0.0, OMEGA), True),
                                            ((0.0, 0.6 * OMEGA, 0.8 * OMEGA), False)])
def test_spring_keeps_its_length_and_stays_tangent_when_the_pair_rotates(spin, in_plane):
    # Build a spring by spinning sphere 0 for 100 steps (ξ along ŷ, or with a z part too), stop
    # the spin, then turn the pair rigidly about its centre by 1° per step through 90°, with no
    # motion in between (nothing slips). The rotation rule must keep |ξ| and ξ ⟂ n to round-off.
    # A spring in the plane of rotation turns with the pair exactly (ξ ∥ ẑ × n); one with a
    # component along the axis is projected and rescaled, which tilts it by α²/2 per step of
    # angle α at most, a total below Θα/2 for a rotation Θ.
    sim = pressed_pair(10.0, 10.0, spin=spin)
    sim.run(100)
    sim.angular_velocity = np.zeros((2, 3))
    _, xi0, _ = tangential(sim)
    length = np.linalg.norm(xi0)
    assert length == pytest.approx(100 * V_T * DT, rel=1e-12)
    alpha = math.radians(1.0)
    tilt0 = math.atan2(xi0[2], math.hypot(xi0[0], xi0[1]))
    for k in range(1, 91):
        sim.position = _rotated(sim.position, alpha)
        sim.run(1)
        c = sim.contacts()
        xi = c["spring"][0]
        n = c["branch"][0] / np.linalg.norm(c["branch"][0])
        assert np.linalg.norm(xi) == pytest.approx(length, rel=1e-12)
        assert abs(xi @ n) <= 1e-12 * length
        if in_plane:
            t = np.cross([0.0, 0.0, 1.0], n)
            assert xi @ t == pytest.approx(-length, rel=1e-12)
        else:
            tilt = math.atan2(xi[2], math.hypot(xi[0], xi[1]))
            assert abs(tilt - tilt0) <= k * alpha * alpha / 2
    # the pair has turned by 90°: n is now along −ŷ (from sphere 1 to sphere 0)
    assert n == pytest.approx([0, -1, 0], abs=1e-12)


def test_without_friction_the_spring_exerts_no_force_and_stores_no_energy():
    """μ_s = μ_d = 0 with a tangential dashpot: every step slides, the spring is set to
    ξ = −γ_t v_t/k_t (non-zero) and the force to μ_d f_n = 0; the energy holds no ½ k_t |ξ|²
    for it, as no work goes into it."""
    sim = pressed_pair(0.0, 0.0, gamma_t=1.4)
    sim.run(10)
    f_t, xi, _ = tangential(sim)
    assert np.all(f_t == 0.0) and np.linalg.norm(xi) > 0
    assert sim.energies()["elastic_tangential"] == 0.0
    sticky = pressed_pair(0.5, 0.5, gamma_t=1.4)
    sticky.run(10)
    _, xi, _ = tangential(sticky)
    assert sticky.energies()["elastic_tangential"] == pytest.approx(0.5 * K_T * xi @ xi,
                                                                      rel=1e-14)
