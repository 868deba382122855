"""Mixture-resolved measurements (graindem.mixture) on configurations counted by hand, and the
sum rules that tie the partial quantities to the totals of graindem.measure.

Sums of the same floating-point terms in another order differ by rounding only: relative 1e-12
covers the ~100 terms summed here (each addition rounds at 1.1e-16).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import graindem as g
from graindem.materials import Material, pair_parameters
from graindem.measure import fabric_tensor, nonrattler_coordination, stress_tensor
from graindem.mixture import (
    material_species,
    mixture_measurements,
    mixture_row,
    species_fabric,
    species_label,
    type_fabric,
    type_stress,
)
from graindem.portable import sphere_volumes

MM = 1e-3
GLASS = Material("glass", density=2540.0, stiffness=1e8, damping=0.0)
RUBBER = Material("rubber soft", density=1270.0, stiffness=1e6, damping=0.0)


def hand_built() -> g.Simulation:
    """Seven spheres in a periodic box of 10 mm (glass r = 1 mm, rubber r = 1.2 mm), at rest,
    with five contacts placed by hand (overlap δ, centre distance |l|, in mm):

    - glass 0 – rubber 1 along x: |l| = 2.1, δ = 0.1
    - glass 0 – glass 2 along x through the periodic boundary (x = 1 and 9.5): |l| = 1.5, δ = 0.5
    - glass 0 – rubber 3 along y: |l| = 2.1, δ = 0.1
    - rubber 3 – rubber 4 along y: |l| = 2.2, δ = 0.2
    - rubber 1 – rubber 6 along z: |l| = 2.3, δ = 0.1
    - glass 5 touches nothing.
    """
    position = np.array([[1.0, 5.0, 5.0], [3.1, 5.0, 5.0], [9.5, 5.0, 5.0], [1.0, 7.1, 5.0],
                         [1.0, 9.3, 5.0], [5.0, 2.0, 2.0], [3.1, 5.0, 7.3]]) * MM
    material = np.array([0, 1, 0, 1, 1, 0, 1])
    radius = np.where(material == 0, 1.0, 1.2) * MM
    return g.Simulation(radius=radius, position=position, materials=[GLASS, RUBBER],
                        material=material, law="linear", dt=1e-8, box=[10 * MM] * 3,
                        units=g.SI)


def test_species_labels_from_material_names():
    assert species_label("rubber 2") == "rubber"
    assert species_label("glass (Table 5.1)") == "glass"
    sim = hand_built()
    s, names, per_material = material_species(sim)
    assert names == ("glass", "rubber")
    assert s.tolist() == [0, 1, 0, 1, 1, 0, 1]
    assert per_material.tolist() == [0, 1]


def test_hand_built_counts():
    row = mixture_row(hand_built())
    assert (row["N"], row["N_glass"], row["N_rubber"]) == (7, 3, 4)
    assert (row["contacts_glass_glass"], row["contacts_glass_rubber"],
            row["contacts_rubber_rubber"]) == (1, 2, 2)
    # contact ends: glass–glass 2 (both ends of 0–2), glass→rubber 2 (0–1, 0–3),
    # rubber→glass 2, rubber–rubber 4 (both ends of 3–4 and 1–6)
    assert row["C_glass_glass"] == pytest.approx(2 / 3, rel=1e-15)
    assert row["C_glass_rubber"] == pytest.approx(2 / 3, rel=1e-15)
    assert row["C_rubber_glass"] == pytest.approx(2 / 4, rel=1e-15)
    assert row["C_rubber_rubber"] == pytest.approx(4 / 4, rel=1e-15)
    assert row["C_glass"] == pytest.approx(4 / 3, rel=1e-15)
    assert row["C_rubber"] == pytest.approx(6 / 4, rel=1e-15)
    assert row["C"] == pytest.approx(10 / 7, rel=1e-15)
    # nobody has 4 contacts: every particle is a rattler, C* is undefined
    assert (row["rattlers"], row["rattlers_glass"], row["rattlers_rubber"]) == (7, 3, 4)
    assert row["rattler_fraction_rubber"] == 1.0
    assert math.isnan(row["Cstar"]) and math.isnan(row["Cstar_glass_rubber"])


def test_hand_built_stress_by_contact_type():
    # at rest with no damping f = k_ab δ n, l ∥ n: l ⊗ f = |l| k_ab δ n ⊗ n and
    # P_ab = (1/3V) Σ_{c ∈ ab} |l| k_ab δ
    sim = hand_built()
    row = mixture_row(sim)
    v = (10 * MM) ** 3
    k = {(a.name, b.name): pair_parameters(a, b, "linear")["stiffness"]
         for a, b in ((GLASS, GLASS), (GLASS, RUBBER), (RUBBER, RUBBER))}
    k_gg, k_gr, k_rr = k[("glass", "glass")], k[("glass", "rubber soft")], \
        k[("rubber soft", "rubber soft")]
    p_gg = 1.5 * MM * k_gg * 0.5 * MM / (3 * v)
    p_gr = 2 * 2.1 * MM * k_gr * 0.1 * MM / (3 * v)
    p_rr = (2.2 * MM * 0.2 * MM + 2.3 * MM * 0.1 * MM) * k_rr / (3 * v)
    assert row["P_glass_glass"] == pytest.approx(p_gg, rel=1e-12)
    assert row["P_glass_rubber"] == pytest.approx(p_gr, rel=1e-12)
    assert row["P_rubber_rubber"] == pytest.approx(p_rr, rel=1e-12)
    assert row["P"] == pytest.approx(sim.pressure(), rel=1e-12)
    assert row["fn_mean_glass_rubber"] == pytest.approx(k_gr * 0.1 * MM, rel=1e-12)
    assert row["fn_mean_rubber_rubber"] == pytest.approx(k_rr * 0.15 * MM, rel=1e-12)


def test_hand_built_fabric_and_volume_fractions():
    sim = hand_built()
    row = mixture_row(sim)
    v = (10 * MM) ** 3
    vg, vr = 4 / 3 * math.pi * (1.0 * MM) ** 3, 4 / 3 * math.pi * (1.2 * MM) ** 3
    # each contact contributes (V_i + V_j) tr(n ⊗ n) = V_i + V_j
    assert row["Fv_glass_glass"] == pytest.approx(2 * vg / v, rel=1e-12)
    assert row["Fv_glass_rubber"] == pytest.approx(2 * (vg + vr) / v, rel=1e-12)
    assert row["Fv_rubber_rubber"] == pytest.approx(4 * vr / v, rel=1e-12)
    # by particle: 4 contact ends on glass, 6 on rubber
    assert row["Fv_glass"] == pytest.approx(4 * vg / v, rel=1e-12)
    assert row["Fv_rubber"] == pytest.approx(6 * vr / v, rel=1e-12)
    assert row["nu_glass"] == pytest.approx(3 * vg / v, rel=1e-12)
    assert row["nu_rubber"] == pytest.approx(4 * vr / v, rel=1e-12)
    assert row["phi_glass"] == pytest.approx(3 * vg / (3 * vg + 4 * vr), rel=1e-12)
    assert row["rho_bulk"] == pytest.approx(np.sum(sim.mass) / v, rel=1e-12)


def contacts_from(pairs, n, rng):
    """A contacts dict for the given (i, j) pairs with random branch and force vectors."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    branch = rng.normal(size=(len(pairs), 3)) * MM
    force = rng.normal(size=(len(pairs), 3))
    return {"i": pairs[:, 0], "j": pairs[:, 1], "branch": branch, "force": force,
            "normal_force": np.abs(force[:, 0])}


def test_rattlers_removed_recursively_per_species():
    # 0–4 all touch one another (K5, 4 contacts each): the rigid core. 5 touches 0, 1, 6
    # (3 contacts: a rattler at once); 6 touches 0, 1, 2, 5 (4 contacts, but only 3 once 5 is
    # gone: a rattler at the second pass); 7 touches nothing.
    core = [(a, b) for a in range(5) for b in range(a + 1, 5)]
    pairs = core + [(5, 0), (5, 1), (6, 0), (6, 1), (6, 2), (6, 5)]
    species = np.array([0, 0, 0, 1, 1, 1, 0, 1])  # glass 0, 1, 2, 6; rubber 3, 4, 5, 7
    c = contacts_from(pairs, 8, np.random.default_rng(0))
    row = mixture_measurements(c, np.full(8, MM), species, 1e-6, ("glass", "rubber"))
    assert (row["rattlers"], row["rattlers_glass"], row["rattlers_rubber"]) == (3, 1, 2)
    assert row["rattler_fraction_glass"] == pytest.approx(1 / 4)
    # the core: glass 0, 1, 2 each touch 2 glass and 2 rubber; rubber 3, 4 touch 3 glass, 1 rubber
    assert row["Cstar_glass_glass"] == 2.0 and row["Cstar_glass_rubber"] == 2.0
    assert row["Cstar_rubber_glass"] == 3.0 and row["Cstar_rubber_rubber"] == 1.0
    assert row["Cstar"] == 4.0 and row["Cstar_glass"] == 4.0 and row["Cstar_rubber"] == 4.0
    assert row["Cstar"] == nonrattler_coordination(c["i"], c["j"], 8)[0]
    # with rattlers, over all 4 glass and 4 rubber particles: glass–glass pairs 0–1, 0–2, 1–2,
    # 6–0, 6–1, 6–2 (12 ends); glass–rubber pairs {0,1,2}×{3,4}, 5–0, 5–1, 6–5 (9); 3–4 (2 ends)
    assert row["C_glass_glass"] == 12 / 4
    assert row["C_glass_rubber"] == 9 / 4 and row["C_rubber_glass"] == 9 / 4
    assert row["C_rubber_rubber"] == 2 / 4


def test_sum_rules_on_a_random_three_species_packing():
    # 300 spheres at random in a periodic box at ν = 0.5 (Hertz, glass and two rubbers as three
    # species): no dynamics needed, the contacts of the configuration suffice
    rng = np.random.default_rng(1)
    n = 300
    r = rng.uniform(0.5, 1.5, n) * MM
    side = (np.sum(4 / 3 * np.pi * r**3) / 0.5) ** (1 / 3)
    sim = g.Simulation(radius=r, position=rng.uniform(0, side, (n, 3)),
                       materials=[g.GLASS, g.RUBBER_1, g.RUBBER_2],
                       material=rng.integers(0, 3, n), law="hertz", dt=1e-9,
                       box=[side] * 3, units=g.SI, max_overlap_fraction=10.0)
    names = ("glass", "soft", "stiff")
    row = mixture_row(sim, species=names)
    c = sim.contacts()
    assert len(c["i"]) > 300
    pairs = [(a, b) for ia, a in enumerate(names) for b in names[ia:]]
    # counts
    assert sum(row[f"N_{a}"] for a in names) == n
    assert sum(row[f"contacts_{a}_{b}"] for a, b in pairs) == len(c["i"])
    assert sum(row[f"rattlers_{a}"] for a in names) == row["rattlers"]
    for a in names:
        assert row[f"C_{a}"] == pytest.approx(sum(row[f"C_{a}_{b}"] for b in names), rel=1e-12)
        for b in names:   # one end on each side: N_a C_ab = N_b C_ba (= M_ab, an integer)
            assert row[f"N_{a}"] * row[f"C_{a}_{b}"] == pytest.approx(
                row[f"N_{b}"] * row[f"C_{b}_{a}"], rel=1e-12)
    assert row["C"] == pytest.approx(sum(row[f"N_{a}"] * row[f"C_{a}"] for a in names) / n,
                                     rel=1e-12)
    mobile = {a: row[f"N_{a}"] - row[f"rattlers_{a}"] for a in names}
    assert row["Cstar"] == pytest.approx(
        sum(mobile[a] * row[f"Cstar_{a}"] for a in names) / sum(mobile.values()), rel=1e-12)
    assert row["Cstar"] == pytest.approx(nonrattler_coordination(c["i"], c["j"], n)[0],
                                         rel=1e-12)
    # stress, fabric, volume fraction
    assert row["P"] == pytest.approx(sim.pressure(), rel=1e-12)
    assert sum(row[f"P_{a}_{b}"] for a, b in pairs) == pytest.approx(row["P"], rel=1e-12)
    fv = np.trace(fabric_tensor(c, sphere_volumes(sim.radius), sim.volume))
    assert row["Fv"] == pytest.approx(fv, rel=1e-12)
    assert sum(row[f"Fv_{a}_{b}"] for a, b in pairs) == pytest.approx(fv, rel=1e-12)
    assert sum(row[f"Fv_{a}"] for a in names) == pytest.approx(fv, rel=1e-12)
    assert sum(row[f"nu_{a}"] for a in names) == pytest.approx(sim.volume_fraction(), rel=1e-12)
    assert sum(row[f"phi_{a}"] for a in names) == pytest.approx(1.0, rel=1e-12)


def test_tensor_sum_rules_exact_to_rounding():
    # the split of the full tensors (not only their traces), on random contact vectors
    rng = np.random.default_rng(2)
    n, k = 60, 3
    pairs = rng.choice(n, size=(200, 2), replace=True)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    c = contacts_from(pairs, n, rng)
    s = rng.integers(0, k, n)
    radius = rng.uniform(0.5, 1.5, n) * MM
    sigma = stress_tensor(c, 1e-5)
    fab = fabric_tensor(c, sphere_volumes(radius), 1e-5)
    np.testing.assert_allclose(sum(type_stress(c, s, k, 1e-5).values()), sigma,
                               rtol=1e-12, atol=1e-12 * np.abs(sigma).max())
    np.testing.assert_allclose(sum(type_fabric(c, radius, s, k, 1e-5).values()), fab,
                               rtol=1e-12, atol=1e-12 * np.abs(fab).max())
    np.testing.assert_allclose(sum(species_fabric(c, radius, s, k, 1e-5)), fab,
                               rtol=1e-12, atol=1e-12 * np.abs(fab).max())


def test_absent_species_keeps_the_columns():
    sim = g.Simulation(radius=[MM, MM], position=[[1 * MM, 5 * MM, 5 * MM],
                                                  [2.9 * MM, 5 * MM, 5 * MM]],
                       materials=[GLASS], law="linear", dt=1e-8, box=[10 * MM] * 3,
                       units=g.SI)
    row = mixture_row(sim, names=("glass", "rubber"))
    assert row["N_rubber"] == 0 and row["nu_rubber"] == 0.0
    assert row["contacts_glass_rubber"] == 0 and row["P_glass_rubber"] == 0.0
    assert math.isnan(row["C_rubber_glass"]) and math.isnan(row["fn_mean_glass_rubber"])
    assert row["C_glass_glass"] == 1.0
    assert set(row) == set(mixture_row(hand_built()))


@pytest.mark.parametrize(("kwargs", "field"), [
    (dict(names=("Glass", "rubber")), r"names\[0\]"),
    (dict(names=("glass", "glass")), "names:"),
    (dict(names=("glass", "rubber"), species=[0, 5]), r"species\[1\]"),
    (dict(names=("glass", "rubber"), species=[0]), "species:"),
    (dict(names=("glass", "rubber"), volume=0.0), "volume"),
    (dict(names=("glass", "rubber"), densities=[1.0]), "densities"),
])
def test_bad_input_names_the_field(kwargs, field):
    args = dict(contacts=contacts_from([(0, 1)], 2, np.random.default_rng(0)),
                radius=[MM, MM], species=[0, 1], volume=1e-6)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        mixture_measurements(**args)


def test_species_of_materials_bad_input():
    sim = hand_built()
    with pytest.raises(ValueError, match="species:"):
        mixture_row(sim, species=("glass",))
    with pytest.raises(ValueError, match=r"species\[1\]"):
        mixture_row(sim, species=("glass", "rubber"), names=("glass",))
    two_densities = g.Simulation(radius=[MM, MM], position=[[1 * MM] * 3, [5 * MM] * 3],
                                 materials=[GLASS, Material("glass 2", density=2000.0,
                                                            stiffness=1e8, damping=0.0)],
                                 material=[0, 1], law="linear", dt=1e-8, box=[10 * MM] * 3,
                                 units=g.SI)
    with pytest.raises(ValueError, match="different densities"):
        mixture_row(two_densities)


def test_rattler_threshold_is_a_parameter():
    # with a threshold of 1 contact only the isolated glass 5 rattles: C* = 2·5/6 over the rest
    row = mixture_row(hand_built(), min_contacts=1)
    assert (row["rattlers_glass"], row["rattlers_rubber"]) == (1, 0)
    assert row["Cstar"] == pytest.approx(10 / 6, rel=1e-15)
    assert row["Cstar_glass_glass"] == pytest.approx(2 / 2, rel=1e-15)
