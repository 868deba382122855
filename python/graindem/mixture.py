"""Mixture-resolved micro–macro measurements of a packing of several species (thesis ch. 6).

The packing's particles belong to species a = 1..k (glass, rubber; by default one species per
first word of the material's name), N_a of them; its M contacts are of types {a, b}, unordered,
M_ab of each. The totals of :mod:`graindem.measure` split exactly over species and types:

- **partial coordination numbers**, counted from a's side:
  C_ab = (number of contact ends of a-particles that touch a b-particle) / N_a,
  i.e. C_ab = M_ab / N_a for a ≠ b and C_aa = 2 M_aa / N_a. Then C_a = Σ_b C_ab is the mean
  number of contacts of an a-particle, N_a C_ab = N_b C_ba (each a–b contact has one end on
  each side), and C = 2M/N = Σ_a (N_a/N) C_a. ``C_glass_rubber`` is the number of rubber
  neighbours of the average glass particle, ``C_rubber_glass`` the glass neighbours of the
  average rubber particle;
- the same without **rattlers** (C*_ab over the non-rattling particles and their contacts):
  particles with fewer than 4 contacts, removed recursively (:func:`graindem.measure.rattlers`),
  counted per species;
- **stress by contact type**, σ_ab = (1/V) Σ_{c ∈ ab} l^c ⊗ f^c (eq. 5.4 restricted to the
  type), so σ = Σ_types σ_ab and P = Σ_types P_ab, P_ab = tr σ_ab / 3: the share of the load
  each kind of contact carries;
- **fabric by contact type**, F_ab = (1/V) Σ_{c ∈ ab} (V_i + V_j) n^c ⊗ n^c (eq. 5.6 with each
  contact counted for both its particles), and **by particle species**,
  F_a = (1/V) Σ_{P ∈ a} V^P Σ_{c ∈ P} n^c ⊗ n^c; both sum to F, F_v = tr F;
- **volume fraction per species** ν_a = Σ_{P ∈ a} (4/3) π r_P³ / V, ν = Σ_a ν_a (eq. 5.1), its
  share of the solids φ_a = ν_a / ν, and the bulk density ρ_bulk = Σ_a ν_a ρ_a [kg/m³] when the
  species' densities are known.

:func:`mixture_row` flattens all of it into one row of scalars for a polars DataFrame, with keys
``<quantity>_<a>`` (species) and ``<quantity>_<a>_<b>`` (types, a before b in species order):
``N_glass``, ``nu_glass``, ``phi_glass``, ``C``, ``C_glass``, ``C_glass_rubber``,
``contacts_glass_rubber``, ``rattlers_glass``, ``rattler_fraction_glass``, ``Cstar_glass_rubber``,
``P_glass_rubber`` [Pa], ``Fv_glass_rubber``, ``Fv_glass``, ``fn_mean_glass_rubber`` [N],
``rho_bulk``. Ratios over a species with no particle (or a type with no contact) are NaN; sums
over it are 0. SI units throughout.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from itertools import combinations_with_replacement

import numpy as np

from graindem.measure import (
    RATTLER_CONTACTS,
    fabric_tensor,
    rattler_threshold,
    rattlers,
    stress_tensor,
)
from graindem.portable import dot, outer_sum, sphere_volumes
from graindem.simulation import Simulation

_LABEL = re.compile(r"[a-z0-9]+")


def species_label(material_name: str) -> str:
    """The default species of a material: the first word of its name, lower case, letters and
    digits only ('rubber 2' → 'rubber', 'glass (Table 5.1)' → 'glass')."""
    words = re.findall(r"[a-z0-9]+", material_name.lower())
    if not words:
        raise ValueError(f"species: material name {material_name!r} gives no species label; "
                         "pass the labels explicitly")
    return words[0]


def _check_labels(names: Sequence[str]) -> tuple[str, ...]:
    names = tuple(names)
    if not names:
        raise ValueError("names: needs at least one species")
    for k, s in enumerate(names):
        if not isinstance(s, str) or not _LABEL.fullmatch(s):
            raise ValueError(f"names[{k}]: = {s!r} must be lower-case letters and digits "
                             "(it becomes part of column names joined by '_')")
    if len(set(names)) != len(names):
        raise ValueError(f"names: = {names!r} has repeated species")
    return names


def _check_species(species, n: int, k: int) -> np.ndarray:
    s = np.asarray(species)
    if s.shape != (n,):
        raise ValueError(f"species: has shape {s.shape}, expected ({n},)")
    if n and s.dtype.kind not in "iu":
        raise ValueError("species: must hold integer species indices")
    s = s.astype(np.int64)
    bad = np.flatnonzero((s < 0) | (s >= k))
    if len(bad):
        raise ValueError(f"species[{bad[0]}]: = {s[bad[0]]} is not a species index (0..{k - 1})")
    return s


def _ends(contacts: Mapping, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
    i = np.asarray(contacts["i"], dtype=np.int64)
    j = np.asarray(contacts["j"], dtype=np.int64)
    return i, j, s[i], s[j]


def _subset(contacts: Mapping, mask: np.ndarray) -> dict:
    return {key: np.asarray(contacts[key])[mask] for key in ("i", "j", "branch", "force")}


def pair_types(k: int) -> list[tuple[int, int]]:
    """The unordered contact types (a, b), a ≤ b, of k species, in species order."""
    return list(combinations_with_replacement(range(k), 2))


def type_mask(contacts: Mapping, species: np.ndarray, a: int, b: int) -> np.ndarray:
    """Contacts of type {a, b}."""
    _, _, si, sj = _ends(contacts, species)
    return ((si == a) & (sj == b)) | ((si == b) & (sj == a))


def contact_counts(contacts: Mapping, species: np.ndarray, k: int) -> np.ndarray:
    """Z[a, b] = number of contact ends on a-particles whose other end is a b-particle (k×k):
    Z[a, b] = M_ab for a ≠ b, Z[a, a] = 2 M_aa; Σ Z = 2M."""
    _, _, si, sj = _ends(contacts, species)
    z = np.zeros((k, k), dtype=np.int64)
    np.add.at(z, (si, sj), 1)
    np.add.at(z, (sj, si), 1)
    return z


def partial_coordination(contacts: Mapping, species: np.ndarray, k: int) -> np.ndarray:
    """C[a, b] = Z[a, b] / N_a (see :func:`contact_counts`); rows of absent species are NaN."""
    n_a = np.bincount(species, minlength=k).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return contact_counts(contacts, species, k) / n_a[:, None]


def type_stress(contacts: Mapping, species: np.ndarray, k: int,
                volume: float) -> dict[tuple[int, int], np.ndarray]:
    """σ_ab = (1/V) Σ_{c ∈ ab} l^c ⊗ f^c [Pa] per contact type; Σ σ_ab = σ (eq. 5.4)."""
    return {(a, b): stress_tensor(_subset(contacts, type_mask(contacts, species, a, b)), volume)
            for a, b in pair_types(k)}


def type_fabric(contacts: Mapping, radius: np.ndarray, species: np.ndarray, k: int,
                volume: float) -> dict[tuple[int, int], np.ndarray]:
    """F_ab = (1/V) Σ_{c ∈ ab} (V_i + V_j) n^c ⊗ n^c per contact type; Σ F_ab = F (eq. 5.6)."""
    vp = sphere_volumes(radius)
    return {(a, b): fabric_tensor(_subset(contacts, type_mask(contacts, species, a, b)), vp,
                                  volume)
            for a, b in pair_types(k)}


def species_fabric(contacts: Mapping, radius: np.ndarray, species: np.ndarray, k: int,
                   volume: float) -> list[np.ndarray]:
    """F_a = (1/V) Σ_{P ∈ a} V^P Σ_{c ∈ P} n^c ⊗ n^c per particle species; Σ F_a = F (eq. 5.6)."""
    if not volume > 0:
        raise ValueError(f"volume: = {volume!r} must be > 0")
    i, j, si, sj = _ends(contacts, species)
    branch = np.asarray(contacts["branch"], dtype=float).reshape(-1, 3)
    vp = sphere_volumes(radius)
    if len(i) == 0:
        return [np.zeros((3, 3)) for _ in range(k)]
    n = branch / np.linalg.norm(branch, axis=1)[:, None]
    return [outer_sum(n * (vp[i] * (si == a) + vp[j] * (sj == a))[:, None], n) / volume
            for a in range(k)]


def species_volume_fraction(radius: np.ndarray, species: np.ndarray, k: int,
                            volume: float) -> np.ndarray:
    """ν_a = Σ_{P ∈ a} (4/3) π r_P³ / V (eq. 5.1 per species)."""
    if not volume > 0:
        raise ValueError(f"volume: = {volume!r} must be > 0")
    vp = sphere_volumes(radius)
    return np.bincount(species, weights=vp, minlength=k) / volume


def mixture_measurements(contacts: Mapping, radius, species, volume: float,
                         names: Sequence[str], *, densities: Sequence[float] | None = None,
                         min_contacts: int = RATTLER_CONTACTS) -> dict[str, float]:
    """All mixture-resolved measurements of one state as a flat dict (keys in the module doc).

    Args:
        contacts: the dict of :meth:`Simulation.contacts` (i, j, branch, force, normal_force).
        radius: (N,) radii [m].
        species: (N,) species index of each particle, into ``names``.
        volume: the box volume [m³].
        names: species labels (lower-case letters and digits), in the order of the keys.
        densities: ρ_a [kg/m³] per species, for ``rho_bulk``; without them it is left out.
        min_contacts: the rattler threshold (4 in three dimensions without friction, 2 with
            it: :func:`graindem.measure.rattler_threshold`).
    """
    names = _check_labels(names)
    k = len(names)
    radius = np.asarray(radius, dtype=float)
    n = len(radius)
    s = _check_species(species, n, k)
    if not volume > 0:
        raise ValueError(f"volume: = {volume!r} must be > 0")
    if densities is not None and len(densities) != k:
        raise ValueError(f"densities: has {len(densities)} values for {k} species")
    i, j, _, _ = _ends(contacts, s)
    n_a = np.bincount(s, minlength=k)
    nu_a = species_volume_fraction(radius, s, k, volume)
    row: dict[str, float] = {"N": n}
    for a, name in enumerate(names):
        row[f"N_{name}"] = int(n_a[a])
    row["nu"] = float(nu_a.sum())
    for a, name in enumerate(names):
        row[f"nu_{name}"] = float(nu_a[a])
        row[f"phi_{name}"] = float(nu_a[a] / nu_a.sum()) if nu_a.sum() > 0 else float("nan")
    if densities is not None:
        row["rho_bulk"] = dot(nu_a, densities)

    c = partial_coordination(contacts, s, k)
    z = contact_counts(contacts, s, k)
    row["C"] = 2.0 * len(i) / n
    for a, name in enumerate(names):
        row[f"C_{name}"] = float(np.sum(z[a]) / n_a[a]) if n_a[a] else float("nan")
    for a, na in enumerate(names):
        for b, nb in enumerate(names):
            row[f"C_{na}_{nb}"] = float(c[a, b])
    for a, b in pair_types(k):
        row[f"contacts_{names[a]}_{names[b]}"] = int(z[a, b] if a != b else z[a, a] // 2)

    rattler = rattlers(i, j, n, min_contacts)
    keep = ~(rattler[i] | rattler[j])
    mobile = np.bincount(s[~rattler], minlength=k)
    row["rattlers"] = int(rattler.sum())
    for a, name in enumerate(names):
        r_a = int(np.sum(rattler & (s == a)))
        row[f"rattlers_{name}"] = r_a
        row[f"rattler_fraction_{name}"] = float(r_a / n_a[a]) if n_a[a] else float("nan")
    z_star = contact_counts({"i": i[keep], "j": j[keep]}, s, k)
    row["Cstar"] = float(2.0 * keep.sum() / mobile.sum()) if mobile.sum() else float("nan")
    for a, na in enumerate(names):
        row[f"Cstar_{na}"] = float(z_star[a].sum() / mobile[a]) if mobile[a] else float("nan")
        for b, nb in enumerate(names):
            row[f"Cstar_{na}_{nb}"] = (float(z_star[a, b] / mobile[a]) if mobile[a]
                                       else float("nan"))

    sig = type_stress(contacts, s, k, volume)
    fab = type_fabric(contacts, radius, s, k, volume)
    fn = np.asarray(contacts["normal_force"], dtype=float)
    row["P"] = float(sum(np.trace(m) for m in sig.values()) / 3.0)
    for (a, b), m in sig.items():
        row[f"P_{names[a]}_{names[b]}"] = float(np.trace(m) / 3.0)
    row["Fv"] = float(sum(np.trace(m) for m in fab.values()))
    for (a, b), m in fab.items():
        row[f"Fv_{names[a]}_{names[b]}"] = float(np.trace(m))
    for a, m in enumerate(species_fabric(contacts, radius, s, k, volume)):
        row[f"Fv_{names[a]}"] = float(np.trace(m))
    for a, b in pair_types(k):
        sel = type_mask(contacts, s, a, b)
        row[f"fn_mean_{names[a]}_{names[b]}"] = float(fn[sel].mean()) if sel.any() \
            else float("nan")
    return row


def material_species(sim: Simulation, species: Sequence[str] | None = None,
                     names: Sequence[str] | None = None
                     ) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    """Species of the particles and materials of ``sim``: (species index of each particle,
    the species labels, species index of each material).

    ``species`` gives the label of each material of ``sim.materials`` (default
    :func:`species_label` of its name; materials with the same label form one species);
    ``names`` the species to report, in order (default: the labels in material order). A label
    in ``names`` that no material has gives a species with no particle, so that tables of pure
    and mixed samples share their columns."""
    labels = (tuple(species_label(m.name) for m in sim.materials) if species is None
              else tuple(species))
    if len(labels) != len(sim.materials):
        raise ValueError(f"species: has {len(labels)} labels for {len(sim.materials)} materials")
    names = _check_labels(tuple(dict.fromkeys(labels)) if names is None else names)
    for k, lab in enumerate(labels):
        if lab not in names:
            raise ValueError(f"species[{k}]: = {lab!r} is not one of names {names!r}")
    per_material = np.array([names.index(lab) for lab in labels], dtype=np.int64)
    return per_material[np.asarray(sim.material, dtype=np.int64)], names, per_material


def mixture_row(sim: Simulation, *, species: Sequence[str] | None = None,
                names: Sequence[str] | None = None,
                min_contacts: int | None = None) -> dict[str, float]:
    """:func:`mixture_measurements` of the current state of a periodic ``sim``, with the
    species of :func:`material_species` and ``rho_bulk`` from the materials' densities
    (materials merged into one species must share their density). ``min_contacts`` is the
    rattler threshold; by default :func:`graindem.measure.rattler_threshold` (4, d + 1,
    without friction; 2 with it).

    >>> row = mixture_row(sim)                                      # doctest: +SKIP
    >>> row["C_glass_rubber"], row["P_glass_glass"] / row["P"]      # doctest: +SKIP
    """
    volume = sim.volume
    if volume is None:
        raise ValueError("sim: mixture measurements need a periodic box")
    s, names, per_material = material_species(sim, species, names)
    densities = [0.0] * len(names)
    seen: dict[int, float] = {}
    for m, k in zip(sim.materials, per_material.tolist(), strict=True):
        if k in seen and seen[k] != m.density:
            raise ValueError(f"species: materials of species {names[k]!r} have different "
                             f"densities ({seen[k]} and {m.density} kg/m³)")
        seen[k] = densities[k] = m.density
    if min_contacts is None:
        min_contacts = rattler_threshold(sim)
    return mixture_measurements(sim.contacts(), sim.radius, s, volume, names,
                                densities=densities, min_contacts=min_contacts)
