"""Closed-form motions of the introductory scenes (thesis chapters 2-4), for checking the engine.

Every function works in any consistent unit set (SI for the dimensional scenes, the
dimensionless numbers of chapters 2-3 otherwise) and returns arrays sampled at the times ``t``.

- :func:`damped_oscillator`: ü + 2η u̇ + ω₀² u = 0, the building block of everything below.
- :func:`spring_pair`: two bodies joined by a spring and dashpot (§2.2, §2.4, §2.8; eq. 2.4).
- :func:`spring_chain`: N equal masses between two walls (§2.3, §2.7.2), by normal modes.
- :func:`linear_collision`: a head-on collision under the linear spring-dashpot law (eq. 3.3),
  free flight before and after, the exact contact start found from the initial gap.
- eqs. 3.4, 3.5 (duration, restitution of the linear law) and eq. 3.9 with the energy balance
  (duration, largest overlap of the undamped Hertz law).
- :func:`verlet_position_error`, :func:`verlet_energy_error`, :func:`verlet_collision_error`:
  the leading-order global error of velocity Verlet on an oscillator and on a collision, the
  yardstick of the tolerances of the examples.

Two-body arrays are ``(T, 2, 3)``: time, body, component. "Head-on" means the relative velocity
is parallel to the line of centres, so that the line of centres keeps its direction: the
motion is then one-dimensional along it, oblique or not with respect to the axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HERTZ_DURATION_CONSTANT = (
    0.8 * 1.25**0.4 * math.sqrt(math.pi) * math.gamma(0.4) / math.gamma(0.9)
)
"""C = 2 (5/4)^{2/5} ∫₀¹ dx/sqrt(1 − x^{5/2}) = (4/5)(5/4)^{2/5} √π Γ(2/5)/Γ(9/10) = 3.2181 of the
undamped Hertz duration t_c = C (m_ij/k_H)^{2/5} v^{−1/5} (eq. 3.9 rounds it to 3.21)."""

_PARALLEL_TOLERANCE = 1e-9
"""Largest |transverse relative velocity| / |relative velocity| accepted as head-on."""


def reduced_mass(m1: float, m2: float) -> float:
    """m_ij = m_i m_j/(m_i + m_j) [mass] (§3.2.1)."""
    return m1 * m2 / (m1 + m2)


def damped_oscillator(
    u0: float, v0: float, omega0: float, eta: float, t
) -> tuple[np.ndarray, np.ndarray]:
    """Solution of ü + 2η u̇ + ω₀² u = 0 with u(0) = u0, u̇(0) = v0, and its derivative.

    Under-damped (η < ω₀), ω = sqrt(ω₀² − η²):
    u = e^{−ηt} [u0 cos ωt + (v0 + η u0)/ω sin ωt];
    critically damped: u = e^{−ηt} [u0 + (v0 + η u0) t];
    over-damped, s = sqrt(η² − ω₀²): u = e^{−ηt} [u0 cosh st + (v0 + η u0)/s sinh st].
    ω₀ [1/time] and η [1/time] must be ≥ 0; for a mass m on a spring k with a dashpot γ,
    ω₀ = sqrt(k/m) and η = γ/(2m) (the η₀ of eq. 3.4).
    """
    if not omega0 >= 0 or not math.isfinite(omega0):
        raise ValueError(f"omega0: = {omega0!r} must be finite and >= 0")
    if not eta >= 0 or not math.isfinite(eta):
        raise ValueError(f"eta: = {eta!r} must be finite and >= 0")
    t = np.asarray(t, dtype=float)
    b = v0 + eta * u0
    decay = np.exp(-eta * t)
    if eta < omega0:
        w = math.sqrt(omega0 * omega0 - eta * eta)
        c, s = np.cos(w * t), np.sin(w * t)
        g, dg = u0 * c + b / w * s, -u0 * w * s + b * c
    elif eta == omega0:
        g, dg = u0 + b * t, np.full_like(t, b)
    else:
        r = math.sqrt(eta * eta - omega0 * omega0)
        c, s = np.cosh(r * t), np.sinh(r * t)
        g, dg = u0 * c + b / r * s, u0 * r * s + b * c
    return decay * g, decay * (dg - eta * g)


# ---- linear and Hertz contact laws ------------------------------------------------------------


def linear_contact_frequency(stiffness: float, damping: float, m_ij: float) -> float:
    """ω = sqrt(k/m_ij − η₀²), η₀ = γ/(2 m_ij) [1/time] (eq. 3.4); ValueError when over-damped."""
    eta0 = damping / (2.0 * m_ij)
    w2 = stiffness / m_ij - eta0 * eta0
    if not w2 > 0:
        raise ValueError(
            f"damping: = {damping!r} over-damps the contact (η₀ = {eta0:g} ≥ sqrt(k/m_ij))"
        )
    return math.sqrt(w2)


def linear_contact_time(stiffness: float, damping: float, m_ij: float) -> float:
    """t_c = π/ω [time] (eq. 3.4): the overlap returns to zero half a period after contact."""
    return math.pi / linear_contact_frequency(stiffness, damping, m_ij)


def linear_restitution(stiffness: float, damping: float, m_ij: float) -> float:
    """e = exp(−η₀ t_c) (eq. 3.5), the force being allowed to turn attractive at the end."""
    eta0 = damping / (2.0 * m_ij)
    return math.exp(-eta0 * linear_contact_time(stiffness, damping, m_ij))


def hertz_stiffness(effective_modulus: float, r1: float, r2: float) -> float:
    """k_H = sqrt(d_eff) E*, d_eff = 4 R_i R_j/(R_i + R_j) [force/length^{3/2}] (eq. 3.6)."""
    return math.sqrt(4.0 * r1 * r2 / (r1 + r2)) * effective_modulus


def hertz_contact_time(k_h: float, m_ij: float, v: float) -> float:
    """t_c = C (m_ij/k_H)^{2/5} v^{−1/5} [time] (eq. 3.9), v the normal approach speed."""
    return HERTZ_DURATION_CONSTANT * (m_ij / k_h) ** 0.4 * v ** -0.2


def hertz_max_overlap(k_h: float, m_ij: float, v: float) -> float:
    """δ_max = (5 m_ij v²/(4 k_H))^{2/5} [length], from ½ m_ij v² = (2/5) k_H δ_max^{5/2}
    (eq. 3.10)."""
    return (5.0 * m_ij * v * v / (4.0 * k_h)) ** 0.4


# ---- two bodies -------------------------------------------------------------------------------


@dataclass(frozen=True)
class TwoBodyMotion:
    """Sampled motion of two bodies: ``position``, ``velocity``, ``force`` (on each body) are
    (T, 2, 3); ``kinetic`` and ``potential`` energies (T,)."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    force: np.ndarray
    kinetic: np.ndarray
    potential: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """E_tot = E_k + U (eq. 2.10)."""
        return self.kinetic + self.potential


@dataclass(frozen=True)
class Collision(TwoBodyMotion):
    """A :class:`TwoBodyMotion` with the overlap δ (T,) (eq. 3.2; negative: the gap), the contact
    interval [``contact_start``, ``contact_end``] and the restitution e (eq. 3.5)."""

    overlap: np.ndarray
    contact_start: float
    contact_end: float
    restitution: float
    approach_speed: float


def _two_body_frame(position, velocity, mass):
    x = np.asarray(position, dtype=float)
    v = np.asarray(velocity, dtype=float)
    if x.shape != (2, 3) or not np.all(np.isfinite(x)):
        raise ValueError(f"position: has shape {x.shape}, expected finite (2, 3)")
    if v.shape != (2, 3) or not np.all(np.isfinite(v)):
        raise ValueError(f"velocity: has shape {v.shape}, expected finite (2, 3)")
    m1, m2 = (float(m) for m in mass)
    if not (m1 > 0 and m2 > 0):
        raise ValueError(f"mass: = {mass!r} must be two numbers > 0")
    d = x[0] - x[1]
    s0 = float(np.linalg.norm(d))
    if s0 == 0:
        raise ValueError("position: the two bodies coincide; the line of centres is undefined")
    n = d / s0
    w = v[0] - v[1]
    w_n = float(w @ n)
    if np.linalg.norm(w - w_n * n) > _PARALLEL_TOLERANCE * max(np.linalg.norm(w), 1e-300):
        raise ValueError(
            "velocity: the relative velocity is not along the line of centres (only head-on "
            "motion has this closed form)"
        )
    big_m = m1 + m2
    com = (m1 * x[0] + m2 * x[1]) / big_m
    com_v = (m1 * v[0] + m2 * v[1]) / big_m
    return n, s0, w_n, com, com_v, m1, m2


def _assemble(t, n, s, ds, com, com_v, m1, m2, f_on_1, potential):
    """Positions x_1 = X + (m_2/M) s n, x_2 = X − (m_1/M) s n from the centre of mass X(t) and
    the separation s(t) along the fixed unit vector n (from body 2 to body 1)."""
    big_m = m1 + m2
    centre = com[None, :] + t[:, None] * com_v[None, :]
    rel = s[:, None] * n[None, :]
    rel_v = ds[:, None] * n[None, :]
    position = np.stack([centre + m2 / big_m * rel, centre - m1 / big_m * rel], axis=1)
    velocity = np.stack([com_v + m2 / big_m * rel_v, com_v - m1 / big_m * rel_v], axis=1)
    f1 = f_on_1[:, None] * n[None, :]
    force = np.stack([f1, -f1], axis=1)
    kinetic = 0.5 * m1 * np.sum(velocity[:, 0] ** 2, axis=1) + 0.5 * m2 * np.sum(
        velocity[:, 1] ** 2, axis=1)
    return position, velocity, force, kinetic, potential


def spring_pair(
    position, velocity, mass, stiffness: float, rest_length: float, damping: float, t
) -> TwoBodyMotion:
    """Two bodies joined by a spring k [force/length] of rest length x_e and a dashpot γ
    [mass/time] (eqs. 2.2, 2.4 and §2.8), moving head-on.

    The centre of mass drifts uniformly; the stretch u = |x_1 − x_2| − x_e obeys
    m_ij ü = −k u − γ u̇, i.e. :func:`damped_oscillator` with ω₀ = sqrt(k/m_ij),
    η = γ/(2 m_ij). The force on body 1 is −(k u + γ u̇) n, n = (x_1 − x_2)/|x_1 − x_2|, and the
    spring stores U = ½ k u² (eq. 2.6).
    """
    n, s0, w_n, com, com_v, m1, m2 = _two_body_frame(position, velocity, mass)
    t = np.asarray(t, dtype=float)
    mu = reduced_mass(m1, m2)
    u, du = damped_oscillator(s0 - rest_length, w_n, math.sqrt(stiffness / mu),
                              damping / (2.0 * mu), t)
    s = rest_length + u
    if np.any(s <= 0):
        raise ValueError("rest_length: the bodies would pass through each other")
    f1 = -(stiffness * u + damping * du)
    parts = _assemble(t, n, s, du, com, com_v, m1, m2, f1, 0.5 * stiffness * u * u)
    return TwoBodyMotion(t, *parts)


def linear_collision(
    position, velocity, mass, radius, stiffness: float, damping: float, t
) -> Collision:
    """Head-on collision of two spheres under f_n = k δ + γ δ̇ (eq. 3.3), the force allowed to
    turn attractive at the end (as in the thesis's scripts).

    With the initial gap g = |x_1 − x_2| − (R_1 + R_2) ≥ 0 and the approach speed
    v_n = −(v_1 − v_2)·n > 0, contact starts at t₀ = g/v_n exactly, generally between two time
    steps. During contact δ(τ) = (v_n/ω) e^{−η₀τ} sin ωτ, τ = t − t₀ (a damped oscillator of the
    relative coordinate, eq. 3.4), until δ returns to zero at t₁ = t₀ + π/ω; then the spheres
    separate at e v_n, e = exp(−η₀ π/ω) (eq. 3.5). Bodies that do not approach fly freely.
    The stored energy is ½ k δ² during contact.
    """
    n, s0, w_n, com, com_v, m1, m2 = _two_body_frame(position, velocity, mass)
    r1, r2 = (float(r) for r in radius)
    if not (r1 > 0 and r2 > 0):
        raise ValueError(f"radius: = {radius!r} must be two numbers > 0")
    gap = s0 - (r1 + r2)
    if gap < 0:
        raise ValueError(f"position: the spheres overlap by {-gap:g} at t = 0")
    t = np.asarray(t, dtype=float)
    mu = reduced_mass(m1, m2)
    v_n = -w_n
    if v_n <= 0:
        delta, d_delta = -gap + v_n * t, np.full_like(t, v_n)
        t0 = t1 = math.inf
        e = 1.0
    else:
        t0 = gap / v_n
        tc = linear_contact_time(stiffness, damping, mu)
        t1 = t0 + tc
        e = linear_restitution(stiffness, damping, mu)
        tau = t - t0
        in_contact = (tau > 0) & (tau < tc)
        d_in, dd_in = damped_oscillator(0.0, v_n, math.sqrt(stiffness / mu),
                                        damping / (2.0 * mu), np.where(in_contact, tau, 0.0))
        before = tau <= 0
        delta = np.select([before, in_contact], [v_n * tau, d_in], -e * v_n * (tau - tc))
        d_delta = np.select([before, in_contact], [np.full_like(t, v_n), dd_in],
                            np.full_like(t, -e * v_n))
    contact = delta > 0
    f1 = np.where(contact, stiffness * delta + damping * d_delta, 0.0)
    potential = np.where(contact, 0.5 * stiffness * delta * delta, 0.0)
    parts = _assemble(t, n, (r1 + r2) - delta, -d_delta, com, com_v, m1, m2, f1, potential)
    return Collision(t, *parts, overlap=delta, contact_start=t0, contact_end=t1,
                     restitution=e, approach_speed=max(v_n, 0.0))


# ---- a chain between two walls ----------------------------------------------------------------


def chain_frequencies(n: int, stiffness: float, mass: float) -> np.ndarray:
    """ω_k = 2 sqrt(k/m) sin(kπ/(2(N+1))), k = 1..N [1/time]: the normal modes of N equal masses
    joined by N+1 equal springs between two fixed walls (for N = 3, sin(kπ/8))."""
    k = np.arange(1, n + 1)
    return 2.0 * math.sqrt(stiffness / mass) * np.sin(k * math.pi / (2 * (n + 1)))


def chain_modes(n: int) -> np.ndarray:
    """(N, N) orthonormal mode shapes φ[j, k] = sqrt(2/(N+1)) sin(jkπ/(N+1)) of a fixed-end chain
    (column k−1 is mode k)."""
    j = np.arange(1, n + 1)
    return math.sqrt(2.0 / (n + 1)) * np.sin(np.outer(j, j) * math.pi / (n + 1))


def chain_equilibrium(n: int, walls: tuple[float, float]) -> np.ndarray:
    """x̄_j = w_0 + j (w_1 − w_0)/(N+1): equal springs share the wall distance equally."""
    w0, w1 = (float(w) for w in walls)
    return w0 + np.arange(1, n + 1) * (w1 - w0) / (n + 1)


@dataclass(frozen=True)
class ChainMotion:
    """Sampled 1D motion of a chain: ``position`` and ``velocity`` (T, N) of the mobile masses,
    ``kinetic`` and ``potential`` (T,)."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    kinetic: np.ndarray
    potential: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.kinetic + self.potential


def spring_chain(
    x0, v0, walls: tuple[float, float], stiffness: float, mass: float, rest_length: float, t
) -> ChainMotion:
    """N masses m on a line, joined to each other and to two fixed walls by N+1 springs k of
    rest length x_e (eq. 2.3 with walls, §2.7.2), from positions ``x0`` and velocities ``v0``.

    The equilibrium is evenly spaced between the walls, x̄_j = w_0 + j (w_1 − w_0)/(N+1), whatever
    x_e. The displacement u = x − x̄ is a sum of normal modes φ_k(j) = sqrt(2/(N+1)) sin(jkπ/(N+1))
    with frequencies :func:`chain_frequencies`:
    u(t) = Σ_k φ_k [(φ_k·u0) cos ω_k t + (φ_k·v0)/ω_k sin ω_k t].
    U = ½ k Σ_springs (Δx − x_e)² (eq. 2.6, walls included).
    """
    x0 = np.asarray(x0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    if x0.ndim != 1 or x0.shape != v0.shape:
        raise ValueError(f"x0: shape {x0.shape} and v0: shape {v0.shape} must be equal (N,)")
    n = len(x0)
    w0, w1 = (float(w) for w in walls)
    t = np.asarray(t, dtype=float)
    x_eq = chain_equilibrium(n, walls)
    phi = chain_modes(n)
    omega = chain_frequencies(n, stiffness, mass)
    a, b = phi.T @ (x0 - x_eq), phi.T @ v0
    wt = np.outer(t, omega)
    q = a * np.cos(wt) + b / omega * np.sin(wt)
    dq = -a * omega * np.sin(wt) + b * np.cos(wt)
    position = x_eq + q @ phi.T
    velocity = dq @ phi.T
    full = np.concatenate([np.full((len(t), 1), w0), position, np.full((len(t), 1), w1)], axis=1)
    stretch = np.diff(full, axis=1) - rest_length
    potential = 0.5 * stiffness * np.sum(stretch**2, axis=1)
    kinetic = 0.5 * mass * np.sum(velocity**2, axis=1)
    return ChainMotion(t, position, velocity, kinetic, potential)


# ---- the error of velocity Verlet ---------------------------------------------------------------
#
# Velocity Verlet (kick ½, drift, forces, kick ½) is second order for position-dependent forces.
# A dashpot sees the mid-step velocity v(t − Δt/2), so γ v(t − Δt/2) = γ v − ½γΔt v̇ + O(Δt²): on
# a spring-dashpot of reduced mass m this is k and γ both scaled by (1 + ηΔt), η = γ/(2m), a
# first-order error. The bounds below keep the leading order of each effect.


def verlet_frequency(omega: float, dt: float) -> float:
    """The frequency ω̃ = (2/Δt) arcsin(ωΔt/2) at which velocity Verlet samples a harmonic
    oscillator of frequency ω: ω̃/ω − 1 = (ωΔt)²/24 + O(Δt⁴) (stable for ωΔt < 2)."""
    if not 0 <= omega * dt < 2:
        raise ValueError(f"dt: ω Δt = {omega * dt:g} is outside the stability range [0, 2)")
    return 2.0 / dt * math.asin(0.5 * omega * dt)


def verlet_position_error(
    amplitude: float, omega0: float, dt: float, duration: float, eta: float = 0.0
) -> float:
    """Leading-order bound of the largest global error of velocity Verlet on the oscillator
    ü + 2η u̇ + ω₀² u = 0 of amplitude A over [0, duration]:

    max_t A e^{−ηt} [(ω₀Δt)² (1/8 + ω₀t/24) + ηΔt t (ω₀²/(2ω) + η)],  ω = sqrt(ω₀² − η²).

    Undamped, the discrete solution is exactly u_n = u0 cos ω̃t_n + v0 Δt/sin(ω̃Δt) sin ω̃t_n: the
    amplitude is off by at most (ω₀Δt)²/8 (v0 Δt/sin ω̃Δt = (v0/ω₀)(1 − (ω₀Δt)²/4)^{−1/2}) and the
    phase by ω₀t (ω₀Δt)²/24 (:func:`verlet_frequency`). Damped, the mid-step dashpot shifts ω by
    ηΔt (ω₀² − 2η²)/(2ω) and η by η²Δt (k, γ scaled by 1 + ηΔt).
    """
    if not 0 <= eta < omega0:
        raise ValueError(f"eta: = {eta!r} must lie in [0, omega0 = {omega0!r}) (under-damped)")
    w = math.sqrt(omega0 * omega0 - eta * eta)
    t = np.linspace(0.0, duration, 2001)
    damped = 0.0 if eta == 0 else eta * dt * t * (omega0 * omega0 / (2.0 * w) + eta)
    envelope = amplitude * np.exp(-eta * t) * (
        (omega0 * dt) ** 2 * (0.125 + omega0 * t / 24.0) + damped)
    return float(np.max(envelope))


def verlet_energy_error(omega: float, dt: float) -> float:
    """Bound of the relative fluctuation of E = ½ m v² + ½ k u² under velocity Verlet on a
    harmonic oscillator: c/(1 − c), c = (ωΔt)²/4. The scheme conserves exactly the shadow energy
    Ẽ = ½ m v² + ½ k u² (1 − c), so E − Ẽ = c · ½ k u² lies between 0 (at u = 0) and c/(1 − c) Ẽ
    (at v = 0)."""
    c = 0.25 * (omega * dt) ** 2
    return c / (1.0 - c)


@dataclass(frozen=True)
class CollisionErrorBounds:
    """Leading-order bounds of the errors of velocity Verlet on a linear spring-dashpot
    collision (see :func:`verlet_collision_error`). ``separation_in_contact`` [length] bounds the
    error of |x_1 − x_2| up to the end of the contact, ``exit_speed`` [length/time] that of the
    separation speed after it; ``duration`` [time], ``restitution`` and ``energy`` (relative to
    the initial energy of the relative motion) bound those quantities."""

    duration: float
    restitution: float
    separation_in_contact: float
    exit_speed: float
    energy: float

    def separation(self, time_after_contact) -> np.ndarray:
        """Bound of the error of |x_1 − x_2| a time ``time_after_contact`` (≤ 0: before or
        during contact) after the contact ended."""
        return self.separation_in_contact + self.exit_speed * np.maximum(time_after_contact, 0.0)


def verlet_collision_error(
    approach_speed: float, stiffness: float, damping: float, m_ij: float, dt: float
) -> CollisionErrorBounds:
    """Leading-order error bounds of velocity Verlet (dashpot at the mid-step velocity) on a
    head-on linear collision, from these effects, ω₀ = sqrt(k/m_ij), η₀ = γ/(2 m_ij),
    δ_max = v/ω₀:

    - the harmonic half-period: amplitude (ω₀Δt)²/8 and duration t_c (ω₀Δt)²/24
      (:func:`verlet_position_error`, :func:`verlet_frequency`);
    - the contact starts and ends between steps, where the force has a kink (spring) or a jump
      (dashpot). A step that catches the contact a fraction φ of Δt after it began applies a
      kick ½Δt f instead of the exact ∫f: the relative velocity is off by at most
      v (ω₀Δt)²/8 (the spring: (ω₀Δt)² v φ(1 − φ)/2) plus η₀Δt v (the dashpot: γ v Δt (½ − φ)
      over m_ij), at the start and again, with e v, at the end;
    - the mid-step dashpot: k and γ scaled by 1 + η₀Δt, hence t_c shortened by t_c η₀Δt/2 and
      e lowered by e η₀t_c η₀Δt/2.

    Each bound is twice the sum of the leading-order terms. The energy of the relative motion,
    E_rel = ½ m_ij v², is off by the shadow-energy fluctuation (:func:`verlet_energy_error`) plus
    2Δv/v and 2Δδ/δ_max from the speed and separation errors (m_ij ω₀² δ_max² = m_ij v²).
    """
    w0 = math.sqrt(stiffness / m_ij)
    eta = damping / (2.0 * m_ij)
    tc = linear_contact_time(stiffness, damping, m_ij)
    e = linear_restitution(stiffness, damping, m_ij)
    v = approach_speed
    h2 = (w0 * dt) ** 2
    kink = v * (h2 / 8.0 + eta * dt)
    exit_speed = kink * (1.0 + e) + v * e * eta * tc * eta * dt / 2.0
    in_contact = (v / w0) * h2 * (0.125 + math.pi / 24.0) + kink / w0 + e * v * tc * eta * dt / 2.0
    return CollisionErrorBounds(
        duration=2.0 * tc * (h2 / 24.0 + eta * dt / 2.0),
        restitution=2.0 * exit_speed / v,
        separation_in_contact=2.0 * in_contact,
        exit_speed=2.0 * exit_speed,
        energy=verlet_energy_error(w0, dt) + 4.0 * exit_speed / v + 4.0 * in_contact * w0 / v,
    )
