"""The moduli of a packing prepared in LAMMPS: its data file (or dump) read into graindem,
brought to rest by FIRE, and its bulk and shear moduli taken by linear response.

    python examples/lammps_packing.py                       # LAMMPS prepares the packing here
    python examples/lammps_packing.py packing.data --units cgs
    python examples/lammps_packing.py run.dump             # its last frame

With a data file (``write_data`` of ``atom_style sphere``, frictionless: the springs are not in
a data file) or a text dump (its last frame, masses from the material unless it has them),
every atom type is the linear-law glass of Table 5.1 (k = 1e8 N/m; edit ``MATERIAL`` for
another). Without one, LAMMPS (``lmp``, installed from the Debian package
``lammps``) prepares one itself: ``--cells``³ spheres on a simple cubic lattice at ν = 0.3 in a
periodic cube, each of radius 1 or 1.4 mm at random (``set type/fraction``), displaced at random
by up to 0.05 mm and set moving at ~0.1 m/s, compressed by ``fix deform`` to ``--fraction`` in
20000 steps of 1e-8 s with ``gran/hooke`` contacts of the same k and ``fix viscous``, left
10000 steps to settle, stopped (every velocity set to zero, so that no dashpot acts: LAMMPS
scales its dashpots by each pair's reduced mass, graindem's are per material pair) and written
with ``write_data``.

What it prints: the state as read, with LAMMPS's own pressure and contact count beside
graindem's (they agree to round-off: the same law on the same doubles), then the relaxed
state's pressure, coordination and B, G (isotropic) and G_xy (pure shear, what the dynamic
probe of ``graindem probe`` measures), B and G with their affine estimates, written to
``OUT/moduli.csv``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import polars as pl

import graindem as g
from graindem.io import lammps_deck
from graindem.io.lammps_data import UNITS, read_scene
from graindem.protocols.fire import minimize
from graindem.protocols.linear_response import elastic_tensor

MATERIAL = g.LINEAR_GLASS.replace(tangential_stiffness=0.0, tangential_damping=0.0)
"""Every atom type's material: the linear glass of Table 5.1, frictionless."""
RADII = (1.0e-3, 1.4e-3)
TIME_STEP = 1e-8
COMPRESSION_STEPS = 20000
SETTLE_STEPS = 10000
VISCOUS = 0.05
"""γ_b of ``fix viscous`` [kg/s]: a sphere of 1 mm loses its speed over m/γ_b ≈ 17000 steps."""
GAMMA_N = 2e6
"""``gran/hooke``'s γ_n [1/s], times the pair's reduced mass: ζ ≈ 0.2 of critical for two 1 mm
spheres (2 ζ sqrt(k/m_eff) = 0.4 × 4.9e6)."""


def lammps_prepare(folder: Path, cells: int, fraction: float, seed: int
                   ) -> tuple[Path, lammps_deck.ThermoRow]:
    """Runs LAMMPS's own preparation in ``folder``; returns the data file it wrote and the
    thermo row of the ``run 0`` before it (pressure and contacts of the state written)."""
    n = cells**3
    mean_volume = sum(4.0 / 3.0 * math.pi * r**3 for r in RADII) / len(RADII)
    spacing = (mean_volume / 0.3) ** (1 / 3)  # ν = 0.3 on average over the random types
    end = (n * mean_volume / fraction) ** (1 / 3)
    mass = MATERIAL.density * 4.0 / 3.0 * math.pi * RADII[0] ** 3
    temperature = mass * 0.1**2 / 1.380649e-23  # v_rms ≈ 0.1 m/s for the small spheres
    style = lammps_deck.PairStyle(style="gran/hooke", kn=MATERIAL.stiffness, kt=0.0,
                                  gamma_n=GAMMA_N, gamma_t=0.0, mu=0.0, limit_damping=False)
    lines = [
        "units si", "atom_style sphere", "atom_modify map array", "boundary p p p",
        "newton on", "comm_modify vel yes", f"lattice sc {spacing!r}",
        f"region cube block 0 {cells} 0 {cells} 0 {cells}", "create_box 2 cube",
        "create_atoms 1 box", f"set type 1 type/fraction 2 0.5 {seed}",
        *(f"set type {k + 1} diameter {2 * r!r}" for k, r in enumerate(RADII)),
        f"set group all density {MATERIAL.density!r}",
        f"displace_atoms all random 5e-5 5e-5 5e-5 {seed + 1} units box",
        f"velocity all create {temperature!r} {seed + 2} dist gaussian",
        style.command(), "pair_coeff * *", f"neighbor {0.2 * RADII[0]!r} bin",
        "neigh_modify delay 0 every 1 check yes", f"timestep {TIME_STEP!r}",
        "fix integrate all nve/sphere", f"fix background all viscous {VISCOUS!r}",
        "compute pr all pressure NULL pair", *lammps_deck.THERMO_LINES,
        f"thermo {COMPRESSION_STEPS}",
        f"fix compress all deform 1 x final 0 {end!r} y final 0 {end!r} z final 0 {end!r} "
        "remap x units box",
        f"run {COMPRESSION_STEPS}", "unfix compress", f"run {SETTLE_STEPS}",
        "velocity all set 0 0 0", "run 0", "write_data packing.data",
    ]
    folder.mkdir(parents=True, exist_ok=True)
    deck = lammps_deck.Deck(directory=folder, data=folder / "packing.data",
                            input=folder / "in.prepare", pair_style=style)
    deck.input.write_text("\n".join(lines) + "\n")
    result = lammps_deck.run(deck, timeout=600)
    return deck.data, result.timed.rows[-1]


def measure(path: Path, units: str, lammps: lammps_deck.ThermoRow | None) -> dict[str, float]:
    """Reads the packing, prints it beside LAMMPS's row, relaxes it and returns its moduli."""
    data = read_scene(path, units=units)
    sim = data.simulation([MATERIAL] * data.types, law="linear", dt=TIME_STEP, units=g.SI)
    contacts = len(sim.contacts()["overlap"])
    print(f"read {path}: N = {sim.n}, {data.types} atom types, ν = {sim.volume_fraction():.4f}")
    print(f"  as read: P = {sim.pressure():.10e} Pa, {contacts} contacts (graindem)")
    row = {"particles": sim.n, "read_pressure": sim.pressure(), "read_contacts": contacts}
    if lammps is not None:
        print(f"           P = {lammps.pressure:.10e} Pa, {lammps.contacts} contacts (LAMMPS); "
              f"relative difference {abs(sim.pressure() / lammps.pressure - 1):.1e}")
        row |= {"lammps_pressure": lammps.pressure, "lammps_contacts": lammps.contacts}
    relaxed = minimize(sim, ftol=1e-9, max_steps=200_000)
    c = elastic_tensor(sim)
    z = 2 * len(sim.contacts()["overlap"]) / sim.n
    print(f"  relaxed by FIRE ({relaxed.steps} iterations, converged {relaxed.converged}): "
          f"P = {sim.pressure():.4e} Pa, z = {z:.3f}, ν = {sim.volume_fraction():.4f}")
    print(f"  B = {c.bulk:.4e} Pa (affine {c.bulk_affine:.4e}), G = {c.shear:.4e} Pa "
          f"(affine {c.shear_affine:.4e}), pure shear G_xy = {c.shear_xy:.4e} Pa")
    return row | {"relaxed": relaxed.converged, "fire_iterations": relaxed.steps,
                  "pressure": sim.pressure(), "coordination": z,
                  "volume_fraction": sim.volume_fraction(), "bulk_modulus": c.bulk,
                  "shear_modulus": c.shear, "shear_modulus_xy": c.shear_xy,
                  "bulk_modulus_affine": c.bulk_affine,
                  "shear_modulus_affine": c.shear_affine}


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", nargs="?", type=Path,
                        help="a LAMMPS data file or dump (default: LAMMPS prepares one)")
    parser.add_argument("--units", choices=sorted(UNITS), default="si",
                        help="the LAMMPS units the data file is in")
    parser.add_argument("--cells", type=int, default=8,
                        help="lattice cells per edge of LAMMPS's preparation (cells³ spheres)")
    parser.add_argument("--fraction", type=float, default=0.68)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("out/lammps_packing"))
    args = parser.parse_args(argv)
    lammps = None
    path = args.data
    if path is None:
        if lammps_deck.lammps_executable() is None:
            parser.error("no data file given, and LAMMPS (lmp) is not installed to make one")
        path, lammps = lammps_prepare(args.out, args.cells, args.fraction, args.seed)
    row = measure(path, args.units, lammps)
    args.out.mkdir(parents=True, exist_ok=True)
    pl.DataFrame([row]).write_csv(args.out / "moduli.csv")
    print(f"table: {args.out / 'moduli.csv'}")
    return row


if __name__ == "__main__":
    main(sys.argv[1:])
