"""LAMMPS (and LIGGGHTS) data files and dumps of sphere packings, read into a graindem scene.

A packing prepared in LAMMPS (``atom_style sphere``, saved by ``write_data``) is measured in
graindem by reading its data file and giving each atom type a :class:`graindem.Material`:

>>> from graindem.io.lammps_data import read_data              # doctest: +SKIP
>>> data = read_data("packing.data")                            # doctest: +SKIP
>>> sim = data.simulation([graindem.LINEAR_GLASS], law="linear", dt=1e-8)  # doctest: +SKIP

What is read (LAMMPS manual, ``read_data``):

- the header: ``N atoms``, ``M atom types``, ``xlo xhi``, ``ylo yhi``, ``zlo zhi`` and, for a
  triclinic box, ``xy xz yz``. The box matrix h has the columns a = (lx, 0, 0), b = (xy, ly, 0)
  and c = (xz, yz, lz), as :func:`graindem.io.lammps_deck.data_file` writes it; positions are
  taken relative to the origin (xlo, ylo, zlo), since graindem's box spans h·[0, 1)³;
- ``Atoms # sphere`` (LIGGGHTS: ``granular``, or no comment): ``id type diameter density x y
  z`` and optionally the image flags ``ix iy iz``, which are ignored (every boundary is taken
  periodic, and a packing's positions need not be unwrapped);
- ``Velocities`` (optional, else zero): ``id vx vy vz ωx ωy ωz``.

Rows may come in any order of ids (``write_data`` keeps LAMMPS's own); they are sorted by id.
A particle's mass is its density times its volume, (4/3)π r³
(:func:`graindem.portable.sphere_volumes`), so a file written by
:func:`~graindem.io.lammps_deck.data_file` gives back every position, radius, velocity and type
exactly and each mass to within two roundings (m/V·V).

Coefficient sections (``Pair Coeffs`` and the like) are skipped: the contact law comes from the
materials. Not read, and refused with a ``ValueError`` naming the section or keyword: bonds and
other topology, another atom style, and units other than ``si`` and ``cgs`` (the file does not
say which ``units`` command wrote it; :func:`read_data` takes it as an argument). The tangential
springs are not in a data file, so every contact starts with ξ = 0, as in LAMMPS after
``read_data``.

A frame of a text dump (``dump custom``, read by :func:`graindem.io.lammps_dump.read_dump`)
serves as well, through :func:`from_dump` (:func:`read_scene` takes either file): it needs a
periodic box and the columns ``x y z`` (or ``xu yu zu``) and ``radius`` (or ``diameter``);
``id``, ``type``, ``vx vy vz``, ``omegax omegay omegaz`` and ``density`` (or ``mass``) are
read when present.
A dump without densities or masses leaves them to the materials (:attr:`LammpsData.density`
is None).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graindem.io.lammps_dump import DumpFrame, read_dump
from graindem.portable import sphere_volumes

UNITS = {"si": (1.0, 1.0), "cgs": (1e-2, 1e-3)}
"""LAMMPS ``units`` styles read: the SI size of their (length, mass) units [m, kg]; both
have the second as time unit."""

STYLES = ("", "sphere", "granular")
"""The ``Atoms`` section's style comments read: LAMMPS's ``sphere``, LIGGGHTS's ``granular``
(the same columns), or none (LIGGGHTS 3.8's ``write_data`` writes none)."""

_HEADER = {
    "atoms": re.compile(r"^(\S+)\s+atoms$"),
    "atom types": re.compile(r"^(\S+)\s+atom\s+types$"),
    "x": re.compile(r"^(\S+)\s+(\S+)\s+xlo\s+xhi$"),
    "y": re.compile(r"^(\S+)\s+(\S+)\s+ylo\s+yhi$"),
    "z": re.compile(r"^(\S+)\s+(\S+)\s+zlo\s+zhi$"),
    "tilt": re.compile(r"^(\S+)\s+(\S+)\s+(\S+)\s+xy\s+xz\s+yz$"),
}
_TOPOLOGY = re.compile(r"^(\S+)\s+(bonds|angles|dihedrals|impropers|ellipsoids|lines|"
                       r"triangles|bodies)$")
_SKIPPED = re.compile(r"^(Masses|.* Coeffs)$")


@dataclass(frozen=True)
class LammpsData:
    """A data file's particles, in SI units, sorted by atom id.

    Attributes:
        box: (3, 3) box matrix h [m], columns a, b, c.
        radius: (n,) radii [m] (half the diameters).
        density: (n,) densities [kg/m³], or None (a dump without them): the materials'.
        type: (n,) atom types − 1: graindem material ids.
        position: (n, 3) centres relative to the box origin [m].
        velocity: (n, 3) [m/s].
        angular_velocity: (n, 3) [rad/s].
        types: the ``atom types`` of the header.
    """

    box: np.ndarray
    radius: np.ndarray
    density: np.ndarray | None
    type: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    types: int

    @property
    def mass(self) -> np.ndarray | None:
        """ρ (4/3)π r³ [kg], or None without densities."""
        return None if self.density is None else self.density * sphere_volumes(self.radius)

    def simulation(self, materials: Sequence, **options):
        """A periodic :class:`graindem.Simulation` of these particles, atom type k + 1 of
        material ``materials[k]``; ``options`` are the Simulation's others (``law``, ``dt``,
        ``tangential``, ``threads``, ...). The masses are the file's where it has them, else
        the materials' densities; the units of the Simulation are SI unless ``options`` say
        otherwise."""
        from graindem import SI, Simulation

        materials = list(materials)
        if len(materials) < self.types:
            raise ValueError(f"materials: the data file has {self.types} atom types; give one "
                             f"Material per type (got {len(materials)})")
        for key in ("radius", "position", "velocity", "angular_velocity", "material", "mass",
                    "box"):
            if key in options:
                raise ValueError(f"{key}: comes from the data file")
        options.setdefault("units", SI)
        return Simulation(radius=self.radius, position=self.position, velocity=self.velocity,
                          angular_velocity=self.angular_velocity, material=self.type,
                          mass=self.mass, box=self.box, materials=materials, **options)


def read_data(path: str | os.PathLike, *, units: str = "si") -> LammpsData:
    """Reads a LAMMPS data file of ``atom_style sphere`` (or LIGGGHTS ``granular``) written in
    ``units`` (``'si'`` or ``'cgs'``); see the module doc for what is read and what is
    refused."""
    length, mass = _unit_sizes(units)
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot be read ({e})") from None
    header, sections = _split(path, text)
    n, types, box, origin = _header(path, header)
    if "Atoms" not in sections:
        raise ValueError(f"{path}: has no Atoms section")
    style, atoms = sections["Atoms"]
    if style not in STYLES:
        raise ValueError(f"{path}: Atoms: atom style {style!r}; graindem reads 'sphere' "
                         "(LAMMPS) and 'granular' (LIGGGHTS)")
    rows = _rows(path, "Atoms", atoms, n, (7, 10))
    ids = rows[:, 0]
    order = np.argsort(ids, kind="stable")
    rows = rows[order]
    kind = rows[:, 1]
    wrong = np.flatnonzero((kind != np.round(kind)) | (kind < 1) | (kind > types))
    if len(wrong):
        bad = wrong[0]
        raise ValueError(f"{path}: Atoms: atom {int(rows[bad, 0])} has type {kind[bad]:g}, "
                         f"not one of 1..{types}")
    for column, name in ((2, "diameter"), (3, "density")):
        bad = np.flatnonzero(~(rows[:, column] > 0))
        if len(bad):
            raise ValueError(f"{path}: Atoms: atom {int(rows[bad[0], 0])} has {name} "
                             f"{rows[bad[0], column]:g}; it must be > 0")
    diameter = rows[:, 2] * length
    density = rows[:, 3] * (mass / length**3)
    velocity = np.zeros((n, 3))
    spin = np.zeros((n, 3))
    if "Velocities" in sections:
        moving = _rows(path, "Velocities", sections["Velocities"][1], n, (7,))
        moving = moving[np.argsort(moving[:, 0], kind="stable")]
        if not np.array_equal(moving[:, 0], rows[:, 0]):
            raise ValueError(f"{path}: Velocities: its atom ids are not those of Atoms")
        velocity = moving[:, 1:4] * length
        spin = moving[:, 4:7].copy()
    return LammpsData(box=box * length, radius=0.5 * diameter, density=density,
                      type=(kind - 1).astype(np.int64),
                      position=(rows[:, 4:7] - origin) * length, velocity=velocity,
                      angular_velocity=spin, types=types)


def read_scene(path: str | os.PathLike, *, units: str = "si",
               frame: int | None = None) -> LammpsData:
    """A LAMMPS data file (:func:`read_data`), or frame ``frame`` of a text dump (the last by
    default, :func:`from_dump`): a file whose first line is ``ITEM: TIMESTEP``. ``frame`` is
    refused for a data file, which holds one state."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            dump = f.readline().startswith(b"ITEM: TIMESTEP")
    except OSError as e:
        raise ValueError(f"{path}: cannot be read ({e.strerror or e})") from None
    if not dump:
        if frame is not None:
            raise ValueError(f"frame: {path} is a data file, not a dump")
        return read_data(path, units=units)
    frames = read_dump(path)
    k = -1 if frame is None else frame
    if isinstance(k, bool) or not isinstance(k, int) or not -len(frames) <= k < len(frames):
        raise ValueError(f"frame: = {k!r} is not one of the {len(frames)} frames of {path}")
    return from_dump(frames[k], units=units)


def from_dump(frame: DumpFrame, *, units: str = "si") -> LammpsData:
    """The scene of one frame of a LAMMPS text dump written in ``units`` (module doc)."""
    length, mass_unit = _unit_sizes(units)
    where = f"dump frame at step {frame.timestep}"
    if any(b != "pp" for b in frame.boundary):
        raise ValueError(f"{where}: boundary {' '.join(frame.boundary)}: graindem reads "
                         "periodic boxes (pp pp pp)")
    atoms = frame.atoms
    n = len(next(iter(atoms.values()))) if atoms else 0
    if n == 0:
        raise ValueError(f"{where}: holds no atoms")
    order = np.argsort(atoms["id"], kind="stable") if "id" in atoms else np.arange(n)
    if "id" in atoms and len(np.unique(atoms["id"])) != n:
        raise ValueError(f"{where}: an atom id appears twice")

    def columns(*names: str) -> np.ndarray | None:
        if not all(c in atoms for c in names):
            return None
        values = np.column_stack([atoms[c] for c in names])[order]
        bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
        if len(bad):
            raise ValueError(f"{where}: {' '.join(names)} of row {order[bad[0]] + 1} is not "
                             "finite")
        return values

    def positive(name: str, values: np.ndarray) -> np.ndarray:
        bad = np.flatnonzero(~(values > 0))
        if len(bad):
            raise ValueError(f"{where}: {name} of row {order[bad[0]] + 1} is "
                             f"{values[bad[0]]:g}; it must be > 0")
        return values

    position = columns("x", "y", "z")
    position = columns("xu", "yu", "zu") if position is None else position
    if position is None:
        raise ValueError(f"{where}: needs the columns x y z (or xu yu zu)")
    radius = columns("radius")
    if radius is None and (diameter := columns("diameter")) is not None:
        radius = 0.5 * diameter
    if radius is None:
        raise ValueError(f"{where}: needs the column radius (or diameter)")
    radius = positive("radius", radius[:, 0]) * length
    kind = columns("type")
    kind = np.zeros(n, dtype=np.int64) if kind is None else kind[:, 0].astype(np.int64) - 1
    if np.any(kind < 0):
        raise ValueError(f"{where}: atom types count from 1")
    density = columns("density")
    if density is not None:
        density = positive("density", density[:, 0]) * (mass_unit / length**3)
    elif (mass := columns("mass")) is not None:
        with np.errstate(over="ignore", under="ignore"):
            density = positive("mass", mass[:, 0]) * mass_unit / sphere_volumes(radius)
        positive("density (mass over volume)", np.where(np.isfinite(density), density, 0.0))
    velocity = columns("vx", "vy", "vz")
    spin = columns("omegax", "omegay", "omegaz")
    return LammpsData(box=frame.box * length, radius=radius, density=density, type=kind,
                      position=(position - frame.origin) * length,
                      velocity=np.zeros((n, 3)) if velocity is None else velocity * length,
                      angular_velocity=np.zeros((n, 3)) if spin is None else spin,
                      types=int(kind.max()) + 1)


def _unit_sizes(units: str) -> tuple[float, float]:
    """The SI sizes of the length and mass units of the LAMMPS ``units`` style (:data:`UNITS`)."""
    if units not in UNITS:
        raise ValueError(f"units: = {units!r}; graindem reads LAMMPS files in "
                         f"{' or '.join(map(repr, UNITS))} units")
    return UNITS[units]


def _split(path: Path, text: str) -> tuple[list[str], dict[str, tuple[str, list[str]]]]:
    """The header's lines and each section's (style comment, lines), comments and blank lines
    dropped; the first line of a data file is a title and is skipped."""
    header: list[str] = []
    sections: dict[str, tuple[str, list[str]]] = {}
    current: list[str] = header
    for line in text.splitlines()[1:]:
        body, _, comment = line.partition("#")
        body = body.strip()
        if not body:
            continue
        if body[0].isalpha():
            if body in sections:
                raise ValueError(f"{path}: the section {body!r} appears twice")
            if body not in ("Atoms", "Velocities") and not _SKIPPED.match(body):
                raise ValueError(f"{path}: the section {body!r} is not read by graindem "
                                 "(Atoms, Velocities, and coefficients, which are skipped)")
            current = []
            sections[body] = (comment.strip(), current)
        else:
            current.append(body)
    return header, sections


def _header(path: Path, lines: list[str]) -> tuple[int, int, np.ndarray, np.ndarray]:
    found: dict[str, tuple[str, ...]] = {}
    for line in lines:
        words = " ".join(line.split())
        topology = _TOPOLOGY.match(words)
        if topology:
            if _number(path, topology.group(1), words) != 0:
                raise ValueError(f"{path}: {words!r}: topology is not read by graindem")
            continue
        key = next((k for k, pattern in _HEADER.items() if pattern.match(words)), None)
        if key is None:
            if re.search(r"\btypes$|\bper atom$", words):
                continue  # the type counts of absent topology, "extra ... per atom"
            raise ValueError(f"{path}: the header line {words!r} is not read by graindem")
        found[key] = _HEADER[key].match(words).groups()
    for key, what in (("atoms", "N atoms"), ("atom types", "M atom types"), ("x", "xlo xhi"),
                      ("y", "ylo yhi"), ("z", "zlo zhi")):
        if key not in found:
            raise ValueError(f"{path}: the header has no {what!r} line")
    n = _count(path, found["atoms"][0], "atoms", minimum=1)
    types = _count(path, found["atom types"][0], "atom types", minimum=1)
    bounds = [[_number(path, v, f"{axis}lo {axis}hi") for v in found[axis]]
              for axis in "xyz"]
    tilt = [_number(path, v, "xy xz yz") for v in found.get("tilt", ("0", "0", "0"))]
    for (lo, hi), axis in zip(bounds, "xyz", strict=True):
        if not hi > lo:
            raise ValueError(f"{path}: {axis}lo {axis}hi = {lo!r} {hi!r}: the box must have "
                             "hi > lo")
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = bounds
    xy, xz, yz = tilt
    box = np.array([[xhi - xlo, xy, xz], [0.0, yhi - ylo, yz], [0.0, 0.0, zhi - zlo]])
    return n, types, box, np.array([xlo, ylo, zlo])


def _number(path: Path, word: str, what: str) -> float:
    try:
        value = float(word)
    except ValueError:
        raise ValueError(f"{path}: {what}: {word!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{path}: {what}: {word!r} is not finite")
    return value


def _count(path: Path, word: str, what: str, minimum: int) -> int:
    if not re.fullmatch(r"\d+", word) or int(word) < minimum:
        raise ValueError(f"{path}: {what}: {word!r} must be a whole number >= {minimum}")
    return int(word)


def _rows(path: Path, section: str, lines: list[str], n: int,
          widths: tuple[int, ...]) -> np.ndarray:
    """The section's ``n`` rows of numbers, each of one of ``widths`` columns (id first)."""
    if len(lines) != n:
        raise ValueError(f"{path}: {section}: {len(lines)} rows for the header's {n} atoms")
    table = np.empty((n, max(widths)))
    for k, line in enumerate(lines):
        words = line.split()
        if len(words) not in widths:
            raise ValueError(f"{path}: {section}: row {k + 1} has {len(words)} values, "
                             f"expected {' or '.join(map(str, widths))}")
        table[k, :len(words)] = [_number(path, w, f"{section} row {k + 1}") for w in words]
    ids = table[:, 0]
    if np.any(ids != np.round(ids)) or np.any(ids < 1):
        raise ValueError(f"{path}: {section}: atom ids must be whole numbers >= 1")
    if len(np.unique(ids)) != n:
        raise ValueError(f"{path}: {section}: an atom id appears twice")
    return table[:, :min(widths)] if section == "Atoms" else table
