"""The strain probe (thesis §5.3.2–5.3.3, eqs. 5.11–5.12), method 'dynamic'.

1. On an FCC crystal of equal frictionless spheres the affine deformation is exact (every
   sphere is a centre of inversion symmetry), and the moduli have closed forms including the
   pre-stress terms (:func:`graindem.packing.fcc_moduli`, derivation in its docstring). The
   probe is a central difference at amplitude a = 1e-6, with error O(a² d²/δ²) ≤ 1e-4 relative
   for δ/d ≥ 1e-4; the relaxation adds nothing (the crystal is in equilibrium after the affine
   map). So 0.1 % is a loose bound: the measured agreement is ~1e-10.
2. On a random frictionless W = 3 packing (N = 500, Table 5.1, ν = 0.8, P* ≈ 0.085), loading
   and unloading agree within 1 % for a ≤ 1e-5 (measured: 1e-4), and the amplitude scan
   shows the plateau and the departure at larger strain (Fig. 5.3). Closer to jamming the
   elastic range of a small packing shrinks: at ν = 0.72 (N = 500) one contact change at
   a = 1e-5 already moves G by 1.4 %, so the 1 % bound is checked at ν = 0.8.
"""

from __future__ import annotations

import math

import numpy as np
import polars as pl
import pytest
from _packings import sub_jamming_gas

from graindem import GLASS, LINEAR_GLASS
from graindem.measure import measure
from graindem.packing import fcc_crystal, fcc_moduli, random_sample
from graindem.protocols.base import restore, take_snapshot
from graindem.protocols.prepare import prepare
from graindem.protocols.probe import amplitude_scan, probe, strain_increment
from graindem.protocols.relax import relax, relaxation_damping, spin_damping, stall_window


@pytest.mark.parametrize("relative_overlap", [1e-4, 1e-3, 1e-2])
def test_fcc_linear_moduli_match_the_closed_form(relative_overlap):
    r, k = 1e-3, 1e8
    d = 2 * r / (1 + relative_overlap)
    s = fcc_crystal(3, r, material=LINEAR_GLASS, overlap=2 * r - d)
    sim = s.simulation(law="linear", dt=1e-8, background_damping=0.1)
    res = probe(sim, 1e-6)
    exact = fcc_moduli(k, r, 2 * r - d)
    assert res.pressure == pytest.approx(exact["pressure"], rel=1e-3)
    assert res.bulk_modulus == pytest.approx(exact["bulk_modulus"], rel=1e-3)
    assert res.shear_modulus == pytest.approx(exact["shear_modulus"], rel=1e-3)
    # No relaxation: the affine response is the answer.
    assert res.bulk_modulus_affine == pytest.approx(res.bulk_modulus, rel=1e-6)
    assert res.shear_modulus_affine == pytest.approx(res.shear_modulus, rel=1e-6)
    # k* = k/(2r) (eq. 5.9): B* → 4√2/3 · r/d, G* → √2/2 · r/d at small overlap.
    assert res.stiffness_scale == pytest.approx(k / (2 * r), rel=1e-12)
    assert res.bulk_modulus_star == pytest.approx(res.bulk_modulus / res.stiffness_scale)
    assert res.method == "dynamic" and res.relaxed


def test_fcc_hertz_moduli_match_the_closed_form():
    r, delta = 1e-3, 2e-5
    s = fcc_crystal(3, r, material=GLASS, overlap=delta)
    sim = s.simulation(law="hertz", dt=1e-8)
    res = probe(sim, 1e-7)
    exact = fcc_moduli(GLASS.effective_modulus, r, delta, law="hertz")
    for key in ("pressure", "bulk_modulus", "shear_modulus"):
        assert getattr(res, key) == pytest.approx(exact[key], rel=1e-3), key
    # No stiffness scale for the Hertz law: the non-dimensional moduli are absent.
    assert res.stiffness_scale is None and res.bulk_modulus_star is None


def test_fcc_moduli_do_not_depend_on_applying_the_increment_gradually():
    """With ``ramp_steps`` the increment is a constant strain rate: on the crystal the
    motion stays affine, so the moduli are the same."""
    r, delta = 1e-3, 1e-5
    sim = fcc_crystal(2, r, material=LINEAR_GLASS, overlap=delta).simulation(law="linear",
                                                                           dt=1e-8)
    res = probe(sim, 1e-6, ramp_steps=200)
    exact = fcc_moduli(1e8, r, delta)
    assert res.bulk_modulus == pytest.approx(exact["bulk_modulus"], rel=1e-3)
    assert res.shear_modulus == pytest.approx(exact["shear_modulus"], rel=1e-3)


def test_a_gas_has_zero_moduli():
    s = random_sample(100, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS],
                      velocity=0.0, seed=3)
    res = probe(s.simulation(law="linear", dt=1e-8), 1e-6)
    assert res.contact_count == 0
    assert res.bulk_modulus == 0.0 and res.shear_modulus == 0.0


@pytest.fixture(scope="module")
def static_snapshot():
    """A relaxed N = 500 frictionless packing at ν = 0.8 from the thesis's preparation."""
    s = random_sample(500, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS],
                      seed=41)
    prep = prepare(s, snapshot_fractions=[0.8], record_every=500)
    sim = restore(prep.snapshots[0])
    rep = relax(sim, damping=relaxation_damping(sim), max_steps=100_000, check_every=1000)
    assert rep.converged
    return take_snapshot(sim, prep.scene)


@pytest.mark.parametrize("amplitude", [1e-6, 1e-5])
def test_loading_and_unloading_agree_in_the_elastic_regime(static_snapshot, amplitude):
    res = probe(static_snapshot, amplitude)
    assert res.relaxed
    assert res.bulk_modulus_loading == pytest.approx(res.bulk_modulus_unloading, rel=1e-2)
    assert res.shear_modulus_loading == pytest.approx(res.shear_modulus_unloading, rel=1e-2)
    # The reversible part is the mean of the two (a central difference).
    assert res.bulk_modulus == pytest.approx(
        0.5 * (res.bulk_modulus_loading + res.bulk_modulus_unloading), rel=1e-12)
    # Non-affine relaxation softens a disordered packing, the shear modulus most.
    assert res.bulk_modulus < res.bulk_modulus_affine
    assert res.shear_modulus < 0.7 * res.shear_modulus_affine
    assert 0 < res.shear_modulus_star < res.bulk_modulus_star


def test_amplitude_scan_shows_the_plateau_and_its_end(static_snapshot):
    df = amplitude_scan(static_snapshot, [1e-7, 1e-5, 1e-3, 1e-2], modes=["pure_shear"],
                        max_steps=40_000)
    assert df["amplitude"].to_list() == [1e-7, 1e-5, 1e-3, 1e-2]
    assert df["method"].unique().to_list() == ["dynamic"]
    g = df["shear_modulus"].to_numpy()
    gl, gu = df["shear_modulus_loading"].to_numpy(), df["shear_modulus_unloading"].to_numpy()
    # Plateau: two decades of amplitude within 1 %.
    assert g[1] == pytest.approx(g[0], rel=1e-2)
    # Departure: at 1e-2 the modulus has left the plateau by more than twice that, and loading
    # and unloading differ (contacts open, close and slide). Where between 1e-5 and 1e-2 the
    # first irreversible change comes is a property of the realization: over seeds 1, 2, 3, 41
    # and two internal orders (whose round-off gives different prepared packings) |G_l/G_u − 1|
    # at 1e-3 ranged from 0.3 % to 190 %, at 1e-2 from 9 % to 1100 %.
    assert abs(g[3] / g[0] - 1) > 2e-2
    assert abs(gl[3] / gu[3] - 1) > 1e-2
    assert df["bulk_modulus"].is_nan().all()


def test_probe_leaves_the_simulation_in_its_relaxed_state(static_snapshot):
    sim = restore(static_snapshot)
    probe(sim, 1e-6, modes=["isotropic"])
    before = measure(sim)
    res = probe(sim, 1e-6, modes=["isotropic"])
    after = measure(sim)
    assert after.pressure == pytest.approx(before.pressure, rel=1e-9)
    assert after.volume_fraction == pytest.approx(before.volume_fraction, rel=1e-12)
    assert math.isnan(res.shear_modulus)
    assert sim.background_damping == pytest.approx(0.1, rel=1e-12)
    assert sim.rotational_damping == 0.0
    row = res.as_row()
    assert row["method"] == "dynamic" and row["pressure_star"] == res.pressure_star
    assert pl.DataFrame([row]).height == 1


def test_strain_increments_are_the_thesis_modes():
    a = 1e-5
    iso = strain_increment("isotropic", a)
    shear = strain_increment("pure_shear", a)
    assert np.trace(iso) == pytest.approx(3 * a)            # δε_v = tr δε
    assert np.trace(shear) == 0 and shear[0, 0] == -shear[1, 1] == a


@pytest.mark.parametrize("kwargs, field", [
    (dict(amplitude=0.0), "amplitude"),
    (dict(amplitude=0.5), "amplitude"),
    (dict(modes=["torsion"]), "modes"),
    (dict(modes=[]), "modes"),
    (dict(criterion="patience"), "criterion"),
    (dict(ramp_steps=-1), "ramp_steps"),
    (dict(fallback="later"), "fallback"),
])
def test_bad_probe_input_names_the_field(kwargs, field):
    s = fcc_crystal(2, 1e-3, material=LINEAR_GLASS, overlap=1e-5)
    sim = s.simulation(law="linear", dt=1e-8)
    with pytest.raises(ValueError, match=field):
        probe(sim, **kwargs)
    with pytest.raises(ValueError, match="target"):
        probe("packing")


def test_rotational_damping_slows_a_free_spin_exponentially():
    """A sphere touching nothing, spinning at ω₀ under a torque −γ_rot ω: ω(t) = ω₀
    exp(−γ_rot t / I). The scheme is first order in the damping's step factor h = γ_rot Δt / I
    = 1e-4, so after γ_rot t / I = 1 the decay is off by ~h/2 relative: 1e-4 bounds it."""
    from graindem import Simulation

    r = 1e-3
    mat = LINEAR_GLASS.replace(friction=0.5)
    sim = Simulation(radius=[r], position=[[0.0, 0.0, 0.0]], materials=[mat], law="linear",
                     dt=1e-8, box=[10 * r] * 3)
    inertia = 0.4 * float(sim.mass[0]) * r * r
    gamma = 1e-4 * inertia / sim.dt
    sim.rotational_damping = gamma
    assert sim.rotational_damping == pytest.approx(gamma, rel=1e-12)
    sim.angular_velocity = [[0.0, 0.0, 100.0]]
    sim.run(10_000)
    decay = sim.angular_velocity[0, 2] / 100.0
    assert decay == pytest.approx(math.exp(-gamma * sim.time / inertia), rel=1e-4)
    assert sim.velocity[0] == pytest.approx([0.0, 0.0, 0.0], abs=0)


def test_relaxations_damp_the_spins_of_frictional_packings_only(static_snapshot):
    """:func:`spin_damping` gives a sphere of mean inertia the damping rate of one of mean mass,
    and nothing without friction (no torques: the frictionless results keep their bits); a
    relaxation puts the simulation's own dampings back."""
    sim = restore(static_snapshot)
    assert spin_damping(sim, 0.5) == 0.0
    s = random_sample(60, mean_radius=1e-3, polydispersity=3,
                      materials=[LINEAR_GLASS.replace(friction=0.3)], seed=5)
    frictional = s.simulation(law="linear", dt=1e-8, background_damping=0.1)
    inertia = 0.4 * frictional.mass * frictional.radius ** 2
    expected = 0.5 * inertia.mean() / frictional.mass.mean()
    assert spin_damping(frictional, 0.5) == pytest.approx(expected, rel=1e-12)
    relax(frictional, damping=0.5, rotational_damping=expected, max_steps=1000)
    assert frictional.background_damping == pytest.approx(0.1, rel=1e-12)
    assert frictional.rotational_damping == 0.0


def test_an_unjammed_packing_has_zero_moduli_after_one_relaxation():
    """Compressed to ν = 0.60, below this packing's jamming point, the spheres still touch
    after the first relaxation but none is held (C* = 0): the moduli are zero, returned
    without the further relaxations, which such a state would meet only at rest."""
    sim = sub_jamming_gas()
    res = probe(sim, 1e-6, max_steps=5000)
    assert res.contact_count > 0 and res.coordination_nonrattler == 0
    assert res.bulk_modulus == 0.0 and res.shear_modulus == 0.0
    assert res.relaxation_steps <= 5000


def _assert_fire_finish_matches_full_damped_relaxations(snapshot):
    """Probes ``snapshot`` with full damped relaxations, with relaxations cut to 1000 steps,
    and with those cut relaxations finished by FIRE; asserts that only the cut ones without
    FIRE miss the full moduli by 1e-3 (in G). Returns the cut probe without FIRE."""
    full = probe(snapshot, 1e-6)
    short = probe(snapshot, 1e-6, max_steps=1000, fallback="none")
    finished = probe(snapshot, 1e-6, max_steps=1000)
    assert full.relaxed and full.fire_iterations == 0 and not short.relaxed
    assert finished.relaxed and finished.fire_iterations > 0
    assert short.shear_modulus != pytest.approx(full.shear_modulus, rel=1e-3)
    assert finished.bulk_modulus == pytest.approx(full.bulk_modulus, rel=1e-3)
    assert finished.shear_modulus == pytest.approx(full.shear_modulus, rel=1e-3)
    return short


def test_fire_finishes_relaxations_cut_short_to_the_damped_moduli(static_snapshot):
    """Cut to 1000 steps, the damped relaxations stop short (G off by 8e-3 on this packing);
    FIRE finishing them reaches the static state the full damped relaxations reach (without
    friction, the minimum of the elastic energy). Both are static to the force criterion,
    max_i |F_i| < 1e-3 of the increment's mean contact-force change, so the stress responses,
    and the moduli, agree to ~1e-3 (measured: 8e-6 in B, 1.2e-4 in G)."""
    short = _assert_fire_finish_matches_full_damped_relaxations(static_snapshot)
    assert short.fire_iterations == 0


def test_relaxations_that_converge_never_reach_fire(static_snapshot):
    """The fallback acts only on a relaxation that missed its criterion: a probe whose damped
    relaxations all converge gives the same bits with it or without it."""
    assert probe(static_snapshot, 1e-6, fallback="none").as_row() == \
        probe(static_snapshot, 1e-6, fallback="fire").as_row()


def test_fire_finishes_frictional_relaxations_to_a_neighbouring_static_state():
    """μ = 0.5, straight from the decompression: with friction FIRE's path ends in another
    static state than the damped one (the springs remember the path), so agreement to the
    criterion's 1e-3 is not guaranteed; on this state it holds (measured: 2e-5 in B and G),
    and the test asserts it. Cut to 1000 steps without FIRE, G is off by 1.2 %."""
    glass = LINEAR_GLASS.replace(friction=0.5, friction_dynamic=0.5)
    s = random_sample(500, mean_radius=1e-3, polydispersity=3, materials=[glass], seed=41)
    snap = prepare(s, snapshot_fractions=[0.8], record_every=500).snapshots[0]
    _assert_fire_finish_matches_full_damped_relaxations(snap)


def test_an_overdamped_relaxation_stalls_and_is_finished_by_fire(static_snapshot):
    """At 100 times the relaxation damping the motion is overdamped: the kinetic ratio falls
    because the spheres creep, not because they are static, and the damped relaxations meet
    the kinetic criterion with G off by 3e-3. With the fallback, a relaxation that falls less
    than twofold within 50 e-folds of the damping (581 steps here) is finished by FIRE, and
    the moduli are those of the default probe to the criterion's 1e-3 (measured: 3e-6 in B,
    1.1e-4 in G), in a third of the damped steps (24500 against 67500)."""
    gamma = 100 * relaxation_damping(restore(static_snapshot))
    reference = probe(static_snapshot, 1e-6)
    creep = probe(static_snapshot, 1e-6, damping=gamma, fallback="none")
    finished = probe(static_snapshot, 1e-6, damping=gamma)
    assert creep.relaxed and creep.fire_iterations == 0
    assert creep.shear_modulus != pytest.approx(reference.shear_modulus, rel=1e-3)
    assert finished.relaxed and finished.fire_iterations > 0
    assert finished.relaxation_steps < creep.relaxation_steps
    assert finished.bulk_modulus == pytest.approx(reference.bulk_modulus, rel=1e-3)
    assert finished.shear_modulus == pytest.approx(reference.shear_modulus, rel=1e-3)


def test_an_unjammed_packing_is_given_up_when_its_relaxation_stalls():
    """The gas of the test above, below jamming, comes to rest with its energies frozen at
    round-off: its first relaxation stops one stall window after its last progress, far short
    of the cap of 2e5 steps that it runs to without the fallback, with the same zero moduli."""
    sim = sub_jamming_gas()
    start = sim._engine.export_state()
    window = stall_window(sim, relaxation_damping(sim))
    given_up = probe(sim, 1e-6)
    sim._engine.import_state(start)
    capped = probe(sim, 1e-6, fallback="none")
    assert capped.relaxation_steps == 200_000 and not capped.relaxed
    assert window < given_up.relaxation_steps < 2 * window and not given_up.relaxed
    assert given_up.fire_iterations == 0 and given_up.coordination_nonrattler == 0
    for res in (given_up, capped):
        assert res.bulk_modulus == 0.0 and res.shear_modulus == 0.0
