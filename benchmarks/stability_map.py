"""Stability map: the largest stable time step of each integrator and contact law, measured by
bisection on Δt and set beside the limit of the integrator's one-step (amplification) matrix.

**Criterion.** A run of Δt is *unstable* when, within :data:`PERIODS` periods 2π/ω of the
scene's reference frequency ω, the kinetic energy at some step exceeds :data:`GROWTH_BOUND` times
the largest kinetic energy of the first period, or when the engine stops it
(:class:`graindem.InstabilityError`). Below the limit the energy of a linear scene is bounded by
its shadow energy (velocity Verlet conserves ½mv² + ½ku²(1 − (ωΔt)²/4) exactly, so the kinetic
energy never exceeds the first period's; symplectic Euler's staggered velocity can exceed it by
up to 1/(1 − (ωΔt)²/4), which puts its undamped limits ~5e-4 low), and dashpots only take
energy out; above it the critical mode grows by |λ|² > 1 per step. :func:`largest_stable_dt`
brackets the transition and bisects until the bracket is narrower than :data:`BRACKET` of Δt;
the table reports its middle.

**Theory: the one-step matrix.** With forces f = −K x − C u (K stiffness, C dashpots, u the
velocity the dashpots see) the engine's schemes (``rust/graindem/src/integrate.rs``) are linear
maps z_{n+1} = G z_n:

- velocity Verlet: the closing and the opening half kicks merge, so with w_n = v(t_n − Δt/2),
  the velocity at which F_n was evaluated: w_{n+1} = w_n + Δt M⁻¹F_n, x_{n+1} = x_n + Δt w_{n+1},
  F_{n+1} = −K x_{n+1} − C w_{n+1}; z = (x, w);
- symplectic Euler (forces → kick → drift) is the same recursion with w_n = v_n: its positions
  are those of velocity Verlet started from v(Δt/2) = v(0), so its limit is the same, damped or
  not, and only its reported velocities (and the start of an orbit) differ;
- velocity Verlet with predicted dashpot velocities: u_{n+1} = w_{n+1} + ½Δt M⁻¹F_n, so F_{n+1}
  depends on F_n too; z = (x, w, F).

The scheme is stable while the spectral radius of G is at most 1 (:func:`one_step_matrix`,
:func:`spectral_radius`). For a damped oscillator the determinant of G is 1 − 2qηΔt < 1, so the
eigenvalues leave the unit disk through λ = −1 (Jury's conditions): substituting
z_n = (−1)ⁿ ẑ gives (Δt² K + 2qΔt C − 4M) ẑ = 0 with q = 1 (velocity Verlet, symplectic Euler)
or 2 (predicted), and Δt* is the smallest Δt at which the largest eigenvalue of
M^{-1/2}(Δt² K + 2qΔt C) M^{-1/2} reaches 4 (:func:`critical_dt`). For one contact (K = k,
C = γ, M = m_ij, η = γ/(2m_ij)) that is ω²Δt² + 4qηΔt = 4, the closed form of
``graindem::guard``; without dashpots Δt* = 2/ω_max, ω_max² the largest eigenvalue of M⁻¹K
(Allen & Tildesley 1987; thesis §3.2.1 asks for Δt ≪ t_c).

**Scenes** (dimensionless two-body scenes in SI units with r = m = 1; the packing in SI):

- *held pair*: a sphere pressed by gravity onto a fixed sphere of the same radius, oscillating
  about its equilibrium overlap δ₀ = 0.01 r with amplitude 10⁻⁵ δ₀, so that the contact never
  opens: the relative coordinate of any two bodies in contact obeys the same equation with
  m → m_ij (here m_ij = m, the partner being fixed). Linear law k = 1: ω = sqrt(k/m_ij) and
  the theory is exact at any amplitude. Hertz law k_H = 1 at small amplitude: the linearised
  stiffness (3/2) k_H δ₀^{1/2} and dashpot γ_H δ₀^{1/2} (eq. 3.12) give an exact small-amplitude
  theory;
- *Hertz, large*: the same sphere placed at rest just touching: it sinks to the largest
  overlap δ_max = (5mg/(2k_H))^{2/3} and back, the stiffness running from 0 to its largest
  value, as in a collision. No closed form: the threshold is reported as ω(δ_max)Δt*, with
  ω(δ_max)² = (3/2) k_H δ_max^{1/2}/m the linearisation at the largest overlap of the motion;
- *packing*: a frictionless linear packing (thesis Table 5.1 stiffness, N spheres, W = 3,
  ν = 0.70, FIRE-relaxed, periodic), perturbed by small random velocities. K is the contact
  Hessian Σ_c [k n⊗n − (f_n/l)(I − n⊗n)] (normal springs and the geometric term of the
  pre-existing forces, the frictionless case of ``graindem::response::hessian``), built here
  from :meth:`Simulation.contacts` and checked against the engine's forces by finite
  differences (``tests/test_stability.py``); C = Σ_c γ n⊗n.

t_c is each scene's contact time: eq. 3.4 with its dashpot (linear), eq. 3.9 for the collision
whose largest overlap is the scene's (Hertz), and the engine's shortest contact time of the
lightest pair (packing), the t_c of the suggested step t_c/50. Damping is given as the
restitution e of that collision: eq. 3.5 inverted (linear) or the Kuwabara–Kono collision
integrated numerically (:func:`hertz_restitution`; its e depends on the impact speed).

Usage::

    python benchmarks/stability_map.py [--n 64] [--seed 3] [--periods 200]

Writes the ``stability`` section of BENCHMARKS.md and ``docs/figures/stability_map.png``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graindem import LINEAR_GLASS, SI, InstabilityError, Material, Simulation
from graindem.analytic import hertz_contact_time, linear_contact_time
from graindem.measure import contact_stiffness

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
from _packings import packing  # noqa: E402
from packings import linear_damping_for  # noqa: E402

INTEGRATORS = ("velocity_verlet", "velocity_verlet_predicted", "symplectic_euler")
RESTITUTIONS = (1.0, 0.9, 0.5)
PERIODS = 200
"""Length of a test run, in periods 2π/ω of the scene's reference frequency."""
GROWTH_BOUND = 100.0
"""A run is unstable when its kinetic energy exceeds this multiple of the first period's."""
BRACKET = 1e-3
"""Bisection stops when the bracket of Δt is narrower than this fraction of Δt."""
OVERLAP = 0.01
"""Equilibrium overlap δ₀ of the held pair, in radii."""
AMPLITUDE = 1e-5
"""Oscillation amplitude of the held pair, in units of δ₀: the contact never opens, and the Hertz
law's departure from its linearisation (relative size ~ amplitude/δ₀) stays negligible while an
unstable mode grows by the factor of the criterion."""
SCAN = 0.01
"""Step (relative) of the upward scan of Δt for scenes without a theory."""
PERTURBATION = 1e-3
"""Random velocities of the packing: over a whole run they move a sphere by at most this
fraction of the median overlap, so that no contact opens or closes before the energy grows."""
FIGURE = HERE.parent / "docs" / "figures" / "stability_map.png"


# ---- theory: the one-step matrix ---------------------------------------------------------------


def dashpot_weight(integrator: str) -> float:
    """q of the limit: 2 when the dashpots see the predicted v(t + Δt), else 1."""
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator: = {integrator!r} is not one of {INTEGRATORS}")
    return 2.0 if integrator == "velocity_verlet_predicted" else 1.0


def one_step_matrix(integrator: str, dt: float, mass, stiffness, damping) -> np.ndarray:
    """G of z_{n+1} = G z_n for f = −K x − C u (module doc): (2n × 2n) on z = (x, w) for velocity
    Verlet and symplectic Euler, (3n × 3n) on z = (x, w, F) for the predicted variant. ``mass``
    (n,), ``stiffness`` K and ``damping`` C (n, n), any consistent units."""
    dashpot_weight(integrator)  # validates the name
    a = np.diag(1.0 / np.asarray(mass, dtype=float))
    k, c = np.asarray(stiffness, dtype=float), np.asarray(damping, dtype=float)
    one, zero = np.eye(len(a)), np.zeros_like(a)
    if integrator != "velocity_verlet_predicted":
        kick = np.hstack([-dt * a @ k, one - dt * a @ c])       # w' = w + Δt M⁻¹(−Kx − Cw)
        drift = np.hstack([one, zero]) + dt * kick               # x' = x + Δt w'
        return np.vstack([drift, kick])
    w = np.hstack([zero, one, dt * a])                           # w' = w + Δt M⁻¹F
    x = np.hstack([one, zero, zero]) + dt * w                    # x' = x + Δt w'
    u = w + np.hstack([zero, zero, 0.5 * dt * a])                # u' = w' + ½Δt M⁻¹F
    return np.vstack([x, w, -k @ x - c @ u])                     # F' = −Kx' − Cu'


def spectral_radius(g: np.ndarray) -> float:
    """Largest |λ| of G over its high-frequency branch, Re λ ≤ 0. The branch near λ = +1 holds the
    zero modes (a packing's translations: a Jordan block at 1 that round-off splits by
    ~1e-8) and the slow modes, which stay inside the disk far below the limit."""
    lam = np.linalg.eigvals(g)
    lam = lam[lam.real <= 0]
    return float(np.max(np.abs(lam))) if len(lam) else 0.0


def critical_dt(integrator: str, mass, stiffness, damping, *, rtol: float = 1e-12) -> float:
    """Largest stable Δt of the scheme on f = −K x − C u: the smallest Δt at which
    M^{-1/2}(Δt² K + 2qΔt C)M^{-1/2} has the eigenvalue 4 (module doc), by bisection."""
    q = dashpot_weight(integrator)
    s = 1.0 / np.sqrt(np.asarray(mass, dtype=float))
    k = s[:, None] * np.asarray(stiffness, dtype=float) * s[None, :]
    c = s[:, None] * np.asarray(damping, dtype=float) * s[None, :]

    def top(dt: float) -> float:
        return float(np.linalg.eigvalsh(dt * dt * k + 2.0 * q * dt * c)[-1])

    hi = 2.0 / math.sqrt(np.linalg.eigvalsh(k)[-1])  # the undamped limit: damping only lowers it
    lo = 0.0
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if top(mid) >= 4.0 else (mid, hi)
    return lo


# ---- contact matrices of a packing ---------------------------------------------------------


def contact_matrices(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """(K, C₁) of a frictionless packing at rest, (3N × 3N) in SI: the Hessian
    Σ_c [k_c n⊗n − (f_n/l)(I − n⊗n)] [N/m], k_c the tangent stiffness of the contact law
    (:func:`graindem.measure.contact_stiffness`), and the dashpot pattern Σ_c n⊗n (a linear
    dashpot γ gives C = γ C₁ [kg/s]), assembled on the blocks (i,i), (j,j) with + and (i,j),
    (j,i) with −."""
    if sim.tangential != "none":
        raise ValueError("sim: contact_matrices needs frictionless contacts (tangential='none')")
    c = sim.contacts()
    k = contact_stiffness(sim)
    length = np.linalg.norm(c["branch"], axis=1)
    n = c["branch"] / length[:, None]
    nn = n[:, :, None] * n[:, None, :]
    hess = k[:, None, None] * nn - (c["normal_force"] / length)[:, None, None] * (np.eye(3) - nn)
    size = 3 * sim.n
    big_k, big_c = np.zeros((size, size)), np.zeros((size, size))
    for a, b, sign in ((c["i"], c["i"], 1.0), (c["j"], c["j"], 1.0),
                       (c["i"], c["j"], -1.0), (c["j"], c["i"], -1.0)):
        for p in range(3):
            for r in range(3):
                np.add.at(big_k, (3 * a + p, 3 * b + r), sign * hess[:, p, r])
                np.add.at(big_c, (3 * a + p, 3 * b + r), sign * nn[:, p, r])
    return big_k, big_c


# ---- the Kuwabara–Kono collision ---------------------------------------------------------------


def hertz_restitution(zeta: float, steps: int = 4000) -> float:
    """e of a Hertz–Kuwabara–Kono collision (eq. 3.12) in the units δ* = (m_ij v²/k_H)^{2/5},
    T = δ*/v: x'' = −x^{3/2} − ζ x^{1/2} x', x(0) = 0, x'(0) = 1, with
    ζ = γ_H δ*^{3/2}/(m_ij v). Classical RK4 with ``steps`` steps per undamped duration
    (3.218 in these units); the end, x = 0, by linear interpolation; e = −x' there."""

    def acc(x: float, v: float) -> float:
        root = math.sqrt(max(x, 0.0))
        return -root * (x + zeta * v)

    h = 3.2181 / steps
    x, v = 0.0, 1.0
    while True:
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
        nx = x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        nv = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if nx <= 0.0 < x:
            return -(v + (nv - v) * x / (x - nx))
        x, v = nx, nv


def hertz_damping_for(e: float, k_h: float, m_ij: float, v: float) -> float:
    """γ_H [force·time/length^{3/2}] of the Kuwabara–Kono dashpot giving restitution ``e`` at
    impact speed ``v`` (bisection on ζ of :func:`hertz_restitution`)."""
    if not 0.0 < e <= 1.0:
        raise ValueError(f"e: = {e!r} must lie in (0, 1]")
    if e == 1.0:
        return 0.0
    lo, hi = 0.0, 0.1
    while hertz_restitution(hi) > e:
        lo, hi = hi, 2.0 * hi
    while hi - lo > 1e-6 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if hertz_restitution(mid) > e else (lo, mid)
    delta = (m_ij * v * v / k_h) ** 0.4
    return 0.5 * (lo + hi) * m_ij * v / delta**1.5


def hertz_impact_speed(k_h: float, m_ij: float, overlap: float) -> float:
    """The speed whose undamped collision reaches ``overlap``: ½ m_ij v² = (2/5) k_H δ^{5/2}."""
    return math.sqrt(0.8 * k_h * overlap**2.5 / m_ij)


# ---- scenes ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scene:
    """A scene whose stability is measured.

    ``build(integrator, dt)`` makes a fresh simulation; ``omega`` is the reference frequency
    [1/time] (run length, first period, and the scale of the guess); ``contact_time`` t_c
    [time]; ``mass``, ``stiffness``, ``damping`` the linear system of the theory (None: no
    theory); ``guard_dt`` the engine's refusal limit when it is meaningful for the scene."""

    name: str
    law: str
    restitution: float
    omega: float
    contact_time: float
    build: Callable[[str, float], Simulation]
    mass: np.ndarray | None = None
    stiffness: np.ndarray | None = None
    damping: np.ndarray | None = None
    guard_dt: float | None = None

    def theory(self, integrator: str) -> float | None:
        if self.stiffness is None:
            return None
        return critical_dt(integrator, self.mass, self.stiffness, self.damping)


def _two_body(law: str, material: Material, gravity: float, overlap: float, speed: float,
              integrator: str, dt: float) -> Simulation:
    """The mobile sphere (particle 1, m = r = 1) above a fixed one (particle 0) at ``overlap``,
    moving with ``speed`` along the line of centres, under ``gravity`` towards the fixed one."""
    return Simulation(
        radius=[1.0, 1.0], position=[[0.0, 0.0, 0.0], [0.0, 0.0, 2.0 - overlap]],
        velocity=[[0.0, 0.0, 0.0], [0.0, 0.0, speed]], mass=[1.0, 1.0], fixed=[True, False],
        materials=[material], law=law, dt=dt, integrator=integrator,
        gravity=(0.0, 0.0, -gravity), units=SI, threads=1, allow_unstable_dt=True)


def linear_pair(restitution: float) -> Scene:
    """Held pair, linear law k = 1, m_ij = 1, dashpot for ``restitution`` (eq. 3.5)."""
    k = m = 1.0
    gamma = 0.0 if restitution == 1.0 else linear_damping_for(restitution, k, m)
    mat = Material("unit linear", density=1.0, stiffness=k, damping=gamma)
    g = OVERLAP * k / m
    w = math.sqrt(k / m)
    a = AMPLITUDE * OVERLAP

    def build(integrator: str, dt: float) -> Simulation:
        return _two_body("linear", mat, g, OVERLAP + 0.6 * a, 0.8 * a * w, integrator, dt)

    return Scene("held pair", "linear", restitution, w, linear_contact_time(k, gamma, m), build,
                 np.array([m]), np.array([[k]]), np.array([[gamma]]))


HERTZ_MODULUS = 1.0 / math.sqrt(2.0)
"""E* giving k_H = E* sqrt(d_eff) = 1 for two unit spheres (d_eff = 2)."""


def _hertz_material(restitution: float, overlap: float) -> tuple[Material, float, float]:
    """(material, γ_H, t_c) of unit spheres with k_H = 1, the dashpot giving ``restitution`` at
    the impact speed whose collision reaches ``overlap``."""
    k_h = m = 1.0
    v = hertz_impact_speed(k_h, m, overlap)
    gamma_h = hertz_damping_for(restitution, k_h, m, v)
    # E* = 2G/(3(1 − ν)) = 4G/3 at ν = 0.5; γ_H = η_H sqrt(d_eff).
    mat = Material("unit Hertz", density=1.0, shear_modulus=0.75 * HERTZ_MODULUS, poisson=0.5,
                   hertz_viscosity=gamma_h / math.sqrt(2.0))
    return mat, gamma_h, hertz_contact_time(k_h, m, v)


def hertz_pair(restitution: float) -> Scene:
    """Held pair, Hertz law k_H = 1, small oscillation about δ₀: linearised theory."""
    mat, gamma_h, t_c = _hertz_material(restitution, OVERLAP)
    g = OVERLAP**1.5
    k_lin, c_lin = 1.5 * math.sqrt(OVERLAP), gamma_h * math.sqrt(OVERLAP)
    w = math.sqrt(k_lin)
    a = AMPLITUDE * OVERLAP

    def build(integrator: str, dt: float) -> Simulation:
        return _two_body("hertz", mat, g, OVERLAP + 0.6 * a, 0.8 * a * w, integrator, dt)

    return Scene("held pair", "hertz", restitution, w, t_c, build,
                 np.array([1.0]), np.array([[k_lin]]), np.array([[c_lin]]))


def hertz_drop(restitution: float) -> Scene:
    """Hertz, large: released at rest just touching; reference ω linearised at δ_max."""
    g = OVERLAP**1.5
    delta_max = (2.5 * g) ** (2.0 / 3.0)
    mat, _, t_c = _hertz_material(restitution, delta_max)
    w = math.sqrt(1.5 * math.sqrt(delta_max))

    def build(integrator: str, dt: float) -> Simulation:
        return _two_body("hertz", mat, g, 0.0, 0.0, integrator, dt)

    return Scene("Hertz, large", "hertz", restitution, w, t_c, build)


def relaxed_packing(n: int, seed: int) -> Simulation:
    """A frictionless linear packing of ``n`` spheres (Table 5.1 stiffness, W = 3) compressed to
    ν = 0.70 and FIRE-relaxed (``tests/_packings.py``)."""
    return packing(n, seed, fraction_max=0.70)


def packing_scene(relaxed: Simulation, restitution: float, seed: int = 0) -> Scene:
    """The relaxed packing with contact dashpots for ``restitution`` at the mean pair (eq. 3.5),
    perturbed by random velocities of zero total momentum (:data:`PERTURBATION`)."""
    k = LINEAR_GLASS.stiffness
    r_mean = float(np.mean(relaxed.radius))
    m_mean = LINEAR_GLASS.density * 4.0 / 3.0 * math.pi * r_mean**3
    gamma = 0.0 if restitution == 1.0 else linear_damping_for(restitution, k, 0.5 * m_mean)
    mat = Material("glass (Table 5.1), frictionless", density=LINEAR_GLASS.density,
                   stiffness=k, damping=gamma)
    mass = relaxed.mass
    big_k, c1 = contact_matrices(relaxed)
    dof_mass = np.repeat(mass, 3)
    omega = math.sqrt(np.linalg.eigvalsh(big_k / np.sqrt(np.outer(dof_mass, dof_mass)))[-1])
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(relaxed.n, 3))
    v -= (mass[:, None] * v).sum(0) / mass.sum()
    reach = PERTURBATION * float(np.median(relaxed.contacts()["overlap"]))
    v *= reach / (np.sqrt(np.mean(np.sum(v * v, axis=1))) * PERIODS * 2.0 * math.pi / omega)
    kw = dict(radius=relaxed.radius, position=relaxed.position, box=relaxed.box,
              materials=[mat], law="linear", threads=1)

    def build(integrator: str, dt: float) -> Simulation:
        return Simulation(velocity=v, dt=dt, integrator=integrator, allow_unstable_dt=True, **kw)

    probe = build("velocity_verlet", 1e-12).stability_limit()
    return Scene(f"packing N={relaxed.n}", "linear", restitution, omega, probe["contact_time"],
                 build, dof_mass, big_k, gamma * c1, probe["dt_max"])


# ---- measurement ---------------------------------------------------------------------------


def grows(scene: Scene, integrator: str, dt: float, *, periods: int = PERIODS,
          bound: float = GROWTH_BOUND) -> bool:
    """Whether a run of ``scene`` at ``dt`` is unstable by the criterion of the module doc."""
    sim = scene.build(integrator, dt)
    per_period = 2.0 * math.pi / (scene.omega * dt)
    steps, first = math.ceil(periods * per_period), math.ceil(per_period)
    mass = sim._engine.mass
    reference = 0.0
    try:
        for s in range(steps):
            sim.run(1)
            v = sim._engine.velocity
            energy = 0.5 * float(mass @ np.einsum("ij,ij->i", v, v))
            if not math.isfinite(energy):
                return True
            if s < first:
                reference = max(reference, energy)
            elif energy > bound * reference:
                return True
    except InstabilityError:
        return True
    return False


def largest_stable_dt(scene: Scene, integrator: str, guess: float, *, periods: int = PERIODS,
                      bracket: float = BRACKET, scan: float | None = None) -> tuple[float, float]:
    """(stable, unstable) Δt less than ``bracket`` apart (relative). The transition is bracketed
    from [0.5, 1.5] × ``guess``, widened by factors 1.5 — or, with ``scan``, found by stepping
    up from 0.5 × ``guess`` by factors 1 + ``scan`` to the first unstable Δt, for scenes whose
    stable and unstable Δt may interleave (a bisection alone could land on a higher
    transition) — and then bisected."""

    def unstable(dt: float) -> bool:
        return grows(scene, integrator, dt, periods=periods)

    lo, hi = 0.5 * guess, 1.5 * guess
    while unstable(lo):
        lo, hi = lo / 1.5, lo
    if scan is not None:
        while not unstable(lo * (1.0 + scan)):
            lo *= 1.0 + scan
        hi = lo * (1.0 + scan)
    while not unstable(hi):
        lo, hi = hi, 1.5 * hi
    while hi - lo > bracket * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return lo, hi


@dataclass(frozen=True)
class Row:
    scene: Scene
    integrator: str
    stable: float
    unstable: float
    theory: float | None

    @property
    def measured(self) -> float:
        return 0.5 * (self.stable + self.unstable)


def measure(scene: Scene, integrator: str, periods: int = PERIODS) -> Row:
    theory = scene.theory(integrator)
    if theory is not None:
        lo, hi = largest_stable_dt(scene, integrator, theory, periods=periods)
    else:
        lo, hi = largest_stable_dt(scene, integrator, 2.0 / scene.omega, periods=periods,
                                   scan=SCAN)
    return Row(scene, integrator, lo, hi, theory)


# ---- report ------------------------------------------------------------------------------------


def _label(scene: Scene) -> str:
    e = "e = 1" if scene.restitution == 1.0 else f"e = {scene.restitution:g}"
    law = {"linear": "linear", "hertz": "Hertz"}[scene.law]
    if scene.name == "Hertz, large":
        return f"Hertz, large, {e}"
    return f"{scene.name}, {law}, {e}"


def table(rows: list[Row]) -> str:
    out = ["| scene | integrator | measured Δt*/t_c | theory Δt*/t_c | measured/theory "
           "| ω Δt* |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        s = r.scene
        th = "—" if r.theory is None else f"{r.theory / s.contact_time:.4f}"
        ratio = "—" if r.theory is None else f"{r.measured / r.theory:.4f}"
        out.append(f"| {_label(s)} | `{r.integrator}` | {r.measured / s.contact_time:.4f} | {th} "
                   f"| {ratio} | {s.omega * r.measured:.4f} |")
    return "\n".join(out)


def figure(rows: list[Row], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(dict.fromkeys(_label(r.scene) for r in rows))
    fig, ax = plt.subplots(figsize=(11, 5.2))
    marks = {"velocity_verlet": ("o", "C0"), "velocity_verlet_predicted": ("s", "C1"),
             "symplectic_euler": ("^", "C2")}
    offset = {name: (k - 1) * 0.22 for k, name in enumerate(INTEGRATORS)}
    shown = set()
    for r in rows:
        x = labels.index(_label(r.scene)) + offset[r.integrator]
        marker, color = marks[r.integrator]
        ax.plot(x, r.measured / r.scene.contact_time, marker, color=color, ms=7,
                label=None if r.integrator in shown else f"measured, {r.integrator}")
        shown.add(r.integrator)
        if r.theory is not None:
            ax.hlines(r.theory / r.scene.contact_time, x - 0.1, x + 0.1, color="k", lw=2,
                      label=None if "theory" in shown else "theory (one-step matrix)")
            shown.add("theory")
        elif r.integrator == "velocity_verlet":
            lin = 2.0 / (r.scene.omega * r.scene.contact_time)
            ax.hlines(lin, x - 0.15, x + 0.6, color="0.4", ls="--",
                      label=None if "lin" in shown else "2/ω(δ_max): linearised, not a limit")
            shown.add("lin")
    ax.set_xticks(range(len(labels)))
    ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("largest stable Δt / t_c")
    ax.set_ylim(bottom=0)
    ax.axhline(1 / 50, color="C3", lw=1, ls=":", label="suggested Δt = t_c/50")
    ax.set_title(f"Largest stable time step (kinetic energy ×{GROWTH_BOUND:g} within "
                 f"{PERIODS} periods)")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def advice(rows: list[Row]) -> str:
    """The paragraph on what to pick, with the numbers of this run."""
    def find(name: str, law: str, e: float, integrator: str) -> Row:
        return next(r for r in rows if r.scene.name.startswith(name) and r.scene.law == law
                    and r.scene.restitution == e and r.integrator == integrator)

    pack = [r for r in rows if r.scene.name.startswith("packing")]
    worst = min(pack, key=lambda r: r.measured / r.scene.contact_time)
    undamped = find("packing", "linear", 1.0, "velocity_verlet")
    hz = find("Hertz, large", "hertz", 1.0, "velocity_verlet")
    vv5 = find("held pair", "linear", 0.5, "velocity_verlet")
    pr5 = find("held pair", "linear", 0.5, "velocity_verlet_predicted")
    return (
        "**What to pick.** Velocity Verlet and symplectic Euler share one position recursion "
        "and so one limit, with or without dashpots; symplectic Euler gains nothing for its "
        "first-order velocities. Predicting the dashpot velocity doubles the dashpots' weight "
        f"in the limit: at e = 0.5 the held pair's limit drops from "
        f"{vv5.measured / vv5.scene.contact_time:.3f} t_c to "
        f"{pr5.measured / pr5.scene.contact_time:.3f} t_c. A packing is stiffer than one pair: "
        f"undamped, its limit 2/ω_max is {undamped.measured / undamped.scene.contact_time:.3f} "
        f"t_c, {undamped.measured / undamped.scene.guard_dt:.3f} of the pair limit the engine "
        "checks when it accepts a Δt, so the refusal at set-up is necessary, not sufficient. "
        f"The Hertz law goes unstable at ω(δ_max)Δt = {hz.scene.omega * hz.measured:.2f}, "
        "below the linearised 2: its stiffness runs from zero to its largest value within every "
        "period, which a linear analysis at one overlap leaves out. "
        f"The smallest limit measured here, {worst.measured / worst.scene.contact_time:.3f} t_c "
        f"({_label(worst.scene)}, `{worst.integrator}`), is still "
        f"{worst.measured / worst.scene.contact_time * 50:.0f} times the suggested "
        "Δt = t_c/50: use velocity Verlet at t_c/50 (accuracy, not stability, sets that "
        "choice; see the speed–accuracy section), the predicted variant where damped "
        "collisions must be second order, and never a Δt above half the limit of the table."
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=64, help="spheres in the packing")
    ap.add_argument("--seed", type=int, default=3, help="seed of the packing")
    ap.add_argument("--periods", type=int, default=PERIODS)
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    import report

    machine = report.machine()
    start = time.perf_counter()
    relaxed = relaxed_packing(args.n, args.seed)
    scenes = [make(e) for make in (linear_pair, hertz_pair, hertz_drop) for e in RESTITUTIONS]
    scenes += [packing_scene(relaxed, e) for e in RESTITUTIONS]
    rows = []
    for scene in scenes:
        for integrator in INTEGRATORS:
            row = measure(scene, integrator, args.periods)
            rows.append(row)
            print(f"{_label(scene):38s} {integrator:26s} {row.measured / scene.contact_time:.4f}"
                  + ("" if row.theory is None else
                     f"  theory {row.theory / scene.contact_time:.4f}"), flush=True)
    wall = time.perf_counter() - start
    figure(rows, FIGURE)
    body = "\n\n".join([
        "## Stability map (`benchmarks/stability_map.py`)",
        f"Machine: {machine}. Wall time {wall:.0f} s. Criterion: a run of Δt is unstable when "
        f"its kinetic energy exceeds {GROWTH_BOUND:g}× the largest of its first period within "
        f"{args.periods} periods 2π/ω, or when the engine stops it; bisection to "
        f"{BRACKET:g} of Δt. Theory: the smallest Δt at which the one-step matrix of the scheme "
        "has the eigenvalue −1, i.e. M^{-1/2}(Δt²K + 2qΔtC)M^{-1/2} reaches 4, q = 1 (velocity "
        "Verlet, symplectic Euler) or 2 (predicted dashpot velocity); undamped, ωΔt = 2. "
        "ω is ω₀ = sqrt(k/m_ij) (linear), the linearised (3/2)k_H δ^{1/2} at δ₀ (held Hertz "
        "pair) or at the largest overlap δ_max (Hertz, large: no theory), ω_max of the "
        "contact Hessian (packing). t_c: eq. 3.4 with the dashpot (linear), eq. 3.9 at the "
        "impact speed reaching the scene's overlap (Hertz), the engine's shortest contact "
        "time (packing). The module docstring derives the matrices. Hertz, large: the "
        f"smallest unstable Δt found stepping up by {SCAN:g} from 0.5 × 2/ω(δ_max), then "
        "bisected; with dashpots, stable and unstable Δt interleave above it (the oscillation "
        "decays towards δ₀ while the criterion runs).",
        table(rows),
        f"![stability map](docs/figures/{FIGURE.name})",
        advice(rows),
    ])
    print(body)
    if not args.no_write:
        report.write_section("stability", body)


if __name__ == "__main__":
    main()
