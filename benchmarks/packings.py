"""The benchmark scenes of `/work/shared/peers/results.md`, prepared with graindem and cached.

- S-Hertz: N spheres, radii uniform in [0.5, 1.5] mm, ρ = 2540 kg/m³, periodic cube; Hertz glass
  (G = 29 GPa, ν = 0.2), Mindlin springs k_t = 8 G* sqrt(R_eff δ), μ = 0.3, dt = 5e-8 s; the
  start is a static frictionless packing at p ≈ 0.81 MPa.
- S-linear: the same spheres, k_n = 1e8 N/m, frictionless, γ for e = 0.9 of a mean pair,
  dt = 5e-9 s; static at p ≈ 2.06e8 Pa.

Preparation (frictionless, background damping γ_b on every particle): random centres at φ = 0.2
are pushed apart by a soft linear law while the box is compressed to φ = 0.665, then the scene's
own law takes over: a servo sets the isotropic strain rate in
proportion to the pressure error until the pressure is within 1 % of the target, then the packing
relaxes at fixed volume until the kinetic energy is below 1e-8 of the elastic energy; this repeats
until the relaxed pressure is within 10 % of the target. The packings are cached as npz in
``benchmarks/cache/``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import graindem as g

CACHE = Path(__file__).resolve().parent / "cache"

R_MIN, R_MAX = 0.5e-3, 1.5e-3
DENSITY = 2540.0
SKIN = 0.1e-3


def _mean_pair_mass() -> float:
    m = DENSITY * 4.0 / 3.0 * math.pi * (0.5 * (R_MIN + R_MAX)) ** 3
    return 0.5 * m


def linear_damping_for(e: float, k: float, m_ij: float) -> float:
    """γ of the linear law giving restitution e for reduced mass m_ij (thesis eqs. 3.4, 3.5):
    e = exp(−η₀ π/ω), ω² = k/m_ij − η₀², η₀ = γ/(2 m_ij)."""
    a = -math.log(e) / math.pi
    eta0 = a * math.sqrt(k / m_ij) / math.sqrt(1.0 + a * a)
    return 2.0 * m_ij * eta0


G_GLASS, NU_GLASS = 29e9, 0.2
G_STAR = G_GLASS / (2.0 * (2.0 - NU_GLASS))
"""G* = [2(2−ν)/G]⁻¹ for a like pair (Mindlin), 8.06 GPa for this glass."""

HERTZ_GLASS = g.Material(
    name="glass, S-Hertz", density=DENSITY, shear_modulus=G_GLASS, poisson=NU_GLASS,
    hertz_viscosity=g.GLASS.hertz_viscosity, tangential_stiffness=8.0 * G_STAR,
    tangential_damping=g.GLASS.tangential_damping, friction=0.3,
)
LINEAR_GLASS = g.Material(
    name="glass, S-linear", density=DENSITY, stiffness=1e8,
    damping=linear_damping_for(0.9, 1e8, _mean_pair_mass()),
)


@dataclass(frozen=True)
class SceneSpec:
    name: str
    law: str
    material: g.Material
    dt: float
    pressure: float
    tangential: str

    def frictionless(self) -> g.Material:
        return self.material.replace(friction=0.0)


S_HERTZ = SceneSpec("S-Hertz", "hertz", HERTZ_GLASS, 5e-8, 0.81e6, "mindlin")
S_LINEAR = SceneSpec("S-linear", "linear", LINEAR_GLASS, 5e-9, 2.06e8, "none")


@dataclass(frozen=True)
class Packing:
    radius: np.ndarray
    position: np.ndarray
    box: np.ndarray

    @property
    def n(self) -> int:
        return len(self.radius)

    def volume_fraction(self) -> float:
        return float(np.sum(4.0 / 3.0 * np.pi * self.radius**3) / np.linalg.det(self.box))

    def save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, radius=self.radius, position=self.position, box=self.box)

    @staticmethod
    def load(path: Path) -> Packing:
        d = np.load(path)
        return Packing(d["radius"], d["position"], d["box"])

    def tiled(self, k: tuple[int, int, int]) -> Packing:
        """The packing repeated k[a] times along box vector a (still periodic and static)."""
        shifts = [self.box @ np.array([a, b, c], float)
                  for a in range(k[0]) for b in range(k[1]) for c in range(k[2])]
        pos = np.concatenate([self.position + s for s in shifts])
        rad = np.concatenate([self.radius] * len(shifts))
        return Packing(rad, pos, self.box * np.array(k, float)[None, :])


def simulation(p: Packing, spec: SceneSpec, *, threads: int = 0, friction: bool = True,
               **kw) -> g.Simulation:
    """The benchmark scene on packing ``p`` at rest (frictionless on request)."""
    mat = spec.material if friction else spec.frictionless()
    tangential = spec.tangential if friction and mat.friction > 0 else "none"
    return g.Simulation(radius=p.radius, position=p.position, materials=[mat], law=spec.law,
                        tangential=tangential, dt=spec.dt, box=p.box, skin=SKIN,
                        attraction="allowed", threads=threads, **kw)


def _relax(sim: g.Simulation, *, ratio: float = 1e-8, floor: float = 0.0, chunk: int = 1000,
           max_steps: int = 100_000) -> int:
    """Runs until the kinetic energy is below ``ratio`` × max(elastic energy, ``floor``)."""
    done = 0
    while done < max_steps:
        sim.run(chunk)
        done += chunk
        e = sim.energies()
        if e["kinetic_translational"] <= ratio * max(e["elastic_normal"], floor):
            break
    return done


def _set_phi(sim: g.Simulation, phi: float) -> None:
    solid = float(np.sum(4.0 / 3.0 * np.pi * sim.radius**3))
    h = sim.box
    scale = (solid / phi / np.linalg.det(h)) ** (1.0 / 3.0)
    sim.deform_box_to(h * scale)


def _compressed_gas(n: int, seed: int, phi_end: float, log) -> Packing:
    """Random centres at φ = 0.2 with a soft linear law (k = 1e6 N/m) and background damping:
    1000 steps push the overlapping spheres apart, then 30 affine compressions of 100 steps each
    bring the box to ``phi_end``, and 2000 steps relax it."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(R_MIN, R_MAX, n)
    solid = float(np.sum(4.0 / 3.0 * np.pi * r**3))
    edge = (solid / 0.2) ** (1.0 / 3.0)
    soft = g.Material(name="soft", density=DENSITY, stiffness=1e6)
    sim = g.Simulation(radius=r, position=rng.uniform(0.0, edge, (n, 3)), materials=[soft],
                       law="linear", dt=2e-7, box=[edge] * 3, background_damping=2e-2,
                       skin=SKIN, attraction="clamped", max_overlap_fraction=10.0)
    sim.run(1000)
    for k in range(1, 31):
        _set_phi(sim, 0.2 + (phi_end - 0.2) * k / 30)
        sim.run(100)
    sim.run(2000)
    log(f"  compressed gas: φ = {sim.volume_fraction():.4f}, soft-law p = {sim.pressure():.3g} Pa")
    return Packing(sim.radius, sim.position, sim.box)


def _prepare(n: int, spec: SceneSpec, seed: int, start: Packing | None, log) -> Packing:
    """Servo on the pressure, then relaxation at fixed volume (see the module doc)."""
    if start is None:
        start = _compressed_gas(n, seed, 0.665, log)
    mat = spec.frictionless()
    m_mean = float(np.mean(DENSITY * 4.0 / 3.0 * np.pi * start.radius**3))
    t_c = _contact_time(spec)
    sim = g.Simulation(radius=start.radius, position=start.position, materials=[mat],
                       law=spec.law, dt=spec.dt, box=start.box, skin=SKIN,
                       background_damping=m_mean / (4.0 * t_c))
    floor = n * _contact_energy(spec)
    target = spec.pressure
    # Largest volumetric strain rate: 2 % of the volume per 100 contact times.
    rate_max = 0.02 / (100.0 * t_c)
    chunk = max(int(t_c / spec.dt), 50)
    for _ in range(20):
        for k in range(2000):
            p = max(sim.pressure(), 0.0)
            err = max(-1.0, min(1.0, (target - p) / target))
            if k % 100 == 0:
                log(f"    servo: φ = {sim.volume_fraction():.5f}  p = {p:.4g} Pa")
            if abs(err) < 0.01:
                break
            sim.velocity_gradient = -(rate_max * err / 3.0) * np.eye(3)
            sim.run(chunk)
        sim.velocity_gradient = np.zeros((3, 3))
        steps = _relax(sim, floor=floor)
        p = sim.pressure()
        log(f"  {spec.name}: φ = {sim.volume_fraction():.5f}  p = {p:.4g} Pa after {steps} "
            "relaxation steps")
        if abs(p - target) <= 0.1 * target:
            break
    sim.velocity = np.zeros((n, 3))
    return Packing(sim.radius, sim.position, sim.box)


def _contact_energy(spec: SceneSpec) -> float:
    """Elastic energy of a mean contact at the target pressure, with force f = p (2 r̄)²."""
    r = 0.5 * (R_MIN + R_MAX)
    f = spec.pressure * (2.0 * r) ** 2
    if spec.law == "linear":
        return 0.5 * f * f / spec.material.stiffness
    k_h = spec.material.effective_modulus * math.sqrt(2.0 * r)
    delta = (f / k_h) ** (2.0 / 3.0)
    return 0.4 * f * delta


def _contact_time(spec: SceneSpec) -> float:
    m_ij = _mean_pair_mass()
    if spec.law == "linear":
        return math.pi * math.sqrt(m_ij / spec.material.stiffness)
    r = 0.5 * (R_MIN + R_MAX)
    k_h = spec.material.effective_modulus * math.sqrt(2.0 * r)
    return 3.218 * (m_ij / k_h) ** 0.4 * 0.01 ** -0.2


def packing(spec: SceneSpec, n: int = 4096, *, seed: int = 2024, log=print) -> Packing:
    """The static frictionless packing of ``spec`` with ``n`` spheres (cached)."""
    path = CACHE / f"{spec.name}-{n}-{seed}.npz"
    if path.exists():
        return Packing.load(path)
    start = None
    if spec is S_LINEAR:
        start = packing(S_HERTZ, n, seed=seed, log=log)
    log(f"preparing {spec.name} N = {n} (cached in {path})")
    p = _prepare(n, spec, seed, start, log)
    p.save(path)
    return p
