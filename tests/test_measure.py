"""Micro–macro measurements (thesis §5.2) against hand-made networks, exact lattice sums and the
engine's own stress.

Tolerances: sums of a few thousand terms in double precision agree to ~1e-12 relative; exact
identities are tested at that level.
"""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from graindem import LINEAR_GLASS
from graindem.measure import (
    balance,
    coordination,
    deviatoric_ratio,
    fabric_tensor,
    kinetic_stress,
    measure,
    nonrattler_coordination,
    rattler_threshold,
    rattlers,
    stress_tensor,
    unbalanced_force_ratio,
    volume_fraction,
)
from graindem.packing import fcc_crystal, random_sample
from graindem.portable import sphere_volumes
from graindem.protocols.base import Phase, run_phase


@pytest.fixture(scope="module")
def dense():
    """A 500-sphere W = 3 packing squeezed to ν = 0.72 in 3000 steps (still moving)."""
    s = random_sample(500, mean_radius=1e-3, polydispersity=3,
                      materials=[LINEAR_GLASS.replace(friction=0.3)], seed=21)
    sim = s.simulation(law="linear", dt=1e-8, background_damping=0.1)
    run_phase(sim, Phase("compress", 3000, volume_fraction=0.72))
    return sim


def test_stress_of_one_contact_is_branch_times_force_over_volume():
    c = {"i": np.array([0]), "j": np.array([1]), "branch": np.array([[1.9e-3, 0.0, 0.0]]),
         "force": np.array([[50.0, 2.0, 0.0]]), "normal_force": np.array([50.0]),
         "overlap": np.array([1e-4])}
    sigma = stress_tensor(c, 1e-6)
    expected = np.zeros((3, 3))
    expected[0, 0], expected[0, 1] = 1.9e-3 * 50.0 / 1e-6, 1.9e-3 * 2.0 / 1e-6
    assert np.allclose(sigma, expected, rtol=1e-15, atol=0)


def test_stress_matches_the_engine_and_kinetic_part_is_sum_of_m_v_v(dense):
    c = dense.contacts()
    v = dense.volume
    assert np.allclose(stress_tensor(c, v), dense.stress(), rtol=1e-12, atol=0)
    kin = kinetic_stress(dense.mass, dense.velocity, v)
    assert np.allclose(kin, dense.stress(kinetic=True) - dense.stress(),
                       rtol=1e-9, atol=1e-12 * np.abs(dense.stress()).max())
    # tr of the kinetic stress is 2 E_kin,trans / V.
    assert np.trace(kin) == pytest.approx(2 * dense.energies()["kinetic_translational"] / v,
                                          rel=1e-12)


def test_antisymmetric_stress_is_the_torque_balance(dense):
    """Σ_c l × f = −Σ_c δ n × f − Σ_i τ_i holds at every instant when the lever arm is the full
    radius (l = (r_i + r_j − δ) n, τ_i = Σ_c −r_i n × f): the stress is symmetric in a static
    packing (Σ τ = 0) up to the overlap term, and exactly symmetric without friction."""
    c = dense.contacts()
    branch, f = c["branch"], c["force"]
    n = branch / np.linalg.norm(branch, axis=1)[:, None]
    lhs = np.cross(branch, f).sum(axis=0)
    rhs = -(c["overlap"][:, None] * np.cross(n, f)).sum(axis=0) - dense.torque.sum(axis=0)
    scale = np.abs(np.cross(branch, f)).sum()
    assert np.allclose(lhs, rhs, rtol=0, atol=1e-12 * scale)


def test_fabric_of_fcc_is_four_nu_identity():
    """Each sphere has 12 contacts with Σ n⊗n = 4 I: F = 4ν I, F_v = 12ν = ν C (g₃ = 1 for
    equal spheres)."""
    s = fcc_crystal(3, 1e-3, material=LINEAR_GLASS, overlap=1e-5)
    sim = s.simulation(law="linear", dt=1e-8)
    m = measure(sim)
    nu = s.volume_fraction
    assert np.allclose(np.array(m.fabric), 4 * nu * np.eye(3), rtol=1e-12, atol=1e-14)
    assert m.coordination == 12.0
    assert m.fabric_trace == pytest.approx(nu * m.coordination, rel=1e-12)
    assert m.rattler_fraction == 0.0 and m.coordination_nonrattler == 12.0
    assert m.volume_fraction == pytest.approx(nu, rel=1e-12)
    assert m.deviatoric_ratio < 1e-12


def test_fabric_weights_each_contact_by_both_particle_volumes():
    c = {"i": np.array([0]), "j": np.array([1]), "branch": np.array([[0.0, 0.0, 3e-3]])}
    r = np.array([1e-3, 2e-3])
    f = fabric_tensor(c, sphere_volumes(r), 1e-6)
    w = 4 / 3 * np.pi * (r**3).sum() / 1e-6
    assert f[2, 2] == pytest.approx(w, rel=1e-14)
    assert np.count_nonzero(f) == 1


def test_rattlers_are_removed_recursively():
    # 0..4: a complete graph K5 (4 contacts each). 5: touches 0, 1, 2 and 6 (4 contacts);
    # 6: touches 5, 7, 8 (3: a rattler); 7, 8: touch 6 only. Removing 6 leaves 5 with 3
    # contacts, so 5 goes too; K5 stays.
    pairs = [(a, b) for a in range(5) for b in range(a + 1, 5)]
    pairs += [(0, 5), (1, 5), (2, 5), (5, 6), (6, 7), (6, 8)]
    i, j = np.array(pairs).T
    r = rattlers(i, j, 9)
    assert list(np.flatnonzero(r)) == [5, 6, 7, 8]
    c_star, fraction = nonrattler_coordination(i, j, 9)
    assert c_star == pytest.approx(2 * 10 / 5)
    assert fraction == pytest.approx(4 / 9)
    assert coordination(i, j, 9) == pytest.approx(2 * len(pairs) / 9)


def test_deviatoric_ratio_of_a_triaxial_state_is_q_over_p():
    s1, s3 = 3.0e6, 1.0e6
    sigma = np.diag([s1, s3, s3])
    assert deviatoric_ratio(sigma) == pytest.approx((s1 - s3) / ((s1 + 2 * s3) / 3), rel=1e-14)
    assert deviatoric_ratio(np.eye(3) * 5.0) == 0.0


def test_volume_fraction_matches_the_engine(dense):
    assert volume_fraction(sphere_volumes(dense.radius), dense.volume) == pytest.approx(
        dense.volume_fraction(), rel=1e-12)


def test_measurement_is_one_row_of_scalars(dense):
    m = measure(dense)
    row = m.as_row()
    assert all(np.isscalar(v) for v in row.values())
    assert row["stress_xy"] == m.stress[0][1]
    df = pl.DataFrame([row, row])
    assert df.height == 2 and "fabric_trace" in df.columns
    assert m.contact_count == len(dense.contacts()["i"])
    assert m.max_overlap >= m.mean_overlap > 0
    assert m.kinetic_energy >= m.dissipating_kinetic_energy >= 0


def test_measure_needs_a_periodic_box():
    from graindem import Simulation

    sim = Simulation(radius=[1e-3], position=[[0, 0, 0]], materials=[LINEAR_GLASS], dt=1e-8)
    with pytest.raises(ValueError, match="sim"):
        measure(sim)


def test_balance_is_what_the_measurement_says_bit_for_bit(dense):
    """A relaxation checks the cheap :func:`balance` instead of a full measurement; its values
    must be the measurement's exactly, or the relaxation would stop at another step. The
    packing still moves, spins (friction 0.3) and carries unbalanced forces."""
    m, b = measure(dense), balance(dense)
    assert m.dissipating_kinetic_energy > 0 and m.max_unbalanced_force > 0
    for name in ("contact_count", "dissipating_kinetic_energy", "elastic_energy",
                 "max_unbalanced_force", "unbalanced_force_ratio"):
        assert getattr(b, name) == getattr(m, name), name


def test_measure_is_the_functions_of_the_exported_contacts_bit_for_bit(dense):
    """:func:`measure` takes its sums over contacts in the engine (no per-contact export); they
    must be what the functions above give on :meth:`Simulation.contacts` exactly — the same
    IEEE operations in the same order — since the pressure steers the servo and the
    target-pressure search, and a last-bit change there is another trajectory. The ~1500
    contacts take numpy's pairwise means through several levels of its recursion."""
    c, v = dense.contacts(), dense.volume
    pv = sphere_volumes(dense.radius)
    assert len(c["i"]) > 1000
    m = measure(dense)
    assert np.array_equal(np.array(m.stress), stress_tensor(c, v))
    assert np.array_equal(np.array(m.fabric), fabric_tensor(c, pv, v))
    threshold = rattler_threshold(dense)
    c_star, fraction = nonrattler_coordination(c["i"], c["j"], dense.n, threshold)
    assert fraction > 0
    assert (m.coordination_nonrattler, m.rattler_fraction) == (c_star, fraction)
    assert m.coordination == coordination(c["i"], c["j"], dense.n)
    assert m.max_overlap == c["overlap"].max()
    assert m.mean_overlap == c["overlap"].mean()
    assert m.mean_normal_force == c["normal_force"].mean()
    assert m.unbalanced_force_ratio == unbalanced_force_ratio(dense.force, c)


@pytest.mark.parametrize("min_contacts", [0, 2, 4, 7, 2**70])
def test_the_engine_removes_the_same_rattlers(dense, min_contacts):
    c = dense.contacts()
    mask, kept = dense.rattlers(min_contacts)
    expected = rattlers(c["i"], c["j"], dense.n, min_contacts)
    assert np.array_equal(mask, expected)
    assert kept == int((~(expected[c["i"]] | expected[c["j"]])).sum())


def test_contact_sums_name_their_bad_input(dense):
    with pytest.raises(ValueError, match="particle_volume"):
        dense.contact_sums(np.ones(dense.n - 1))
    for bad in (-1, True, 2.5):
        with pytest.raises(ValueError, match="min_contacts"):
            dense.rattlers(bad)


def test_contact_sums_of_a_gas_are_zero():
    s = random_sample(50, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=2,
                      volume_fraction=0.05)
    sim = s.simulation(law="linear", dt=1e-8)
    sums = sim.contact_sums()
    assert sums["count"] == 0 and not sums["contact_numbers"].any()
    assert not sums["branch_force"].any() and not sums["fabric"].any()
    assert sums["max_overlap"] == sums["mean_overlap"] == sums["mean_abs_normal_force"] == 0.0
    m = measure(sim)
    assert (m.pressure, m.coordination_nonrattler, m.rattler_fraction) == (0.0, 0.0, 1.0)
