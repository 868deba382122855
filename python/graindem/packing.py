"""Samples of spheres in a periodic cube: the random gas of thesis §5.3.1 and FCC crystals.

A :class:`Sample` is the SI description of the particles before any dynamics — radii, centres,
velocities, material ids, the materials and the periodic box — and builds a
:class:`~graindem.Simulation` with :meth:`Sample.simulation`.

**Random gas** (:func:`random_sample`, thesis §5.3.1 and the script of appendix A.5). Radii are
uniform in [r_min, r_max] with

    r_min = 2⟨r⟩/(W + 1),  r_max = W r_min,   so that  (r_min + r_max)/2 = ⟨r⟩,  W = r_max/r_min

(eqs. 5.2, 5.3). The cube edge is L = (Σ_i 4/3 π r_i³ / ν₀)^{1/3} for the start fraction ν₀
(0.3 in the thesis), and each velocity component is uniform in [−v₀, v₀] (A.5: ±1e-4 mm/µs, that
is v₀ = 0.1 m/s). Unlike A.5, which draws centres without looking at their neighbours, centres are
placed by random sequential addition (largest sphere first, each new centre drawn uniformly until
it overlaps nobody, periodic images included): the contact laws here are stiff springs, and the
overlaps of up to two radii that blind placement creates at ν₀ = 0.3 would blow the first step up.
At ν₀ = 0.3 and W = 3 a sphere needs about seven draws on average (the last ones many more);
the first "randomisation" phase of the preparation erases what is left of the insertion order.

**Composition.** Several materials share the box: by count (``counts``, as Table 6.1 lists them)
or by solid-volume share (``volume_fractions``). By volume, particles are taken in random order and
each goes to the material furthest below its share of the volume placed so far, so every share is
met within one particle's volume. ``mean_radius`` may be one value or one per material (each
material then has its own [r_min, r_max] with the same W).

**FCC crystal** (:func:`fcc_crystal`): ``cells``³ cubic cells of four equal spheres each, with a
chosen nearest-neighbour distance d (d < 2r: every neighbour pair overlaps by δ = 2r − d).

>>> from graindem import LINEAR_GLASS
>>> s = random_sample(200, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=1)
>>> round(s.volume_fraction, 6), bool(s.radius.max() / s.radius.min() < 3)
(0.3, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from graindem import _graindem
from graindem.limits import check_fits
from graindem.materials import Material
from graindem.measure import volume_fraction
from graindem.portable import cubes, sphere_volumes
from graindem.simulation import Simulation

THESIS_START_FRACTION = 0.3
"""ν₀ of the random gas, thesis §5.3.1."""
THESIS_VELOCITY = 0.1
"""v₀ [m/s]: velocity components uniform in [−v₀, v₀] (appendix A.5, ±1e-4 mm/µs)."""


@dataclass(frozen=True, eq=False)
class Sample:
    """Particles in a periodic box, SI units.

    Attributes:
        radius: (N,) [m].
        position: (N, 3) centres [m], inside the box.
        velocity: (N, 3) [m/s].
        material: (N,) material index into ``materials``.
        materials: the materials.
        box: (3, 3) box matrix, columns are the box vectors [m].
    """

    radius: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    material: np.ndarray
    materials: tuple[Material, ...]
    box: np.ndarray = field(repr=False)

    @property
    def n(self) -> int:
        return len(self.radius)

    @property
    def volume(self) -> float:
        """Box volume det h [m³]."""
        return float(np.linalg.det(self.box))

    @property
    def volume_fraction(self) -> float:
        """ν = Σ 4/3 π r³ / V (eq. 5.1)."""
        return volume_fraction(sphere_volumes(self.radius), self.volume)

    @property
    def mean_radius(self) -> float:
        """⟨r⟩ = Σ r_i / N (eq. 5.2) [m]."""
        return float(np.mean(self.radius))

    @property
    def polydispersity(self) -> float:
        """W = r_max / r_min of the drawn radii (eq. 5.3)."""
        return float(self.radius.max() / self.radius.min())

    def counts(self) -> np.ndarray:
        """Particles per material."""
        return np.bincount(self.material, minlength=len(self.materials))

    def solid_volume_shares(self) -> np.ndarray:
        """Share of the solid volume held by each material."""
        v = sphere_volumes(self.radius)
        return np.bincount(self.material, weights=v, minlength=len(self.materials)) / v.sum()

    def simulation_kwargs(self, **settings) -> dict:
        """Keyword arguments of :class:`~graindem.Simulation` for this sample; ``settings``
        (law, dt, background_damping, ...) are passed through and may override any field."""
        kw = {
            "radius": self.radius.copy(),
            "position": self.position.copy(),
            "velocity": self.velocity.copy(),
            "material": self.material.copy(),
            "materials": list(self.materials),
            "box": self.box.copy(),
        }
        kw.update(settings)
        return kw

    def simulation(self, **settings) -> Simulation:
        """A :class:`~graindem.Simulation` of this sample (``settings`` as for
        :meth:`simulation_kwargs`; ``dt`` is required)."""
        return Simulation(**self.simulation_kwargs(**settings))


# ---- validation ------------------------------------------------------------------------------


def _count(name: str, value, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name}: = {value!r} must be an integer >= {minimum}")
    return int(value)


def _number(name: str, value, *, low: float = 0.0, inclusive: bool = False) -> float:
    ok = isinstance(value, int | float | np.floating) and not isinstance(value, bool)
    if ok:
        value = float(value)
        ok = math.isfinite(value) and (value >= low if inclusive else value > low)
    if not ok:
        rule = ">=" if inclusive else ">"
        raise ValueError(f"{name}: = {value!r} must be a finite number {rule} {low}")
    return value


def _materials(materials: Sequence[Material]) -> tuple[Material, ...]:
    ms = tuple(materials)
    if not ms:
        raise ValueError("materials: needs at least one Material")
    for k, m in enumerate(ms):
        if not isinstance(m, Material):
            raise ValueError(f"materials[{k}]: = {m!r} is not a Material")
    return ms


def _per_material(name: str, value, m: int) -> np.ndarray:
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.ndim != 1 or len(a) not in (1, m):
        raise ValueError(f"{name}: needs one value or one per material ({m})")
    for k, v in enumerate(a):
        _number(f"{name}[{k}]" if len(a) > 1 else name, float(v))
    return np.broadcast_to(a, (m,)).copy()


# ---- composition -----------------------------------------------------------------------------


def _composition_counts(n, counts, m: int) -> np.ndarray | None:
    if counts is None:
        return None
    c = np.asarray(counts)
    if c.ndim != 1 or len(c) != m or c.dtype.kind not in "iu" or np.any(c < 0):
        raise ValueError(
            f"counts: = {counts!r} must be {m} non-negative integers, one per material")
    if c.sum() == 0:
        raise ValueError("counts: must add up to at least one particle")
    if n is not None and int(c.sum()) != n:
        raise ValueError(f"counts: add up to {int(c.sum())}, but n = {n}")
    return c.astype(int)


def _volume_shares(volume_fractions, m: int) -> np.ndarray:
    if volume_fractions is None:
        if m != 1:
            raise ValueError(
                "volume_fractions: needed (or counts) when there are several materials")
        return np.ones(1)
    f = np.asarray(volume_fractions, dtype=float)
    if f.shape != (m,) or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError(
            f"volume_fractions: = {volume_fractions!r} must be {m} non-negative numbers"
        )
    if not math.isclose(f.sum(), 1.0, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError(f"volume_fractions: add up to {f.sum()}, must add up to 1")
    return f


def _assign_by_volume(unit_volume: np.ndarray, shares: np.ndarray, scale3: np.ndarray,
                      rng: np.random.Generator) -> np.ndarray:
    """Material ids that give each material its share of the solid volume.

    Particle i has volume ``unit_volume[i] * scale3[k]`` in material k (scale3 = ⟨r_k⟩³). In random
    order, each particle goes to the material furthest below its share of the volume placed so
    far, so every share ends within about one particle's volume."""
    order = rng.permutation(len(unit_volume))
    material = np.zeros(len(unit_volume), dtype=np.int64)
    if len(shares) == 1:
        return material
    # Plain floats: the loop is sequential, and numpy's per-call cost on vectors of two or
    # three elements cost ~6 µs a particle. The same operations in the same order as
    # ``argmax(shares * placed.sum() - placed + excluded)`` (numpy sums fewer than eight
    # elements one after the other), so the same choices.
    share, scale = [float(v) for v in shares], [float(v) for v in scale3]
    excluded = [0.0 if v > 0 else -math.inf for v in share]
    placed = [0.0] * len(share)
    kinds = range(len(share))
    for i, volume in zip(order.tolist(), unit_volume[order].tolist(), strict=True):
        total = sum(placed)
        k = max(kinds, key=lambda m: share[m] * total - placed[m] + excluded[m])
        material[i] = k
        placed[k] += volume * scale[k]
    return material


# ---- random sequential addition ------------------------------------------------------------


def _place_without_overlap(radius: np.ndarray, edge: float, rng: np.random.Generator,
                           max_draws: int) -> np.ndarray:
    """Random sequential addition in a periodic cube of ``edge``, largest sphere first: each
    sphere keeps the first of its candidate centres, uniform in the cube, that overlaps no
    sphere placed before it (``graindem.placement`` in the engine, with a cell grid).

    The candidates are drawn from ``rng`` as they are used, one (x, y, z) after the other, so
    the generator ends where it would after drawing them one by one: a batch holds one
    candidate per sphere still to place, each of which needs at least one, so every batch is
    used up before the next is drawn."""
    order = np.argsort(-radius, kind="stable")
    rsa = _graindem.RandomAddition(np.ascontiguousarray(radius[order]), edge, max_draws)
    while (left := len(radius) - rsa.placed) > 0:
        _, state, sphere = rsa.add(rng.uniform(0.0, edge, (left, 3)))
        if state == "no_room":
            raise ValueError(
                f"volume_fraction: no free place for sphere {order[sphere]} after {max_draws} "
                "draws; the start fraction is too high for random sequential addition (keep it "
                "<= 0.35)")
    x = np.empty((len(radius), 3))
    x[order] = rsa.positions()
    return x


# ---- public builders -------------------------------------------------------------------------


def radius_bounds(mean_radius: float, polydispersity: float) -> tuple[float, float]:
    """(r_min, r_max) = (2⟨r⟩/(W+1), W r_min) for uniform radii of mean ⟨r⟩ (appendix A.5)."""
    _number("mean_radius", mean_radius)
    w = _number("polydispersity", polydispersity, low=1.0, inclusive=True)
    r_min = 2.0 * mean_radius / (w + 1.0)
    return r_min, w * r_min


def random_sample(
    n: int | None = None,
    *,
    mean_radius: float | Sequence[float],
    polydispersity: float,
    materials: Sequence[Material],
    volume_fractions: Sequence[float] | None = None,
    counts: Sequence[int] | None = None,
    volume_fraction: float = THESIS_START_FRACTION,
    velocity: float = THESIS_VELOCITY,
    seed: int | np.random.Generator | None = None,
    max_draws: int = 100_000,
) -> Sample:
    """A random gas of spheres in a periodic cube (thesis §5.3.1, appendix A.5).

    Args:
        n: number of particles (may be omitted when ``counts`` is given).
        mean_radius: ⟨r⟩ [m], one value or one per material.
        polydispersity: W = r_max/r_min ≥ 1; radii uniform in [r_min, r_max].
        materials: the materials.
        volume_fractions: share of the solid volume per material (sums to 1).
        counts: particles per material (Table 6.1 style); excludes ``volume_fractions``.
        volume_fraction: start fraction ν₀ of the gas (0.3 in the thesis).
        velocity: v₀ [m/s]; each component uniform in [−v₀, v₀] (0.1 m/s in A.5).
        seed: seed or ``numpy.random.Generator``; the same seed gives the same sample.
        max_draws: draws per sphere before giving up (the fraction is too high).
    """
    ms = _materials(materials)
    m = len(ms)
    if counts is not None and volume_fractions is not None:
        raise ValueError("counts: give either counts or volume_fractions, not both")
    c = _composition_counts(None if n is None else _count("n", n), counts, m)
    if c is None:
        if n is None:
            raise ValueError("n: is required unless counts are given")
        n = _count("n", n)
        shares = _volume_shares(volume_fractions, m)
    else:
        n = int(c.sum())
        shares = None
    # before the placement, which takes minutes for a scene far beyond the memory
    check_fits(n, any(mat.friction > 0 for mat in ms), field="n" if c is None else "counts")
    mean = _per_material("mean_radius", mean_radius, m)
    w = _number("polydispersity", polydispersity, low=1.0, inclusive=True)
    nu0 = _number("volume_fraction", volume_fraction)
    if nu0 >= 0.5:
        raise ValueError(f"volume_fraction: = {nu0} must be < 0.5 for a gas of loose spheres")
    v0 = _number("velocity", velocity, inclusive=True)
    _count("max_draws", max_draws)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    # Unit-mean radii, then scaled by the material's ⟨r⟩.
    lo, hi = 2.0 / (w + 1.0), 2.0 * w / (w + 1.0)
    unit = rng.uniform(lo, hi, n)
    if c is not None:
        material = rng.permutation(np.repeat(np.arange(m), c))
    else:
        material = _assign_by_volume(sphere_volumes(unit), shares, cubes(mean), rng)
    radius = unit * mean[material]
    edge = (float(np.sum(sphere_volumes(radius))) / nu0) ** (1.0 / 3.0)
    position = _place_without_overlap(radius, edge, rng, max_draws)
    vel = rng.uniform(-v0, v0, (n, 3))
    return Sample(radius=radius, position=position, velocity=vel, material=material,
                  materials=ms, box=np.eye(3) * edge)


def fcc_crystal(
    cells: int,
    radius: float,
    *,
    material: Material,
    nearest_neighbor_distance: float | None = None,
    overlap: float | None = None,
) -> Sample:
    """An FCC crystal of equal spheres filling a periodic cube of ``cells``³ cubic cells.

    The conventional cell of edge a = √2 d holds spheres at (0,0,0), (½,½,0), (½,0,½), (0,½,½)·a;
    each sphere has 12 nearest neighbours at distance d along the ⟨110⟩ directions. Give either
    d (``nearest_neighbor_distance``) or the overlap δ = 2r − d of every neighbour pair; the
    volume fraction is ν = π√2/6 · (2r/d)³ = 0.7405 (2r/d)³. Velocities are zero.
    """
    cells = _count("cells", cells)
    if cells < 2:
        raise ValueError(f"cells: = {cells} must be >= 2 (minimum image needs two cells)")
    r = _number("radius", radius)
    if not isinstance(material, Material):
        raise ValueError(f"material: = {material!r} is not a Material")
    if (nearest_neighbor_distance is None) == (overlap is None):
        raise ValueError("overlap: give exactly one of nearest_neighbor_distance and overlap")
    if overlap is not None:
        d = 2.0 * r - _number("overlap", overlap, inclusive=True)
    else:
        d = _number("nearest_neighbor_distance", nearest_neighbor_distance)
    if not r < d <= 2.2 * r:
        raise ValueError(f"nearest_neighbor_distance: = {d} must lie in (r, 2.2 r]")
    a = math.sqrt(2.0) * d
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    idx = np.array([(i, j, k) for i in range(cells) for j in range(cells) for k in range(cells)])
    frac = (idx[:, None, :] + basis[None, :, :]).reshape(-1, 3)
    # A quarter-spacing offset keeps every centre off the box faces.
    position = (frac + 0.25) * a
    n = len(position)
    return Sample(radius=np.full(n, r), position=position, velocity=np.zeros((n, 3)),
                  material=np.zeros(n, dtype=np.int64), materials=(material,),
                  box=np.eye(3) * cells * a)


def fcc_moduli(stiffness: float, radius: float, overlap: float,
               law: str = "linear") -> dict[str, float]:
    """Pressure, bulk modulus and pure-shear modulus of a compressed FCC crystal of equal
    spheres with frictionless normal contacts — the values :func:`graindem.protocols.probe.probe`
    measures on it [Pa].

    ``stiffness`` is k [N/m] of the linear law (f = k δ, contact stiffness k_c = k) or E* [Pa]
    of the Hertz law (f = k_H δ^{3/2}, k_H = E* sqrt(d_eff), d_eff = 2r for equal spheres,
    k_c = df/dδ = (3/2) k_H δ^{1/2}).

    **Derivation.** Nearest neighbours sit at distance d = 2r − δ along the 12 directions
    n = (±1, ±1, 0)/√2 and permutations; the number density is n₀ = 4/a³ = √2/d³ (a = √2 d).
    Each contact carries f along n, so the stress (eq. 5.4, compression positive)
    σ = (1/V) Σ_c l ⊗ f = (n₀/2) Σ_{12} f d n⊗n, and with Σ_{12} n⊗n = 4 I

        P = 2 n₀ d f = 2√2 f / d².

    Every sphere is a centre of inversion symmetry (its neighbours come in ± pairs), so under
    a homogeneous strain the forces on each sphere still cancel: the affine deformation is the
    equilibrium one and no relaxation follows. Let the lattice take the map F = I + E (E small,
    symmetric, extension positive). Writing the contact sum as σ = (1/V) Σ φ(|l|) l⊗l with
    φ(s) = f(s)/s and df/ds = −k_c, and using δ|l| = d n·E n, δV = V tr E, to first order

        δσ = −tr(E) σ + (1/V) Σ_c [ −(k_c + f/d) d² (n·E n) n⊗n + f d (E n⊗n + n⊗E n) ].

    The terms in f carry the pre-existing forces: the old contact force turns and stretches
    with its branch vector, and the volume changes. They enter the measured incremental stress,
    which is what the probe reads.

    *Isotropic*, E = −e I (compression by e, δε_v = 3e): n·E n = −e, E n = −e n and
    (1/V) Σ_c k_c d² n⊗n = 2 n₀ k_c d² I, so δσ = e (3P + 2 n₀ k_c d² + P − 2P) I, hence

        B = δP/δε_v = (2/3)(P + √2 k_c/d).

    *Pure shear*, E = diag(−e, e, 0) (δε_xx = −δε_yy = e, compression positive): tr E = 0 and
    n·E n = −e (n_x² − n_y²). With Σ_{12} (n_x² − n_y²)² = 2 the first term gives
    δ(σ_xx − σ_yy) = e n₀ (k_c d² + f d); the second gives −2e (σ_xx + σ_yy) = −4eP. Hence
    (eq. 5.12)

        G = δ(σ_xx − σ_yy)/(4e) = (√2/4)(k_c/d + f/d²) − P.

    For the linear law (k_c = k, f = k δ): B = (2√2/3)(k/d)(1 + 2δ/d) and
    G = (√2/4)(k/d)(1 − 7δ/d). At δ → 0 these are the central-force FCC constants
    C₁₁ = √2 k/d, C₁₂ = C₄₄ = k/(√2 d): B = (C₁₁ + 2C₁₂)/3 and G = (C₁₁ − C₁₂)/2.
    Non-dimensional with k* = k/(2r) (eq. 5.9): B* ≈ 0.943, G* ≈ 0.354 at small δ.
    """
    k = _number("stiffness", stiffness)
    r = _number("radius", radius)
    delta = _number("overlap", overlap, inclusive=True)
    d = 2.0 * r - delta
    if not d > r:
        raise ValueError(f"overlap: = {delta} must be below the radius {r}")
    if law == "linear":
        f, kc = k * delta, k
    elif law == "hertz":
        k_h = k * math.sqrt(2.0 * r)
        f, kc = k_h * delta**1.5, 1.5 * k_h * math.sqrt(delta)
    else:
        raise ValueError(f"law: = {law!r} is not 'linear' or 'hertz'")
    root2 = math.sqrt(2.0)
    p = 2.0 * root2 * f / d**2
    return {
        "pressure": p,
        "bulk_modulus": 2.0 / 3.0 * (p + root2 * kc / d),
        "shear_modulus": root2 / 4.0 * (kc / d + f / d**2) - p,
    }
