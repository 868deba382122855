"""Particle snapshots in the LAMMPS text dump format, which OVITO and ParaView read.

One frame is

.. code-block:: text

    ITEM: TIMESTEP
    <step>
    ITEM: NUMBER OF ATOMS
    <N>
    ITEM: BOX BOUNDS xy xz yz pp pp pp
    xlo_bound xhi_bound xy
    ylo_bound yhi_bound xz
    zlo_bound zhi_bound yz
    ITEM: ATOMS id type radius x y z vx vy vz fx fy fz
    1 1 <radius> <x> <y> <z> <vx> <vy> <vz> <fx> <fy> <fz>
    ...

(LAMMPS ``dump custom``; ``id`` counts from 1, ``type`` is the material id + 1). LAMMPS keeps a
*restricted* triclinic box: edge vectors a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz) from
the origin (xlo, ylo, zlo) (LAMMPS manual, "Triclinic (non-orthogonal) simulation boxes"). A
graindem box h = [A B C] (columns) under a general velocity gradient is not of that form, so the
writer rotates the whole scene: h = Q R with Q a rotation and R upper triangular with a positive
diagonal (QR decomposition), R is the LAMMPS box and every position and vector v is written as
Qᵀ v. Lengths, angles, the volume and fractional coordinates are unchanged. The origin is 0 (the
engine's box spans h·[0, 1)³). For a triclinic box the dump gives the bounding box of the
parallelepiped, with the tilt factors, as that manual page defines it:

    xlo_bound = xlo + min(0, xy, xz, xy + xz),  xhi_bound = xhi + max(0, xy, xz, xy + xz),
    ylo_bound = ylo + min(0, yz),               yhi_bound = yhi + max(0, yz),
    zlo_bound = zlo,                            zhi_bound = zhi.

An orthogonal box (R diagonal) is written as ``ITEM: BOX BOUNDS pp pp pp`` with xlo xhi lines;
an open scene as ``ITEM: BOX BOUNDS ff ff ff`` spanning the particles' extent (centres ± radii).

Positions are written as stored (a particle may sit slightly outside the box between neighbour
rebuilds, as in LAMMPS). Velocities are the lab-frame ones, v + L·x with L the box's velocity
gradient (LAMMPS's convention under ``fix deform remap v``); pass ``affine=False`` for the stored
velocities relative to the affine field. Numbers are written with 17 significant digits, so a
frame read back gives the written doubles exactly. Values are SI unless ``units`` says otherwise.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graindem import units as U
from graindem.io.atomic import atomic_write
from graindem.units import SI, UnitSystem

COLUMNS = ("id", "type", "radius", "x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz")
"""The per-particle columns the writer emits."""


def lammps_box(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Q, R) with h = Q R, Q a proper rotation and R upper triangular with R_ii > 0: R's columns
    are LAMMPS's a, b, c, so lx = R00, xy = R01, xz = R02, ly = R11, yz = R12, lz = R22."""
    q, r = np.linalg.qr(h)
    signs = np.sign(np.diag(r))
    signs[signs == 0] = 1.0
    q = q * signs
    r = signs[:, None] * r
    return q, r


def bounds_line_values(r: np.ndarray, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The three ``lo_bound hi_bound tilt`` rows of a triclinic frame for the LAMMPS box ``r``."""
    xlo, ylo, zlo = origin
    lx, xy, xz, ly, yz, lz = r[0, 0], r[0, 1], r[0, 2], r[1, 1], r[1, 2], r[2, 2]
    return np.array([
        [xlo + min(0.0, xy, xz, xy + xz), xlo + lx + max(0.0, xy, xz, xy + xz), xy],
        [ylo + min(0.0, yz), ylo + ly + max(0.0, yz), xz],
        [zlo, zlo + lz, yz],
    ])


def _fmt(x: float) -> str:
    return f"{x:.17g}"


def format_frame(sim, *, affine: bool = True, units: UnitSystem = SI) -> str:
    """One dump frame of ``sim`` (a :class:`~graindem.Simulation`) as text."""
    if not isinstance(units, UnitSystem):
        raise ValueError(f"units: = {units!r} must be a UnitSystem")
    x = sim.position
    v = sim.velocity
    f = sim.force
    radius = sim.radius
    h = sim.box
    if h is not None and affine:
        v = v + x @ sim.velocity_gradient.T
    lines = ["ITEM: TIMESTEP", str(int(sim.step)), "ITEM: NUMBER OF ATOMS", str(sim.n)]
    if h is None:
        lo = (x - radius[:, None]).min(axis=0)
        hi = (x + radius[:, None]).max(axis=0)
        lines.append("ITEM: BOX BOUNDS ff ff ff")
        lines += [f"{_fmt(units.to_engine(lo[a], U.LENGTH))} "
                  f"{_fmt(units.to_engine(hi[a], U.LENGTH))}" for a in range(3)]
    else:
        q, r = lammps_box(h)
        x, v, f = x @ q, v @ q, f @ q  # rows: Qᵀ x
        r_u = units.to_engine(r, U.LENGTH)
        if r[0, 1] == 0.0 and r[0, 2] == 0.0 and r[1, 2] == 0.0:
            lines.append("ITEM: BOX BOUNDS pp pp pp")
            lines += [f"0 {_fmt(r_u[a, a])}" for a in range(3)]
        else:
            lines.append("ITEM: BOX BOUNDS xy xz yz pp pp pp")
            lines += [" ".join(_fmt(c) for c in row) for row in bounds_line_values(r_u)]
    lines.append("ITEM: ATOMS " + " ".join(COLUMNS))
    table = np.column_stack([
        units.to_engine(radius, U.LENGTH),
        units.to_engine(x, U.LENGTH),
        units.to_engine(v, U.VELOCITY),
        units.to_engine(f, U.FORCE),
    ])
    ids = np.arange(1, sim.n + 1)
    types = np.asarray(sim.material, dtype=np.int64) + 1
    for k in range(sim.n):
        lines.append(f"{ids[k]} {types[k]} " + " ".join(_fmt(c) for c in table[k]))
    return "\n".join(lines) + "\n"


def write_dump(sim, path: str | os.PathLike, *, append: bool = False, affine: bool = True,
               units: UnitSystem = SI) -> Path:
    """Writes the current frame of ``sim`` to ``path``: atomically replacing the file, or, with
    ``append``, adding it at the end of a multi-frame file (an append interrupted by a crash
    leaves a short last frame, which :func:`read_dump` reports)."""
    text = format_frame(sim, affine=affine, units=units)
    path = Path(path)
    if append:
        with open(path, "a", encoding="ascii") as out:
            out.write(text)
    else:
        with atomic_write(path, "w", encoding="ascii") as out:
            out.write(text)
    return path


# ---- reading ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class DumpFrame:
    """One frame of a LAMMPS dump.

    Attributes:
        timestep: the ``ITEM: TIMESTEP`` value.
        boundary: the three boundary flags ('pp', 'ff', ...).
        box: (3, 3) LAMMPS box, columns a, b, c (upper triangular).
        origin: (xlo, ylo, zlo).
        triclinic: whether the frame gave tilt factors.
        atoms: column name → values, in file order.
    """

    timestep: int
    boundary: tuple[str, ...]
    box: np.ndarray
    origin: np.ndarray
    triclinic: bool
    atoms: dict[str, np.ndarray]


def _lines(path: Path) -> Iterator[tuple[int, str]]:
    with open(path, encoding="ascii") as f:
        for k, line in enumerate(f, start=1):
            yield k, line.rstrip("\n")


def _expect(it, path: Path, item: str) -> str:
    try:
        k, line = next(it)
    except StopIteration:
        raise ValueError(f"{path}: ends before 'ITEM: {item}'") from None
    if not line.startswith(f"ITEM: {item}"):
        raise ValueError(f"{path}:{k}: expected 'ITEM: {item}', found {line!r}")
    return line[len(f"ITEM: {item}"):].split()


def _numbers(it, path: Path, count: int, what: str) -> list[list[float]]:
    rows = []
    for _ in range(count):
        try:
            k, line = next(it)
        except StopIteration:
            raise ValueError(f"{path}: ends inside {what} ({len(rows)} of {count} lines)") from None
        try:
            rows.append([float(s) for s in line.split()])
        except ValueError:
            raise ValueError(f"{path}:{k}: {what} line {line!r} is not numbers") from None
    return rows


def _box(bounds: list[list[float]], flags: list[str]) -> tuple[np.ndarray, np.ndarray, bool]:
    triclinic = flags[:3] == ["xy", "xz", "yz"]
    if triclinic:
        (xlb, xhb, xy), (ylb, yhb, xz), (zlb, zhb, yz) = bounds
        xlo, xhi = xlb - min(0.0, xy, xz, xy + xz), xhb - max(0.0, xy, xz, xy + xz)
        ylo, yhi = ylb - min(0.0, yz), yhb - max(0.0, yz)
        zlo, zhi = zlb, zhb
    else:
        (xlo, xhi), (ylo, yhi), (zlo, zhi) = (b[:2] for b in bounds)
        xy = xz = yz = 0.0
    box = np.array([[xhi - xlo, xy, xz], [0.0, yhi - ylo, yz], [0.0, 0.0, zhi - zlo]])
    return box, np.array([xlo, ylo, zlo]), triclinic


def read_dump(path: str | os.PathLike) -> list[DumpFrame]:
    """Reads every frame of a LAMMPS text dump (``dump custom`` layout). A malformed or short
    frame raises ``ValueError`` naming the file and line."""
    path = Path(path)
    it = _lines(path)
    frames = []
    while True:
        try:
            k, line = next(it)
        except StopIteration:
            return frames
        if not line.startswith("ITEM: TIMESTEP"):
            raise ValueError(f"{path}:{k}: expected 'ITEM: TIMESTEP', found {line!r}")
        (step,), = _numbers(it, path, 1, "TIMESTEP")
        _expect(it, path, "NUMBER OF ATOMS")
        (n,), = _numbers(it, path, 1, "NUMBER OF ATOMS")
        flags = _expect(it, path, "BOX BOUNDS")
        bounds = _numbers(it, path, 3, "BOX BOUNDS")
        box, origin, triclinic = _box(bounds, flags)
        columns = _expect(it, path, "ATOMS")
        rows = _numbers(it, path, int(n), "ATOMS")
        if any(len(r) != len(columns) for r in rows):
            raise ValueError(f"{path}: frame at step {int(step)} has rows of the wrong width")
        table = np.array(rows, dtype=np.float64).reshape(int(n), len(columns))
        atoms = {c: table[:, j] for j, c in enumerate(columns)}
        for c in ("id", "type"):
            if c in atoms:
                atoms[c] = atoms[c].astype(np.int64)
        boundary = tuple(flags[3:] if triclinic else flags) or ("pp", "pp", "pp")
        frames.append(DumpFrame(timestep=int(step), boundary=boundary, box=box,
                                origin=origin, triclinic=triclinic, atoms=atoms))
