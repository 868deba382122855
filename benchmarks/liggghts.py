"""The peers' scenes in LIGGGHTS, for `peers.py --liggghts`.

LIGGGHTS (the Debian package, 3.8.0) reads the data file that `graindem.io.lammps_deck` writes
(its `granular` atom style has the columns of LAMMPS's `sphere`: id, type, diameter, density,
x, y, z), and prints the thermo table of the LAMMPS deck, so `lammps_deck.run` and `parse_log`
serve both. Only the input script differs, since LIGGGHTS has no classic styles:

- S-Hertz: `pair_style gran model hertz tangential history` with the glass's Young modulus
  E = 2G(1 + ν) = 69.6 GPa, ν = 0.2 and μ = 0.3. LIGGGHTS builds k_n = 4/3 E* sqrt(R* δ) and
  k_t = 8 G* sqrt(R* δ) from them, the same springs as graindem's Hertz–Mindlin law and as the
  LAMMPS deck; its dashpots follow from a restitution coefficient (here 0.9, as in the peers'
  table) instead of graindem's viscosity, which a static configuration does not see.
- S-linear: `model hooke/stiffness tangential no_history` with k_n and the damping per unit
  reduced mass γ_n of the LAMMPS deck (`gran/hooke`), frictionless: the same law.

So the contact pressure and contact count of the state as written agree with graindem's to
round-off (printed by `peers.py`); the runs then differ only by the Hertz dashpots.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable

import report

from graindem.io import lammps_deck

EXECUTABLE = "liggghts"
RESTITUTION = 0.9
"""The S-Hertz restitution coefficient LIGGGHTS derives its dashpots from."""

STYLE = {"S-Hertz": "gran hertz/history", "S-linear": "gran hooke/stiffness"}
"""The pair model of each scene, as the benchmark's tables name it."""

WORKERS = "MPI ranks"
"""What the benchmark's 1 and 2 count."""

NOTE = ("LIGGGHTS 3.8.0 (Debian) on the same data file, with the same springs and its own Hertz "
        f"dashpots (from a restitution of {RESTITUTION}; `benchmarks/liggghts.py`).")
"""What the benchmark's section says of this peer."""


def executable() -> str | None:
    """Path of the LIGGGHTS executable, or None when it is not installed."""
    return shutil.which(EXECUTABLE)


def install() -> None:
    """Installs LIGGGHTS and Open MPI from the Debian packages, or exits saying why."""
    report.install_debian("LIGGGHTS", ["liggghts", "openmpi-bin"], executable)


def _g(x: float) -> str:
    return repr(float(x))


def _model(scene: str, spec, style: lammps_deck.PairStyle) -> list[str]:
    """The material and pair lines of ``scene`` (one atom type)."""
    prop = "fix {} all property/global {} {} {}"
    if scene == "S-Hertz":
        mat = spec.material
        return [
            prop.format("m1", "youngsModulus", "peratomtype", _g(mat.youngs_modulus)),
            prop.format("m2", "poissonsRatio", "peratomtype", _g(mat.poisson)),
            prop.format("m3", "coefficientRestitution", "peratomtypepair 1", _g(RESTITUTION)),
            prop.format("m4", "coefficientFriction", "peratomtypepair 1", _g(mat.friction)),
            "pair_style gran model hertz tangential history",
        ]
    if scene == "S-linear":
        if style.style != "gran/hooke":
            raise ValueError(f"scene: S-linear maps to gran/hooke, not {style.style}")
        return [
            prop.format("m1", "kn", "peratomtypepair 1", _g(style.kn)),
            prop.format("m2", "kt", "peratomtypepair 1", "0"),
            prop.format("m3", "gamman", "peratomtypepair 1", _g(style.gamma_n)),
            prop.format("m4", "gammat", "peratomtypepair 1", "0"),
            prop.format("m5", "coefficientFriction", "peratomtypepair 1", "0"),
            "pair_style gran model hooke/stiffness tangential no_history",
        ]
    raise ValueError(f"scene: {scene!r} is neither S-Hertz nor S-linear")


def input_script(scene: str, spec, deck: lammps_deck.Deck, *, dt: float, skin: float,
                 steps: int) -> str:
    """The LIGGGHTS script of ``scene`` on ``deck``'s data file: the state as written
    (``run 0``), then ``steps`` timed steps, with the thermo columns of the LAMMPS deck."""
    return "\n".join([
        "# graindem scene for LIGGGHTS (SI units), on the data file of the LAMMPS deck",
        "units si",
        "atom_style granular",
        "atom_modify map array",
        "boundary p p p",
        "newton off",
        "communicate single vel yes",
        "hard_particles yes",
        f"read_data {deck.data.name}",
        f"neighbor {_g(skin)} bin",
        "neigh_modify delay 0 every 1 check yes",
        *_model(scene, spec, deck.pair_style),
        "pair_coeff * *",
        f"timestep {_g(dt)}",
        "fix integrate all nve/sphere",
        "compute kinetic all temp",
        "compute pr all pressure kinetic pair",
        *lammps_deck.THERMO_LINES,
        "thermo 1",
        "run 0",
        f"thermo {max(steps, 1)}",
        f"run {steps}",
    ]) + "\n"


def write(scene: str, spec, deck: lammps_deck.Deck, *, dt: float, skin: float,
          steps: int) -> lammps_deck.Deck:
    """Writes ``in.liggghts`` beside ``deck``'s data file; returns the deck that runs it."""
    path = deck.directory / "in.liggghts"
    path.write_text(input_script(scene, spec, deck, dt=dt, skin=skin, steps=steps))
    return lammps_deck.Deck(directory=deck.directory, data=deck.data, input=path,
                            pair_style=deck.pair_style)


def run(deck: lammps_deck.Deck, ranks: int, timeout: float = 3600
        ) -> lammps_deck.LammpsResult:
    """Runs a deck written by :func:`write` with ``ranks`` MPI ranks."""
    return lammps_deck.run(deck, ranks=ranks, lmp=EXECUTABLE, timeout=timeout)


def runner(scene: str, spec, sim, deck: lammps_deck.Deck, steps: int
           ) -> Callable[[int], lammps_deck.LammpsResult]:
    """Writes the script of ``scene`` (the state of ``sim``, written as ``deck``); returns the
    function of the rank count that runs it."""
    script = write(scene, spec, deck, dt=sim.dt, skin=sim.skin, steps=steps)
    return lambda ranks: run(script, ranks)
