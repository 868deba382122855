"""Head-on collisions of two spheres through the SI front, against thesis §3.2.

Linear law (eq. 3.3), attraction allowed: while δ > 0 the overlap is the damped oscillator
δ(t) = (v/ω) e^{−η₀t} sin ωt, ω = sqrt(k/m_ij − η₀²), η₀ = γ/(2 m_ij); the contact lasts
t_c = π/ω (eq. 3.4) and returns e = exp(−η₀ t_c) (eq. 3.5).

Repulsive clamp (``attraction='clamped'``, f_n = max(kδ + γδ̇, 0); Schwager & Pöschel 2007): the
force ends where kδ + γδ̇ = 0. With k = m_ij(ω² + η₀²) and γ = 2 m_ij η₀ that is
(ω² − η₀²) sin ωt + 2η₀ω cos ωt = 0, i.e. tan ωt = −tan 2φ with φ = arctan(η₀/ω):

    t* = (π − 2 arctan(η₀/ω)) / ω,     e_clamped = −δ̇(t*)/v = exp(−η₀ t*),

since −δ̇(t*)/v = e^{−η₀t*}(cos 2φ + tan φ sin 2φ) and the bracket is 1. So e = 0.8 becomes 0.8081
and e = 0.5 becomes 0.5503.

Undamped Hertz law (eq. 3.6): ½ m_ij v² = (2/5) k_H δ_max^{5/2} gives
δ_max = (5 m_ij v²/(4 k_H))^{2/5}; the duration is t_c = C (m_ij/k_H)^{2/5} v^{−1/5} with
C = (4/5)(5/4)^{2/5} sqrt(π) Γ(2/5)/Γ(9/10) = 3.21807 (eq. 3.9 prints 3.21); k_H = E* sqrt(d_eff),
E* from eq. 3.7 (glass of Table 5.2: 2.4167e10 Pa).

Where the contact starts relative to a step matters: the dashpot force jumps from 0 to γv at
first touch, and velocity Verlet integrates a step's force by the trapezoid rule of its end
values, so a jump at a fraction θ into a step is integrated wrongly by (½ − θ)γvΔt — an O(Δt)
error that scales the whole linear collision and shifts e by (1 − 2θ)η₀Δt. Spheres exactly
touching at t = 0 (θ = 0) carry the largest such error; the damped cases here therefore start
with a surface gap vΔt/2 (contact half a step after t = 0, θ = ½) and use Δt = t_c/N so that the
end of the contact, where the dashpot's pull stops abruptly, also falls half-way through a step.
The undamped Hertz force starts continuously (as t^{3/2}); those spheres start exactly touching.

Between steps the overlap is continued by its Taylor polynomial from the last step in contact,
δ(s) = δ_n + δ̇_n s + ½δ̈_n s² + ⅙ j s³ (j from the last two accelerations): O(Δt⁴) in δ, so the
interpolated end of the force carries an error far below the O(Δt²) errors asserted; a straight
line between two steps would be O(Δt²) itself. The largest overlap is the vertex of the quadratic
part at the step nearest the turning point (O(Δt³)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from graindem import GLASS, LINEAR_GLASS, Simulation, effective_modulus

SPEED = 1.0
"""Relative approach speed [m/s]."""


@dataclass(frozen=True)
class Oscillator:
    """The damped oscillator of a linear contact between two Table 5.1 spheres (SI)."""

    m_ij: float
    omega: float
    eta0: float

    @classmethod
    def with_restitution(cls, e: float) -> Oscillator:
        """Solves eq. 3.5 for η₀: η₀/ω = −ln e/π, with k/m_ij = ω² + η₀²."""
        r = 1e-3
        m = LINEAR_GLASS.density * 4.0 / 3.0 * math.pi * r**3
        m_ij = m / 2
        ratio = -math.log(e) / math.pi
        omega = math.sqrt(LINEAR_GLASS.stiffness / m_ij / (1 + ratio**2))
        return cls(m_ij, omega, ratio * omega)

    @property
    def gamma(self) -> float:
        return 2 * self.m_ij * self.eta0

    @property
    def duration(self) -> float:
        """Eq. 3.4 [s]."""
        return math.pi / self.omega

    @property
    def restitution(self) -> float:
        """Eq. 3.5."""
        return math.exp(-self.eta0 * self.duration)

    @property
    def clamped_duration(self) -> float:
        """t* = (π − 2 arctan(η₀/ω))/ω [s] (module docstring)."""
        return (math.pi - 2 * math.atan(self.eta0 / self.omega)) / self.omega

    @property
    def clamped_restitution(self) -> float:
        """exp(−η₀ t*) (module docstring)."""
        return math.exp(-self.eta0 * self.clamped_duration)


@dataclass(frozen=True)
class Collision:
    end: float
    """Instant the contact force ended [s]."""
    max_overlap: float
    """Largest overlap [m]."""
    exit_velocity: np.ndarray
    """Relative velocity v_1 − v_0 after the contact [m/s]."""
    kinetic_after: float
    """Translational kinetic energy after the contact [J]."""


def _normal(sim: Simulation, axis: np.ndarray) -> tuple[float, float, float]:
    x, v, f, m = sim.position, sim.velocity, sim.force, sim.mass
    delta = sim.radius.sum() - float(np.linalg.norm(x[1] - x[0]))
    rate = -float((v[1] - v[0]) @ axis)
    acc = -float((f[1] / m[1] - f[0] / m[0]) @ axis)
    return delta, rate, acc


def _first_zero(f, h: float) -> float:
    """First zero in (0, h] of ``f`` (positive at 0): sampled, then bisected."""
    lo = 0.0
    for k in range(1, 257):
        hi = h * k / 256
        if f(hi) <= 0:
            a, b = lo, hi
            for _ in range(80):
                mid = 0.5 * (a + b)
                a, b = (mid, b) if f(mid) > 0 else (a, mid)
            return 0.5 * (a + b)
        lo = hi
    raise AssertionError("the contact force did not end inside the step it vanished in")


def collide(sim: Simulation, axis, clamp: tuple[float, float] | None = None) -> Collision:
    """Steps a two-sphere scene through its collision (module docstring for the
    interpolation); ``clamp = (k, γ)`` ends the force at kδ + γδ̇ = 0 instead of δ = 0."""
    axis = np.asarray(axis, dtype=float)
    dt = sim.dt
    last = before = None
    max_overlap = 0.0
    for _ in range(100_000):
        now = _normal(sim, axis)
        if np.any(sim.force[0] != 0.0):
            d, dd, ddd = now
            max_overlap = max(max_overlap, d)
            if ddd < 0 and abs(dd / ddd) <= dt / 2:
                max_overlap = max(max_overlap, d + 0.5 * dd * (dd / -ddd))
            before, last = last, now
        elif last is not None:
            d, dd, ddd = last
            jerk = 0.0 if before is None else (ddd - before[2]) / dt

            def delta(s, d=d, dd=dd, ddd=ddd, jerk=jerk):
                return d + s * (dd + s * (0.5 * ddd + s * jerk / 6))

            def rate(s, dd=dd, ddd=ddd, jerk=jerk):
                return dd + s * (ddd + 0.5 * s * jerk)

            if clamp is None:
                s = _first_zero(delta, dt)
            else:
                def unclamped(s, k=clamp[0], g=clamp[1], delta=delta, rate=rate):
                    return k * delta(s) + g * rate(s)

                s = _first_zero(unclamped, dt)
            end = sim.time - dt + s
            break
        sim.run(1)
    else:
        raise AssertionError("the contact never ended")
    while _normal(sim, axis)[0] > 0:
        sim.run(1)
    v = sim.velocity
    kinetic = 0.5 * float(sim.mass @ (v**2).sum(axis=1))
    return Collision(end, max_overlap, v[1] - v[0], kinetic)


def two_spheres(axis, radius: float, material, law: str, dt: float, gap: float = 0.0,
                **kwargs) -> Simulation:
    """Two equal spheres on the line through the origin along ``axis``, approaching at
    ``SPEED``, their surfaces ``gap`` apart."""
    axis = np.asarray(axis, dtype=float)
    half = radius + gap / 2
    return Simulation(radius=[radius, radius], position=[-axis * half, axis * half],
                      velocity=[axis * SPEED / 2, -axis * SPEED / 2], materials=[material],
                      law=law, dt=dt, threads=1, **kwargs)


def linear_errors(e: float, n: int, integrator: str, attraction: str = "allowed",
                  axis=(1.0, 0.0, 0.0)) -> tuple[float, float]:
    """Relative duration and restitution errors of a linear collision at Δt = t_c/n against
    the theory of ``attraction``; the contact starts half a step after t = 0."""
    osc = Oscillator.with_restitution(e)
    dt = osc.duration / n
    mat = LINEAR_GLASS.replace(damping=osc.gamma, tangential_stiffness=0.0,
                               tangential_damping=0.0)
    sim = two_spheres(axis, 1e-3, mat, "linear", dt, gap=SPEED * dt / 2,
                      integrator=integrator, attraction=attraction)
    clamp = (LINEAR_GLASS.stiffness, osc.gamma) if attraction == "clamped" else None
    c = collide(sim, axis, clamp)
    duration, restitution = ((osc.duration, osc.restitution) if clamp is None
                             else (osc.clamped_duration, osc.clamped_restitution))
    exit_speed = float(c.exit_velocity @ np.asarray(axis))
    return (c.end - dt / 2) / duration - 1, exit_speed / SPEED / restitution - 1


@pytest.mark.parametrize("e", [1.0, 0.99, 0.95, 0.9])
def test_linear_contact_lasts_pi_over_omega_and_restitutes_exp_minus_eta0_tc(e):
    # Δt = t_c/50. Predicted-velocity Verlet is second order, errors C (ωΔt)² with
    # (π/50)² = 3.9e-3 and C ≈ 1/24 (Verlet's phase error): inside 1e-3. Plain velocity Verlet
    # feeds the dashpot v(t − Δt/2) = v − ½Δt a, i.e. adds δk/k = δγ/γ = η₀Δt: the contact
    # shortens by ½(1 − (η₀/ω)²)η₀Δt (first order; 1.2e-3 at e = 0.9, 6.8e-4 at 0.95: the
    # 1e-3 is met from e ≈ 0.92 up and the duration is asserted against this prediction), the
    # restitution changes by O((ln e)²/N) only and meets 1e-3.
    n = 50
    dur, rest = linear_errors(e, n, "velocity_verlet_predicted")
    assert abs(dur) < 1e-3 and abs(rest) < 1e-3, (dur, rest)
    dur, rest = linear_errors(e, n, "velocity_verlet")
    assert abs(rest) < 1e-3, rest
    osc = Oscillator.with_restitution(e)
    lag = osc.eta0 * osc.duration / n
    w_dt = math.pi / n
    expected = -0.5 * (1 - (osc.eta0 / osc.omega) ** 2) * lag - w_dt**2 / 24
    # neglected terms: O(η₀Δt·ωΔt) and O((ωΔt)⁴)
    assert abs(dur - expected) < lag * w_dt + w_dt**4, (dur, expected)


def test_clamped_restitution_closed_form_matches_schwager_poschel():
    assert Oscillator.with_restitution(0.8).clamped_restitution == pytest.approx(0.808, abs=5e-4)
    assert Oscillator.with_restitution(0.5).clamped_restitution == pytest.approx(0.550, abs=5e-4)


@pytest.mark.parametrize("e", [0.9, 0.8, 0.5])
def test_clamped_contact_ends_at_zero_force(e):
    # Δt = t_c/100, predicted Verlet: second order, errors C (ωΔt)² with C of order one, plus a
    # phase-dependent term of the same order from the kink of max(·, 0) at t*. The bound
    # (ωΔt)² = 9.9e-4 separates this theory from eq. 3.5 (1 % apart at e = 0.8, 10 % at 0.5).
    n = 100
    dur, rest = linear_errors(e, n, "velocity_verlet_predicted", "clamped")
    bound = (math.pi / n) ** 2
    assert abs(dur) < bound, dur
    assert abs(rest) < bound, rest


@pytest.mark.parametrize("integrator, order", [("velocity_verlet", 1.0),
                                               ("velocity_verlet_predicted", 2.0)])
def test_strongly_damped_contact_converges_at_the_integrators_order(integrator, order):
    # e = 0.5 at Δt = t_c/50, /100, /200. An error C₁Δt + C₂Δt² halves per halving up to a
    # factor 1 + O(C₂Δt/C₁) with C₂Δt/C₁ ~ ωΔt = π/50 = 6 %: observed order 1 ± 0.1 for the
    # half-step dashpot, 2 ± 0.1 for the predicted one (whose O(Δt²) duration terms nearly cancel
    # at e = 0.5, so the order is read off the restitution).
    ns = [50, 100, 200]
    errors = [linear_errors(0.5, n, integrator) for n in ns]
    rest = [r for _, r in errors]
    observed = [math.log2(abs(a / b)) for a, b in zip(rest, rest[1:], strict=False)]
    assert all(abs(p - order) < 0.1 for p in observed), (rest, observed)
    if order == 1.0:
        dur = [d for d, _ in errors]
        observed = [math.log2(abs(a / b)) for a, b in zip(dur, dur[1:], strict=False)]
        assert all(abs(p - 1.0) < 0.1 for p in observed), (dur, observed)


def hertz_constant() -> float:
    """C of the undamped Hertz duration (module docstring)."""
    return 0.8 * 1.25**0.4 * math.sqrt(math.pi) * math.gamma(0.4) / math.gamma(0.9)


def hertz_errors(n: int, axis=(1.0, 0.0, 0.0)) -> tuple[float, float, float]:
    """Relative errors of duration, largest overlap and kinetic energy of an undamped Hertz
    collision of two Table 5.2 glass spheres (r = 2 mm) at Δt = t_c/n."""
    r = 2e-3
    m = GLASS.density * 4 / 3 * math.pi * r**3
    m_ij = m / 2
    k_h = effective_modulus(GLASS, GLASS) * math.sqrt(2 * r)
    t_c = hertz_constant() * (m_ij / k_h) ** 0.4 * SPEED**-0.2
    delta_max = (5 * m_ij * SPEED**2 / (4 * k_h)) ** 0.4
    mat = GLASS.replace(hertz_viscosity=0.0, tangential_stiffness=0.0, tangential_damping=0.0)
    sim = two_spheres(axis, r, mat, "hertz", t_c / n)
    kinetic_before = 2 * 0.5 * m * (SPEED / 2) ** 2
    c = collide(sim, axis)
    return c.end / t_c - 1, c.max_overlap / delta_max - 1, c.kinetic_after / kinetic_before - 1


def test_hertz_constant_is_3_2181():
    assert hertz_constant() == pytest.approx(3.2181, abs=5e-5)


def test_undamped_hertz_collision_matches_duration_overlap_and_energy():
    # Δt = t_c/50, velocity Verlet. Duration and δ_max carry Verlet's O((ωΔt)²) error with a
    # coefficient near 1/24: about 2e-4, inside 1e-3. Kinetic energy: out of contact it equals
    # the scheme's conserved shadow energy, so the error left comes from entering and leaving a
    # force that grows as δ^{3/2}: within 1e-4, and falling at least 4× per halving.
    dur, dmax, energy = hertz_errors(50)
    assert abs(dur) < 1e-3, dur
    assert abs(dmax) < 1e-3, dmax
    assert abs(energy) < 1e-4, energy
    energies = [energy] + [hertz_errors(n)[2] for n in (100, 200)]
    assert all(abs(a / b) >= 4 for a, b in zip(energies, energies[1:], strict=False)), energies


def _history(sim: Simulation, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per step: the engine's overlap and normal force of the pair (0 when apart), and the
    relative velocity v_1 − v_0 at the end."""
    overlap, normal = [], []
    for _ in range(steps):
        sim.run(1)
        c = sim.contacts()
        overlap.append(c["overlap"][0] if len(c["i"]) else 0.0)
        normal.append(c["normal_force"][0] if len(c["i"]) else 0.0)
    v = sim.velocity
    return np.array(overlap), np.array(normal), v[1] - v[0]


_AXES = {
    "x": (1.0, 0.0, 0.0),
    "y": (0.0, 1.0, 0.0),
    "z": (0.0, 0.0, 1.0),
    "xy 45°": (math.sqrt(0.5), math.sqrt(0.5), 0.0),
    "xy 30°": (math.cos(math.pi / 6), math.sin(math.pi / 6), 0.0),
    "xyz": tuple(np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0)),
    "-x-y-z": tuple(-np.ones(3) / math.sqrt(3.0)),
}


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_collision_is_the_same_along_any_line_of_centres(law):
    # Along x, y and z the engine does the same operations on permuted components: identical
    # bits. Along an oblique line the positions are rounded differently from the start
    # (relative ε = 2.2e-16 of r); the overlap δ = 2r − |l| is a difference of O(r) numbers, so
    # its error is a few ε·r, which relative to δ_max (2e-4 r for the linear law here, 2e-3 r
    # for Hertz) is ~ 1e-11 per step; the stable collision propagates it without growth, adding
    # at most one such error per step over the ~100 steps: bound 100 × 10 ε r/δ_max (measured:
    # 7e-12 linear, 6e-13 Hertz). Velocities across the line stay at round-off, 10 ε·v.
    if law == "linear":
        osc = Oscillator.with_restitution(0.9)
        dt = osc.duration / 50
        mat = LINEAR_GLASS.replace(damping=osc.gamma, tangential_stiffness=0.0,
                                   tangential_damping=0.0)
        r = 1e-3
    else:
        r = 2e-3
        mat = GLASS.replace(tangential_stiffness=0.0, tangential_damping=0.0)
        dt = 2.5e-7
    runs = {}
    for name, axis in _AXES.items():
        sim = two_spheres(axis, r, mat, law, dt, integrator="velocity_verlet_predicted")
        overlap, normal, dv = _history(sim, 120)
        axis = np.asarray(axis)
        runs[name] = (overlap, normal, float(dv @ axis), np.linalg.norm(dv - (dv @ axis) * axis))
    ref = runs["x"]
    assert (ref[0] > 0).sum() > 20 and ref[0][-1] == 0.0, "one whole contact is recorded"
    for name in ("y", "z"):
        assert np.array_equal(runs[name][0], ref[0]) and np.array_equal(runs[name][1], ref[1])
        assert runs[name][2] == ref[2]
    d_max = ref[0].max()
    eps = np.finfo(float).eps
    tol = 100 * 10 * eps * r / d_max
    for name, (overlap, normal, along, across) in runs.items():
        assert np.all(np.abs(overlap - ref[0]) <= tol * d_max), name
        assert np.all(np.abs(normal - ref[1]) <= tol * np.abs(ref[1]).max()), name
        assert abs(along - ref[2]) <= tol * abs(ref[2]), name
        assert across <= 10 * eps * SPEED, name
