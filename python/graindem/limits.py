"""How large a scene fits in memory, from the measured cost of a dense packing.

The memory of a :class:`~graindem.Simulation` grows linearly with the number of spheres N: the
particle arrays of the engine (positions, velocities, angular velocities, forces, torques,
radii, masses, inertia and their inverses: ≈ 0.2 kB per sphere) and per neighbour pair (3.25
per sphere in a dense packing, within the default skin of 0.1 ⟨r⟩) the pair record, its two
adjacency entries, the per-pair force buffer and, with friction, the tangential spring
(≈ 0.14 kB per pair); the Python front keeps SI copies of the inputs. Settled, that is ≈ 0.75 kB
per sphere; the peak is higher, ≈ 1.3 kB, from the copies made while the scene is built (SI →
engine units → Rust vectors) and from a neighbour-list rebuild, which holds the old and new
lists at once. The constants below are that peak (VmHWM above the RSS before construction),
measured on periodic dense packings of 102,900 and 300,000 spheres; docs/reliability.md has the
table and ``benchmarks/reliability_catalogue.py memory`` measures it again. The FIRE minimiser
adds, from its first use, a copy of the springs (24 B per pair) and zero dashpot velocities
(48 B per sphere), ≈ 0.13 kB per sphere that this estimate leaves out; the list of the pairs
that may touch adds 4 B per pair.

:func:`check_fits` refuses a request whose estimate exceeds the memory the kernel reports as
available (MemAvailable of /proc/meminfo) by more than :data:`MARGIN`: such a run would end in
the out-of-memory killer, and saying so before allocating anything is kinder.
"""

from __future__ import annotations

import math
from pathlib import Path

BYTES_PER_SPHERE_FRICTIONAL = 1328
"""Peak memory per sphere of a dense frictional packing [bytes]: the slope of VmHWM − VmRSS
(before) between N = 102,900 and 300,000 (ν = 0.59, μ = 0.5, 3.25 neighbour pairs and 2.49
contacts per sphere), through construction, 10 steps, a neighbour-list rebuild and 10 more."""
BYTES_PER_SPHERE_FRICTIONLESS = 1251
"""The same for the frictionless packing (no tangential springs) [bytes]."""
BASE_BYTES = 390_000
"""The intercept of the same fit [bytes]: thread pool, tables, interpreter-side objects."""
MARGIN = 1.5
"""A request is refused when its estimate exceeds the available memory by this factor; below
it, the estimate (±10 %) and MemAvailable (which counts reclaimable cache) are too uncertain to
forbid a run that might fit."""
MEMINFO = Path("/proc/meminfo")


def _count(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name}: = {value!r} must be an integer >= 0")
    return value


def estimate_memory(n_particles: int, frictional: bool) -> int:
    """Estimated peak resident memory [bytes] of a dense packing of ``n_particles`` spheres:
    BASE_BYTES + N × (the measured cost per sphere, with or without tangential springs)."""
    n = _count("n_particles", n_particles)
    per = BYTES_PER_SPHERE_FRICTIONAL if frictional else BYTES_PER_SPHERE_FRICTIONLESS
    return BASE_BYTES + n * per


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo [bytes], or None where there is no such file."""
    try:
        for line in MEMINFO.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def check_fits(n_particles: int, frictional: bool, available: int | None = None, *,
               field: str = "radius", at_once: int = 1) -> None:
    """Raises ValueError naming ``field`` (the input that sets N: ``radius`` of a Simulation
    by default) when the estimate for ``at_once`` scenes of ``n_particles`` spheres each (the
    samples a sweep's worker processes hold together) exceeds ``available`` bytes (default:
    MemAvailable) × MARGIN."""
    copies = _count("at_once", at_once)
    need = copies * estimate_memory(n_particles, frictional)
    if available is None:
        available = available_memory()
        if available is None:
            return
    else:
        available = _count("available", available)
    if need > MARGIN * available:
        kind = "frictional" if frictional else "frictionless"
        scenes = f"{copies} scenes at once of " if copies > 1 else ""
        raise ValueError(
            f"{field}: {scenes}{n_particles:,} {kind} spheres need an estimated {_gib(need)} "
            f"of memory, but only {_gib(available)} is available (MemAvailable); at most "
            f"about {largest_scene(available // copies, frictional):,} fit"
            + (" in each" if copies > 1 else ""))


def largest_scene(available: int, frictional: bool) -> int:
    """The largest N whose estimate fits in ``available`` bytes."""
    per = BYTES_PER_SPHERE_FRICTIONAL if frictional else BYTES_PER_SPHERE_FRICTIONLESS
    return max(0, math.floor((available - BASE_BYTES) / per))


def check_scene(radius, materials) -> None:
    """:func:`check_fits` for the arguments of ``Simulation(radius=..., materials=...)``, read
    without copying anything (a broadcast array of 10^10 radii costs nothing until copied).
    Arguments that are not a sequence are left to the validation that follows."""
    try:
        n = len(radius)
    except TypeError:
        return
    frictional = True  # unless the materials say otherwise (an iterator is not consumed)
    if isinstance(materials, list | tuple):
        try:
            frictional = any(getattr(m, "friction", 0.0) > 0 for m in materials)
        except TypeError:
            pass
    check_fits(n, bool(frictional))


def _gib(b: int) -> str:
    return f"{b / 2**30:.3g} GiB"
