"""Small packings for the tests: a random gas compressed quasi-statically in a periodic cube.

Random sequential addition places N spheres (radii uniform in [r_min, W r_min], mean ⟨r⟩) at
ν₀ = 0.3 without overlap; the cube is then shrunk affinely (``deform_box_to``) in small steps,
each followed by a FIRE relaxation, up to ν_max, and expanded back to the requested fractions:
the decompression branch of thesis §5.3.1, done quasi-statically so that a test packing costs
seconds. Frictionless preparation unless a frictional material is given. Beside them,
:func:`sub_jamming_gas`: a packing compressed by dynamics to a fraction below its jamming point.
"""

from __future__ import annotations

import numpy as np

from graindem import LINEAR_GLASS, THESIS_TIME_STEP, Material, Simulation
from graindem.packing import random_sample
from graindem.protocols.base import Phase, run_phase
from graindem.protocols.fire import minimize


def random_gas(n: int, seed: int, *, mean_radius: float = 1e-3, polydispersity: float = 3.0,
               fraction: float = 0.3) -> tuple[np.ndarray, np.ndarray, float]:
    """Radii, centres and cube edge of ``n`` non-overlapping spheres at volume fraction
    ``fraction``."""
    rng = np.random.default_rng(seed)
    r_min = 2 * mean_radius / (polydispersity + 1)
    radius = np.sort(rng.uniform(r_min, polydispersity * r_min, n))[::-1]
    edge = (np.sum(4 / 3 * np.pi * radius**3) / fraction) ** (1 / 3)
    centres = np.zeros((n, 3))
    for k in range(n):
        while True:
            x = rng.uniform(0, edge, 3)
            d = centres[:k] - x
            d -= edge * np.round(d / edge)
            if np.all(np.sum(d * d, axis=1) > (radius[:k] + radius[k]) ** 2):
                centres[k] = x
                break
    return radius, centres, edge


def set_fraction(sim: Simulation, fraction: float) -> None:
    """Scales the box isotropically to volume fraction ``fraction``."""
    scale = (sim.volume_fraction() / fraction) ** (1 / 3)
    sim.deform_box_to(sim.box * scale)


def packing(n: int, seed: int, *, fraction_max: float, material: Material = LINEAR_GLASS,
            law: str = "linear", step: float = 0.01, ftol: float = 1e-4,
            threads: int = 1) -> Simulation:
    """A packing compressed to ``fraction_max`` in steps of ``step`` in ν, each followed by at
    most 2000 FIRE iterations (below jamming the criterion cannot be met: the forces vanish
    with the overlaps), then relaxed to ``ftol``."""
    radius, centres, edge = random_gas(n, seed)
    sim = Simulation(radius=radius, position=centres, materials=[material], law=law,
                     dt=THESIS_TIME_STEP, box=[edge] * 3, threads=threads)
    sim.dt = sim.stability_limit()["suggested_dt"]
    fraction = sim.volume_fraction()
    while fraction < fraction_max:
        fraction = min(fraction + step, fraction_max)
        set_fraction(sim, fraction)
        minimize(sim, ftol=ftol, max_steps=2000)
    minimize(sim, ftol=ftol, max_steps=200_000)
    return sim


def decompress(sim: Simulation, fraction: float, *, step: float = 0.01,
               ftol: float = 1e-4) -> None:
    """Expands the box in steps of ``step`` in ν down to ``fraction``, relaxing after each."""
    current = sim.volume_fraction()
    while current > fraction:
        current = max(current - step, fraction)
        set_fraction(sim, current)
        minimize(sim, ftol=ftol, max_steps=200_000)


def probe(sim: Simulation, strain: np.ndarray, amplitude: float, *, ftol: float,
          rate_steps: int = 0, max_steps: int = 1_000_000) -> np.ndarray:
    """δσ/δ for the compression-positive strain δ·``strain`` by a dynamic probe: the box is
    strained by ±δ, the packing relaxed with FIRE to ``ftol``, and the stress difference taken
    (central, so the quadratic response cancels). ``rate_steps = 0`` jumps the box
    (``deform_box_to``, which loads each spring with the tangential part of its contact's
    affine displacement); otherwise the strain is applied through the velocity gradient over
    that many time steps, whose affine motion loads the springs step by step. The state is
    restored afterwards."""
    state = sim._engine.export_state()
    h0 = sim.box
    stresses = []
    for sign in (1.0, -1.0):
        sim._engine.import_state(state)
        e = -sign * amplitude * np.asarray(strain, dtype=float)
        if rate_steps == 0:
            sim.deform_box_to((np.eye(3) + e) @ h0)
        else:
            sim.velocity_gradient = e / (rate_steps * sim.dt)
            sim.run(rate_steps)
            sim.velocity_gradient = np.zeros((3, 3))
        r = minimize(sim, ftol=ftol, max_steps=max_steps)
        assert r.converged, r
        stresses.append(sim.stress())
    sim._engine.import_state(state)
    return (stresses[0] - stresses[1]) / (2 * amplitude)


ISOTROPIC = np.eye(3) / 3
"""Isotropic compression with tr ε = 1: B = tr δσ / 3 (eq. 5.11)."""
PURE_SHEAR = np.diag([0.5, -0.5, 0.0])
"""Pure shear with ε_xx − ε_yy = 1: G_xy = (δσ_xx − δσ_yy)/2 (eq. 5.12)."""


def sub_jamming_gas() -> Simulation:
    """N = 100 (W = 3, Table 5.1 glass, seed 3) compressed from ν = 0.3 to 0.60 in 2000 steps
    of dynamics at γ_b = 0.1 kg/s: below its jamming point, the spheres still touching and
    moving. Relaxed, it comes to rest with no load-bearing network (C* = 0), its energies
    frozen at round-off."""
    s = random_sample(100, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=3)
    sim = s.simulation(law="linear", dt=1e-8, background_damping=0.1)
    run_phase(sim, Phase("compress", 2000, volume_fraction=0.60))
    return sim
