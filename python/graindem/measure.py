"""Micro–macro measurements of a packing (thesis §5.2), as pure functions.

Each function takes plain arrays — the contacts dict of :meth:`Simulation.contacts` (i, j,
overlap, normal_force, branch, force), radii, masses, velocities, the box volume — so it can be
tested on hand-made contacts; :func:`measure` gathers them all from a
:class:`~graindem.Simulation` into a :class:`Measurement`. SI units throughout.

- stress σ = (1/V) Σ_c l^c ⊗ f^c (eq. 5.4), l^c = x_i − x_j with the minimum image and f^c the
  force on i, compression positive; the kinetic part (1/V) Σ_p m_p v_p ⊗ v_p (velocities relative
  to the affine field) is optional; P = tr σ / 3 (eq. 5.5);
- deviatoric ratio q/P with q = sqrt(3/2 s:s), s = σ − P I (q = σ₁ − σ₃ in a triaxial state);
- fabric F = (1/V) Σ_P V^P Σ_{c∈P} n^c ⊗ n^c (eq. 5.6), each contact counted once for each of
  its two particles with that particle's volume; F_v = tr F (eq. 5.7), which the thesis relates to
  F_v = g₃ ν C with g₃ ≈ 1.22 for W = 3;
- coordination number C = 2M/N for M contacts among N particles, and C* = 2M*/N* without
  rattlers: particles with fewer than 4 contacts (d + 1 in three dimensions, the fewest that can
  hold a frictionless sphere in equilibrium), or fewer than 2 when the scene has friction (a
  sphere with one contact carries no force at equilibrium; two opposite frictional contacts can
  hold it), are removed, their contacts with them, and the test repeated until no particle is
  removed. The engine (``rattlers.rs``) finds them for :func:`measure` and the linear
  response;
- volume fraction ν = Σ 4/3 π r³ / V (eq. 5.1);
- the normal stiffness df_n/dδ of each contact (linear k, Hertz (3/2) k_H δ^½);
- energies (kinetic, elastic), largest and mean overlap, contact count, and the unbalanced-force
  ratio max_i |F_i| / ⟨|f_n|⟩ used by the relaxation criteria;
- the *dissipating* kinetic energy: all translational kinetic energy and the rotational energy of
  particles with at least one contact. A sphere without contacts keeps its spin for ever
  (background damping acts on translation), so its spin is left out of relaxation criteria.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from graindem.materials import pair_parameters
from graindem.portable import frobenius, outer_sum, sphere_volumes
from graindem.simulation import Simulation

RATTLER_CONTACTS = 4
"""Without friction, a particle with fewer contacts than this is a rattler (d + 1 in three
dimensions)."""
FRICTIONAL_RATTLER_CONTACTS = 2
"""With friction (a tangential law), a particle with fewer contacts than this is a rattler."""


# ---- tensors ---------------------------------------------------------------------------------


def stress_tensor(contacts: dict, volume: float) -> np.ndarray:
    """σ = (1/V) Σ_c l^c ⊗ f^c [Pa] (eq. 5.4), compression positive; l = x_i − x_j, f on i."""
    if not volume > 0:
        raise ValueError(f"volume: = {volume!r} must be > 0")
    branch = np.asarray(contacts["branch"], dtype=float).reshape(-1, 3)
    force = np.asarray(contacts["force"], dtype=float).reshape(-1, 3)
    return outer_sum(branch, force) / volume


def kinetic_stress(mass: np.ndarray, velocity: np.ndarray, volume: float) -> np.ndarray:
    """(1/V) Σ_p m_p v_p ⊗ v_p [Pa], v relative to the affine field."""
    v = np.asarray(velocity, dtype=float)
    return outer_sum(v * np.asarray(mass, dtype=float)[:, None], v) / volume


def pressure(stress: np.ndarray) -> float:
    """P = tr σ / 3 (eq. 5.5)."""
    return float(np.trace(stress) / 3.0)


def deviatoric_ratio(stress: np.ndarray) -> float:
    """q/P with q = sqrt(3/2 s:s), s the deviator of the symmetric part of σ; NaN at P = 0."""
    sym = 0.5 * (stress + stress.T)
    p = pressure(sym)
    s = sym - p * np.eye(3)
    q = float(np.sqrt(1.5 * np.sum(s * s)))
    return q / p if p != 0 else float("nan")


def asymmetry(stress: np.ndarray) -> float:
    """|σ − σᵀ| / |σ| (Frobenius norms); zero at equilibrium (torque balance)."""
    norm = frobenius(stress)
    return frobenius(stress - stress.T) / norm if norm > 0 else 0.0


def fabric_tensor(contacts: dict, particle_volumes: np.ndarray, volume: float) -> np.ndarray:
    """F = (1/V) Σ_P V^P Σ_{c∈P} n^c ⊗ n^c (eq. 5.6), dimensionless; V^P [m³] from
    :func:`graindem.portable.sphere_volumes`."""
    i = np.asarray(contacts["i"], dtype=np.int64)
    j = np.asarray(contacts["j"], dtype=np.int64)
    branch = np.asarray(contacts["branch"], dtype=float).reshape(-1, 3)
    if len(i) == 0:
        return np.zeros((3, 3))
    n = branch / np.linalg.norm(branch, axis=1)[:, None]
    vp = np.asarray(particle_volumes, dtype=float)
    w = vp[i] + vp[j]
    return outer_sum(n * w[:, None], n) / volume


# ---- contact network ------------------------------------------------------------------------


def contact_numbers(i: np.ndarray, j: np.ndarray, n: int) -> np.ndarray:
    """Contacts per particle."""
    return np.bincount(np.asarray(i, dtype=np.int64), minlength=n) + np.bincount(
        np.asarray(j, dtype=np.int64), minlength=n)


def rattlers(i: np.ndarray, j: np.ndarray, n: int,
             min_contacts: int = RATTLER_CONTACTS) -> np.ndarray:
    """Boolean mask of rattlers: particles left with fewer than ``min_contacts`` contacts when
    rattlers and their contacts are removed recursively."""
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    rattler = np.zeros(n, dtype=bool)
    while True:
        keep = ~(rattler[i] | rattler[j])
        z = contact_numbers(i[keep], j[keep], n)
        new = (z < min_contacts) & ~rattler
        if not new.any():
            return rattler
        rattler |= new


def rattler_threshold(sim: Simulation) -> int:
    """The fewest contacts that hold a sphere of ``sim``: :data:`FRICTIONAL_RATTLER_CONTACTS`
    when its contacts can carry tangential forces (:attr:`Simulation.frictional`),
    :data:`RATTLER_CONTACTS` otherwise."""
    return FRICTIONAL_RATTLER_CONTACTS if sim.frictional else RATTLER_CONTACTS


def coordination(i: np.ndarray, j: np.ndarray, n: int) -> float:
    """C = 2M/N."""
    return 2.0 * len(i) / n


def nonrattler_coordination(i: np.ndarray, j: np.ndarray, n: int,
                            min_contacts: int = RATTLER_CONTACTS) -> tuple[float, float]:
    """(C*, rattler fraction): C* = 2M*/N* over the particles that are not rattlers (0 when all
    are rattlers)."""
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    r = rattlers(i, j, n, min_contacts)
    return _without_rattlers(r, int((~(r[i] | r[j])).sum()))


def _without_rattlers(rattler: np.ndarray, kept_contacts: int) -> tuple[float, float]:
    """(C*, rattler fraction) of a rattler mask and the number of contacts between the others."""
    mobile = len(rattler) - int(rattler.sum())
    c = 2.0 * kept_contacts / mobile if mobile else 0.0
    return c, float(rattler.mean())


def volume_fraction(particle_volumes: np.ndarray, volume: float) -> float:
    """ν = Σ V^P / V (eq. 5.1), V^P = 4/3 π r³ [m³] from
    :func:`graindem.portable.sphere_volumes`."""
    return float(np.sum(particle_volumes) / volume)


def unbalanced_force_ratio(force: np.ndarray, contacts: dict) -> float:
    """max_i |F_i| / ⟨|f_n|⟩ over contacts; inf when there is a force but no contact."""
    fn = np.abs(np.asarray(contacts["normal_force"], dtype=float))
    return _force_ratio(_largest_force(force), float(fn.mean()) if len(fn) else 0.0)


def _largest_force(force: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(force, axis=1))) if len(force) else 0.0


def _force_ratio(largest: float, mean_abs_normal_force: float) -> float:
    if mean_abs_normal_force == 0:
        return 0.0 if largest == 0 else float("inf")
    return largest / mean_abs_normal_force


def contact_stiffness(sim: Simulation) -> np.ndarray:
    """Normal stiffness df_n/dδ of each current contact [N/m]: k (linear law) or
    (3/2) E* sqrt(d_eff) δ^½ (Hertz, eq. 3.12 with d_eff = 4 r_i r_j/(r_i + r_j))."""
    c = sim.contacts()
    if sim.law is None or len(c["i"]) == 0:
        return np.zeros(len(c["i"]))
    k = _of_pairs(sim, c, lambda p: p["stiffness"])
    if sim.law == "hertz":
        r = sim.radius
        ri, rj = r[c["i"]], r[c["j"]]
        k = 1.5 * k * np.sqrt(4.0 * ri * rj / (ri + rj)) * np.sqrt(c["overlap"])
    return k


def _of_pairs(sim: Simulation, c: dict, value) -> np.ndarray:
    """``value`` of the SI pair parameters (:func:`graindem.materials.pair_parameters`) of each
    contact in ``c``."""
    mats, n = sim.material, len(sim.materials)
    table = np.array([[value(pair_parameters(sim.materials[a], sim.materials[b], sim.law))
                       for b in range(n)] for a in range(n)])
    return table[mats[c["i"]], mats[c["j"]]]


def tangential_stiffness(sim: Simulation) -> np.ndarray:
    """Tangential spring stiffness k_t of each current contact [N/m]: the pair's k_t (linear
    law, §3.2.4) or k_t sqrt(d_eff δ/4) (Mindlin, k_t of the pair in Pa); 0 for a pair with
    μ_s = 0, which slides at any tangential increment, and without a tangential law."""
    c = sim.contacts()
    if sim.law is None or sim.tangential == "none" or len(c["i"]) == 0:
        return np.zeros(len(c["i"]))
    kt = _of_pairs(sim, c, lambda p: p["tangential_stiffness"] if p["friction_static"] > 0
                   else 0.0)
    if sim.tangential == "mindlin":
        r = sim.radius
        ri, rj = r[c["i"]], r[c["j"]]
        kt = kt * np.sqrt(ri * rj / (ri + rj) * c["overlap"])
    return kt


# ---- the bundle ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Measurement:
    """The state variables of a packing at one instant (SI).

    ``stress`` and ``fabric`` are 3×3 tuples of rows; :meth:`as_row` flattens everything into
    one row of scalars for a polars DataFrame."""

    time: float
    step: int
    volume_fraction: float
    pressure: float
    stress: tuple[tuple[float, ...], ...]
    deviatoric_ratio: float
    stress_asymmetry: float
    fabric: tuple[tuple[float, ...], ...]
    fabric_trace: float
    coordination: float
    coordination_nonrattler: float
    rattler_fraction: float
    contact_count: int
    kinetic_energy: float
    dissipating_kinetic_energy: float
    elastic_energy: float
    max_overlap: float
    mean_overlap: float
    mean_normal_force: float
    max_unbalanced_force: float
    unbalanced_force_ratio: float
    mean_radius: float

    def as_row(self) -> dict[str, float]:
        """A flat dict: the scalars, σ components ``stress_xx`` … and F components
        ``fabric_xx`` … (upper triangle)."""
        row = {k: v for k, v in asdict(self).items() if k not in ("stress", "fabric")}
        axes = "xyz"
        for a in range(3):
            for b in range(a, 3):
                row[f"stress_{axes[a]}{axes[b]}"] = self.stress[a][b]
                row[f"fabric_{axes[a]}{axes[b]}"] = self.fabric[a][b]
        return row


@dataclass(frozen=True)
class Balance:
    """What a relaxation criterion reads (:func:`graindem.protocols.relax.criterion_value`),
    the same values under the same names as in :class:`Measurement`, at a fraction of its cost
    (no stress, fabric or rattlers): a relaxation checks it every few hundred steps."""

    contact_count: int
    dissipating_kinetic_energy: float
    elastic_energy: float
    max_unbalanced_force: float
    unbalanced_force_ratio: float


def balance(sim: Simulation) -> Balance:
    """The :class:`Balance` of ``sim`` at its current state."""
    return _balance(sim, sim.contact_sums(), sim.energies(), sim.force)


def _balance(sim: Simulation, sums: dict, e: dict, force: np.ndarray) -> Balance:
    largest = _largest_force(force)
    return Balance(
        contact_count=sums["count"],
        dissipating_kinetic_energy=e["kinetic_translational"]
        + _spin_energy_in_contact(sim, sums["contact_numbers"] > 0),
        elastic_energy=e["elastic_normal"] + e["elastic_tangential"],
        max_unbalanced_force=largest,
        unbalanced_force_ratio=_force_ratio(largest, sums["mean_abs_normal_force"]),
    )


def _spin_energy_in_contact(sim: Simulation, touching: np.ndarray) -> float:
    """Σ ½ I ω² over the ``touching`` particles (at least one contact) [J]."""
    w = sim.angular_velocity
    if not np.any(w):
        return 0.0
    inertia = sim.inertia
    return float(0.5 * np.sum(inertia[touching] * np.einsum("ij,ij->i", w, w)[touching]))


def _tuple(m: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(x) for x in row) for row in m)


def measure(sim: Simulation, *, kinetic_stress_part: bool = False) -> Measurement:
    """All measurements of a periodic ``sim`` at its current state. The sums over contacts are
    taken in the engine (:meth:`Simulation.contact_sums`, the same bits as the functions above
    give on :meth:`Simulation.contacts`), so a measurement exports no per-contact array."""
    volume = sim.volume
    if volume is None:
        raise ValueError("sim: measurements need a periodic box")
    radius = sim.radius
    particle_volumes = sphere_volumes(radius)
    sums = sim.contact_sums(particle_volumes)
    sigma = sums["branch_force"] / volume
    if kinetic_stress_part:
        sigma = sigma + kinetic_stress(sim.mass, sim.velocity, volume)
    fab = sums["fabric"] / volume
    c_star, rattler_fraction = _without_rattlers(*sim.rattlers(rattler_threshold(sim)))
    e = sim.energies()
    b = _balance(sim, sums, e, sim.force)
    return Measurement(
        time=sim.time,
        step=sim.step,
        volume_fraction=volume_fraction(particle_volumes, volume),
        pressure=pressure(sigma),
        stress=_tuple(sigma),
        deviatoric_ratio=deviatoric_ratio(sigma),
        stress_asymmetry=asymmetry(sigma),
        fabric=_tuple(fab),
        fabric_trace=float(np.trace(fab)),
        coordination=2.0 * b.contact_count / sim.n,
        coordination_nonrattler=c_star,
        rattler_fraction=rattler_fraction,
        contact_count=b.contact_count,
        kinetic_energy=e["kinetic_translational"] + e["kinetic_rotational"],
        dissipating_kinetic_energy=b.dissipating_kinetic_energy,
        elastic_energy=b.elastic_energy,
        max_overlap=sums["max_overlap"],
        mean_overlap=sums["mean_overlap"],
        mean_normal_force=sums["mean_normal_force"],
        max_unbalanced_force=b.max_unbalanced_force,
        unbalanced_force_ratio=b.unbalanced_force_ratio,
        mean_radius=float(radius.mean()),
    )
