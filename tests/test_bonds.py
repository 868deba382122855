"""Bonded springs of thesis chapter 2 against their analytic solutions (dimensionless, ``SI``).

§2.7.2: three masses m = 1 in a line joined by four springs k = 1 of rest length x_e = 2 to two
fixed walls (here fixed particles at x = 0 and x = 8). Along the line the bond force
−k(|l| − l₀) is exactly linear, so the displacements u_j (j = 1..3) are a sum of normal modes
u_j ∝ sin(j κ π/4) cos(ω_κ t) with ω_κ = 2 sqrt(k/m) sin(κπ/8), κ = 1, 2, 3. Velocity Verlet
advances each mode as cos(ω̃ t) with sin(ω̃Δt/2) = ωΔt/2, a frequency high by (ωΔt)²/24, and
conserves a shadow energy, so the energy oscillates by O((ωΔt)²) without drift.

§2.11.1: two masses m = 1, spring k = 30 of rest length x_e = 10 with a dashpot γ = 1, started
at x₂ − x₁ = x_e + 1 with v₂ = 1.5. The centre of mass moves freely (energy ½·2·0.75²); the
stretch u = x₂ − x₁ − x_e with reduced mass μ = ½ obeys μü = −ku − γu̇, an underdamped
oscillator with β = γ/(2μ) = 1 and ω_d = sqrt(k/μ − β²) = sqrt(59):
u(t) = e^{−βt}(u₀ cos ω_d t + (u̇₀ + βu₀)/ω_d sin ω_d t), and E(t) = ½·2·0.75² + ½μu̇² + ½ku²
decreases as dE/dt = −γu̇² ≤ 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from graindem import SI, Bond, Material, Simulation

UNIT = Material("unit mass", density=1.0)


def _modes() -> np.ndarray:
    """Row κ−1: the shape sin(jκπ/4) of mode κ on masses j = 1..3."""
    return np.array([[math.sin(j * k * math.pi / 4) for j in (1, 2, 3)] for k in (1, 2, 3)])


def chain(dt: float, amplitudes, integrator: str = "velocity_verlet") -> Simulation:
    """The chain of §2.7.2 displaced into ``amplitudes`` of the three modes, at rest."""
    x = np.array([0.0, 2.0, 4.0, 6.0, 8.0])
    x[1:4] += np.asarray(amplitudes) @ _modes()
    pos = np.zeros((5, 3))
    pos[:, 0] = x
    return Simulation(radius=[0.1] * 5, position=pos, mass=[1.0] * 5, materials=[UNIT],
                      fixed=[True, False, False, False, True], law=None,
                      bonds=[Bond(i, i + 1, 1.0, 2.0) for i in range(4)], dt=dt, units=SI,
                      integrator=integrator, threads=1)


def _trajectory(sim: Simulation, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Displacements of the three masses and the total energy at every step."""
    u, e = [], []
    for _ in range(steps + 1):
        u.append(sim.position[1:4, 0] - np.array([2.0, 4.0, 6.0]))
        e.append(sim.energies()["total"])
        sim.run(1)
    return np.array(u), np.array(e)


def _frequency(q: np.ndarray, dt: float) -> float:
    """Angular frequency of a cosine from its zero crossings (linearly interpolated)."""
    t = np.arange(len(q)) * dt
    k = np.flatnonzero(np.sign(q[:-1]) * np.sign(q[1:]) < 0)
    crossings = t[k] + dt * q[k] / (q[k] - q[k + 1])
    half_period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    return math.pi / half_period


def test_chain_normal_mode_frequencies_are_2_sqrt_k_over_m_sin_k_pi_over_8():
    # Δt = 0.01 (the thesis's), all three modes excited, 100 time units (≥ 12 periods each).
    # Verlet's frequency error (ωΔt)²/24 is at most 1.4e-5 (fastest mode, ω = 1.85): bound
    # 3e-5 against the analytic frequency. Against Verlet's own dispersion ω̃ the only error is
    # that of the measurement: zero crossings interpolated linearly err by O((ωΔt)² Δt) each,
    # and the two ends of the count enter divided by the ~30 half periods: bound 1e-8.
    dt = 0.01
    u, _ = _trajectory(chain(dt, [0.3, 0.2, 0.1]), 10_000)
    q = u @ _modes().T / 2  # Σ_j sin²(jκπ/4) = 2 for every κ
    for k in (1, 2, 3):
        exact = 2 * math.sin(k * math.pi / 8)
        measured = _frequency(q[:, k - 1], dt)
        assert measured == pytest.approx(exact, rel=3e-5), k
        verlet = 2 / dt * math.asin(exact * dt / 2)
        assert measured == pytest.approx(verlet, rel=1e-8), k


def test_undamped_chain_energy_is_conserved_to_second_order():
    # Energy error bounded (no drift between the first and the second half of a long run) and
    # its amplitude O((ωΔt)²): it falls by 4 when Δt halves, up to O((ωΔt)²) ≈ 3e-4.
    amplitude = []
    for dt in (0.01, 0.005):
        _, e = _trajectory(chain(dt, [0.3, 0.2, 0.1]), int(round(100 / dt)))
        dev = np.abs(e - e[0]) / e[0]
        half = len(dev) // 2
        assert dev[half:].max() <= 1.1 * dev[:half].max()  # bounded, no secular growth
        amplitude.append(dev.max())
    assert amplitude[0] < (1.85 * 0.01) ** 2
    assert amplitude[0] / amplitude[1] == pytest.approx(4.0, rel=0.01)


def damped_pair(dt: float, integrator: str) -> Simulation:
    """The two masses of §2.11.1."""
    return Simulation(radius=[0.1, 0.1], position=[[0, 0, 0], [11.0, 0, 0]],
                      velocity=[[0, 0, 0], [1.5, 0, 0]], mass=[1.0, 1.0], materials=[UNIT],
                      law=None, bonds=[Bond(0, 1, 30.0, 10.0, 1.0)], dt=dt, units=SI,
                      integrator=integrator, threads=1)


def analytic_energy(t: np.ndarray) -> np.ndarray:
    """E(t) of §2.11.1 (module docstring)."""
    mu, k, beta, u0, du0 = 0.5, 30.0, 1.0, 1.0, 1.5
    wd = math.sqrt(k / mu - beta**2)
    b = (du0 + beta * u0) / wd
    c, s = np.cos(wd * t), np.sin(wd * t)
    u = np.exp(-beta * t) * (u0 * c + b * s)
    du = np.exp(-beta * t) * (-beta * (u0 * c + b * s) + wd * (-u0 * s + b * c))
    return 0.5 * 2 * 0.75**2 + 0.5 * mu * du**2 + 0.5 * k * u**2


def _damped_run(dt: float, integrator: str) -> tuple[np.ndarray, np.ndarray]:
    sim = damped_pair(dt, integrator)
    steps = int(round(10.0 / dt))  # t_f = 10 of §2.11.1
    e = []
    for _ in range(steps + 1):
        e.append(sim.energies()["total"])
        sim.run(1)
    return np.arange(steps + 1) * dt, np.array(e)


@pytest.mark.parametrize("integrator, order", [("velocity_verlet", 1),
                                               ("velocity_verlet_predicted", 2)])
def test_damped_pair_energy_decays_monotonically_towards_the_analytic_decay(integrator, order):
    # Monotone: between steps E may rise only by what the undamped scheme's O((ωΔt)²)
    # oscillation of E allows, (ωΔt)²/8 of the oscillator's energy changing at rate ω:
    # (ωΔt)³/4 · E per step, ω = sqrt(k/μ) = 7.75.
    # Analytic decay: the half-step dashpot of velocity Verlet sees v(t − Δt/2), i.e. k and γ
    # raised by βΔt: the decay rate is off by βΔt and E(t) by up to βΔt·2βt e^{−2βt} ≤ βΔt/e of
    # the oscillator energy (first order), plus the (ωΔt)²/8 oscillation of E at the steps; the
    # predicted dashpot removes the first-order term. The observed order per halving is that
    # order within the next term's relative size ωΔt = 0.08 (log2(1.08) = 0.11): band ± 0.15.
    omega = math.sqrt(60.0)
    errors = []
    for dt in (0.01, 0.005, 0.0025):
        t, e = _damped_run(dt, integrator)
        assert np.diff(e).max() <= (omega * dt) ** 3 / 4 * e[0]
        ref = analytic_energy(t)
        oscillator = ref[0] - 0.5 * 2 * 0.75**2
        errors.append(np.abs(e - ref).max() / oscillator)
    assert errors[0] < 1.0 * 0.01 / math.e + (omega * 0.01) ** 2 / 8
    observed = [math.log2(a / b) for a, b in zip(errors, errors[1:], strict=False)]
    assert all(abs(p - order) < 0.15 for p in observed), (errors, observed)
    assert e[-1] < 0.01 * e[0] + 0.5625  # ten time units take the oscillator to < 1 %
