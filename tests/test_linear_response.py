"""Elastic moduli by linear response against exact results and against the dynamic probe.

The linear response (``graindem.protocols.linear_response``) is the first-order limit of the
strain probe of thesis §5.3.2: what the probe converges to as the strain amplitude goes to zero
and the relaxation to equilibrium becomes exact. Each test below compares it with an independent
route to the same number.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _packings import ISOTROPIC, PURE_SHEAR, decompress, packing, probe

from graindem import GLASS, LINEAR_GLASS, THESIS_TIME_STEP, Simulation
from graindem.measure import measure, rattler_threshold, rattlers
from graindem.protocols.fire import minimize
from graindem.protocols.linear_response import elastic_tensor


def fcc(material, law: str, radius: float, distance: float, cells: int = 3) -> Simulation:
    """``cells``³ cubic cells of an FCC crystal with nearest-neighbour distance ``distance``."""
    a = math.sqrt(2) * distance
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    cell = np.array([[x, y, z] for x in range(cells) for y in range(cells)
                     for z in range(cells)], dtype=float)
    x = ((cell[:, None, :] + basis[None, :, :]).reshape(-1, 3) + 0.25) * a
    sim = Simulation(radius=np.full(len(x), radius), position=x, materials=[material], law=law,
                     dt=THESIS_TIME_STEP, box=[cells * a] * 3)
    return sim


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_fcc_crystal_has_the_exact_affine_moduli(law):
    """Every sphere of an FCC crystal is a centre of inversion symmetry: its contacts come in
    pairs ±l, the affine motion leaves no force unbalanced, and the linear response must equal
    the affine moduli exactly.

    Exact moduli with the pre-stress. Nearest neighbours at distance d < 2r along the 12
    directions (±1, ±1, 0)/√2 and permutations; per sphere 6 contacts and a volume v = d³/√2.
    Each contact carries f = f_n(δ), δ = 2r − d, with tangent stiffness k = ∂f_n/∂δ (linear: k;
    Hertz: f = k_H δ^{3/2}, k = (3/2) k_H δ^{1/2}, k_H = E* sqrt(2r)). With the cell
    deformed by x → (I + E) x the contact force changes by δf = −K E l,
    K = k n nᵀ − (f/d)(I − n nᵀ), and σ = (1/V) Σ l ⊗ f by

        δσ_ij = −E_kk σ_ij + (1/V) Σ_c [f d (E_ik n_k n_j + n_i E_jk n_k)
                                          − (k d² + f d) n_i n_j n_k n_l E_kl].

    Isotropic compression E = −(ε_v/3) I, with P = (1/3V) Σ f d = 2√2 f/d²:

        B = δP/δε_v = (2/3) P + (1/9V) Σ_c k d² = (2√2/3) (k/d + 2 f/d²).

    Pure shear E = diag(η, −η, 0) (ε_xx = −ε_yy = −η, compression positive), with
    q = n_x² − n_y², Σ q² = 1 and Σ (n_x² + n_y²) = 4 over a sphere's 6 contacts:

        G_xy = δ(σxx − σyy)/(2 δ(εxx − εyy)) = (1/4v) [(k d² + f d) Σ q² − 2 f d Σ (n_x² + n_y²)]
             = (√2/4) (k/d − 7 f/d²).

    The pre-stress terms are −(4√2/3) f/d² ≈ 1 % of B and 7 f/(k d) ≈ 3.5 % of G here, far
    above the 1e-8 tolerance, which only round-off (≈ 1e-15 per term, 108 spheres) can use.
    The formulas themselves are checked by a finite difference of the engine's stress.
    """
    r = 1e-3
    d = 2 * r * (1 - 0.005)
    if law == "linear":
        material = LINEAR_GLASS
        k_h = None
    else:
        material = GLASS
        k_h = GLASS.effective_modulus * math.sqrt(2 * r)
    sim = fcc(material, law, r, d)
    delta = 2 * r - d
    if law == "linear":
        f, k = LINEAR_GLASS.stiffness * delta, LINEAR_GLASS.stiffness
    else:
        f, k = k_h * delta**1.5, 1.5 * k_h * delta**0.5
    bulk = 2 * math.sqrt(2) / 3 * (k / d + 2 * f / d**2)
    shear_xy = math.sqrt(2) / 4 * (k / d - 7 * f / d**2)

    e = elastic_tensor(sim)
    assert e.removed.size == 0 and e.contacts == 6 * sim.n
    assert e.solver == "cg" and e.converged
    assert e.bulk == pytest.approx(bulk, rel=1e-8)
    assert e.shear_xy == pytest.approx(shear_xy, rel=1e-8)
    assert e.bulk_affine == pytest.approx(bulk, rel=1e-8)
    assert e.shear_xy_affine == pytest.approx(shear_xy, rel=1e-8)
    # Cubic symmetry: C11 = C22 = C33, C12 = C13 = C23, C44 = C55 = C66, the rest zero.
    c = e.stiffness
    scale = np.abs(c).max()
    assert np.allclose(np.diag(c)[:3], c[0, 0], rtol=1e-10)
    assert np.allclose(np.diag(c)[3:], c[3, 3], rtol=1e-10)
    off = c[:3, :3][~np.eye(3, dtype=bool)]
    assert np.allclose(off, c[0, 1], rtol=1e-10)
    assert np.abs(c[:3, 3:]).max() < 1e-12 * scale and np.abs(c[3:, :3]).max() < 1e-12 * scale

    # The formulas against the engine's own stress: the crystal needs no relaxation, so the
    # central difference of σ under ±1e-6 strain is the affine modulus to O(ε²/δ²·…) ≈ 1e-9
    # relative, plus round-off of σ (≈ 1e-16 · P/ε ≈ 1e-12 · B): 1e-6 is ample.
    b_fd = np.trace(probe(sim, ISOTROPIC, 1e-6, ftol=1.0, max_steps=0)) / 3
    s_fd = probe(sim, PURE_SHEAR, 1e-6, ftol=1.0, max_steps=0)
    assert b_fd == pytest.approx(bulk, rel=1e-6)
    assert (s_fd[0, 0] - s_fd[1, 1]) / 2 == pytest.approx(shear_xy, rel=1e-6)


@pytest.fixture(scope="module")
def branch():
    """A frictionless decompression branch (LINEAR_GLASS, Table 5.1; W = 3): 300 spheres
    compressed to ν = 0.75, then expanded to 0.72, 0.69 and 0.67 (jamming is near 0.66), each
    state relaxed to 1e-12 and kept with its linear response."""
    sim = packing(300, 1, fraction_max=0.75)
    states = []
    for fraction in (0.72, 0.69, 0.67):
        decompress(sim, fraction)
        assert minimize(sim, ftol=1e-12).converged
        states.append((fraction, sim._engine.export_state(), elastic_tensor(sim)))
    return sim, states


def test_frictionless_packings_match_the_dynamic_probe(branch):
    """B and G_xy by linear response agree with the dynamic probe (strain ±1e-6 by
    ``deform_box_to``, FIRE to 1e-12, central difference) on a decompression branch.

    The probe's error: the residual force 1e-12 ⟨f⟩ displaces the spheres by ≈ 1e-12 ⟨δ⟩,
    against the strain's ≈ 1e-6 ⟨l⟩: ≈ 1e-8 of the response; the quadratic part cancels in the
    central difference, the cubic is ≈ (ε l/δ)² ≈ 1e-8; a contact that opens or closes within
    the strain changes the response by ≈ 1/N_c ≈ 1e-3, and none does for all but ≈ 1e-3 of the
    N_c ≈ 1200 contacts (overlaps are spread over ≈ 1e-2 r, the strain moves them by 1e-6 r).
    So 1e-3 holds with room; the 1 % required of the method is well inside it. (Measured:
    ≈ 1e-8 to 1e-9.)
    """
    sim, states = branch
    ratios = []
    for fraction, state, e in states:
        sim._engine.import_state(state)
        assert e.converged and e.solver == "cg"
        b_probe = np.trace(probe(sim, ISOTROPIC, 1e-6, ftol=1e-12)) / 3
        s = probe(sim, PURE_SHEAR, 1e-6, ftol=1e-12)
        g_probe = (s[0, 0] - s[1, 1]) / 2
        assert b_probe == pytest.approx(e.bulk, rel=1e-3), fraction
        assert g_probe == pytest.approx(e.shear_xy, rel=1e-3), fraction
        # The affine estimate stiffens every mode: relaxation can only lower the energy.
        assert e.bulk_affine > e.bulk and e.shear_xy_affine > e.shear_xy
        assert e.shear_affine > e.shear
        ratios.append(e.shear_affine / e.shear)
        print(f"ν = {fraction}: B = {e.bulk:.4e} (probe {b_probe:.4e}, affine "
              f"{e.bulk_affine:.4e}), G_xy = {e.shear_xy:.4e} (probe {g_probe:.4e}, affine "
              f"{e.shear_xy_affine:.4e}), rattlers {e.removed.size}")
    # Towards jamming the non-affine relaxation softens G far more than B: the affine estimate
    # of G grows from about twice to several times the true one.
    assert ratios == sorted(ratios)
    assert ratios[-1] > 5


def test_rattlers_are_removed_and_listed(branch):
    """Near jamming some spheres hold fewer than 4 contacts; they are left out and listed, and
    what remains has at least 4 contacts per sphere among the retained ones."""
    sim, states = branch
    fraction, state, e = states[-1]
    assert e.removed.size > 0
    sim._engine.import_state(state)
    c = sim.contacts()
    keep = np.ones(sim.n, dtype=bool)
    keep[e.removed] = False
    both = keep[c["i"]] & keep[c["j"]]
    counts = np.bincount(np.concatenate([c["i"][both], c["j"][both]]), minlength=sim.n)
    assert counts[keep].min() >= 4
    assert e.contacts == int(both.sum())
    # The measurements count the same spheres as rattlers.
    assert np.array_equal(np.flatnonzero(rattlers(c["i"], c["j"], sim.n, rattler_threshold(sim))),
                          np.sort(e.removed))


def test_friction_with_sticking_contacts_matches_the_dynamic_probe():
    """With friction the linear response includes the tangential springs, the rotations and
    the tangential pre-forces (then H is not symmetric and GMRES solves it). A packing prepared
    with μ = 0.5 is carried over with μ = 100, so that no contact slides under the probe: all
    stick, which is what the linear response assumes.

    The probe strains the box either through the velocity gradient over 10 steps or by a jump
    (``deform_box_to``, which loads each sticking spring with the tangential part of the affine
    contact displacement), then FIRE to 1e-12: both must give the same moduli. Error budget as
    in the frictionless case (≈ 1e-6 measured); the 2 % asked of the method leaves ample room,
    and 1e-3 is asserted.
    """
    sim = packing(200, 2, fraction_max=0.72, material=LINEAR_GLASS.replace(friction=0.5))
    assert minimize(sim, ftol=1e-12).converged
    # The frictional rattlers (fewer than 2 contacts) are those the response leaves out, and
    # the measurements count the same; the frictionless threshold of 4 would take more.
    c = sim.contacts()
    frictional = np.flatnonzero(rattlers(c["i"], c["j"], sim.n, rattler_threshold(sim)))
    assert rattler_threshold(sim) == 2
    assert np.array_equal(frictional, np.sort(elastic_tensor(sim).removed))
    assert measure(sim).rattler_fraction == len(frictional) / sim.n
    assert rattlers(c["i"], c["j"], sim.n, 4).sum() > len(frictional)
    sticky = Simulation(radius=sim.radius, position=sim.position,
                        materials=[LINEAR_GLASS.replace(friction=100.0)], dt=sim.dt,
                        box=sim.box, threads=1)
    sticky._engine.import_state(sim._engine.export_state())
    e = elastic_tensor(sticky)
    assert e.converged and e.solver == "gmres" and e.asymmetry > 0
    assert e.at_coulomb_limit == 0
    state = sticky._engine.export_state()
    for rate_steps in (10, 0):
        sticky._engine.import_state(state)
        b_probe = np.trace(probe(sticky, ISOTROPIC, 1e-6, ftol=1e-12, rate_steps=rate_steps)) / 3
        s = probe(sticky, PURE_SHEAR, 1e-6, ftol=1e-12, rate_steps=rate_steps)
        g_probe = (s[0, 0] - s[1, 1]) / 2
        print(f"friction, rate_steps={rate_steps}: B = {e.bulk:.4e} (probe {b_probe:.4e}), "
              f"G_xy = {e.shear_xy:.4e} (probe {g_probe:.4e})")
        assert b_probe == pytest.approx(e.bulk, rel=1e-3), rate_steps
        assert g_probe == pytest.approx(e.shear_xy, rel=1e-3), rate_steps
    assert e.bulk_affine > e.bulk and e.shear_xy_affine > e.shear_xy


def test_pairs_without_friction_carry_no_tangential_stiffness():
    """A pair with μ_s = 0 has the Coulomb bound μ_s f_n = 0, so its tangential force is zero
    under any strain, whatever the tangential law. Spheres of μ = 100 (every contact between
    two of them sticks) mixed one for one with spheres of μ = 0 (every other pair slides),
    relaxed with the tangential law: the linear response, with tangential springs on the
    sticking pairs only, matches the dynamic probe strained through the velocity gradient.
    Error budget as in the all-sticking test above (1e-3 asserted; measured 7e-9 and 2e-8). Taking
    the sliding pairs as sticking springs, as the response did before, gave B 15 % and G_xy 2.4
    times too large on this packing, and counted 571 contacts at the Coulomb limit."""
    base = packing(200, 2, fraction_max=0.72, material=LINEAR_GLASS.replace(friction=0.5))
    mixed = Simulation(radius=base.radius, position=base.position,
                       materials=[LINEAR_GLASS.replace(friction=100.0), LINEAR_GLASS],
                       material=np.arange(base.n) % 2, tangential="linear", dt=base.dt,
                       box=base.box, threads=1)
    assert mixed.frictional and rattler_threshold(mixed) == 2
    assert minimize(mixed, ftol=1e-12).converged
    e = elastic_tensor(mixed)
    assert e.converged and e.solver == "gmres" and e.at_coulomb_limit == 0
    b_probe = np.trace(probe(mixed, ISOTROPIC, 1e-6, ftol=1e-12, rate_steps=10)) / 3
    s = probe(mixed, PURE_SHEAR, 1e-6, ftol=1e-12, rate_steps=10)
    g_probe = (s[0, 0] - s[1, 1]) / 2
    print(f"mixed friction: B = {e.bulk:.4e} (probe {b_probe:.4e}), "
          f"G_xy = {e.shear_xy:.4e} (probe {g_probe:.4e})")
    assert b_probe == pytest.approx(e.bulk, rel=1e-3)
    assert g_probe == pytest.approx(e.shear_xy, rel=1e-3)


def test_a_tangential_law_without_friction_responds_as_frictionless(branch):
    """With μ_s = 0 for every pair a tangential law carries nothing: the scene is not
    frictional, its rattlers need 4 contacts, and its linear response is the frictionless one
    on the same positions, to the bit."""
    sim, states = branch
    sim._engine.import_state(states[-1][1])
    assert LINEAR_GLASS.friction == 0

    def scene(tangential: str) -> Simulation:
        return Simulation(radius=sim.radius, position=sim.position, materials=[LINEAR_GLASS],
                          tangential=tangential, dt=sim.dt, box=sim.box, threads=1)

    e = elastic_tensor(scene("none"))
    assert e.removed.size > 0
    for tangential in ("linear", "mindlin"):
        with_law = scene(tangential)
        assert not with_law.frictional and rattler_threshold(with_law) == 4
        t = elastic_tensor(with_law)
        assert np.array_equal(t.stiffness, e.stiffness), tangential
        assert np.array_equal(t.removed, e.removed) and t.at_coulomb_limit == 0


def test_hertz_packing_with_and_without_mindlin_friction_matches_the_dynamic_probe():
    """The Hertz law (glass, Table 5.2) enters through its tangent stiffness (3/2) k_H δ^{1/2};
    with Mindlin's tangential law k_t = kt·sqrt(R δ) also through ∂k_t/∂δ = k_t/(2δ) acting on
    the tangential pre-force. A frictionless packing (150 spheres, ν = 0.67, close to jamming)
    is probed as it is, then with Mindlin friction (μ = 100, springs grown by a FIRE relaxation
    from zero, so all stick). Error budget as above at strain 1e-7 (measured ≈ 1e-8 and
    ≈ 1e-6); asserted 1e-3."""
    sim = packing(150, 6, fraction_max=0.70, material=GLASS, law="hertz")
    decompress(sim, 0.67)
    assert minimize(sim, ftol=1e-12).converged
    sticky = Simulation(radius=sim.radius, position=sim.position,
                        materials=[GLASS.replace(friction=100.0, tangential_stiffness=4e10)],
                        law="hertz", tangential="mindlin", dt=sim.dt, box=sim.box, threads=1)
    assert minimize(sticky, ftol=1e-12).converged
    for s, rate_steps, solver in ((sim, 0, "cg"), (sticky, 10, "gmres")):
        e = elastic_tensor(s)
        assert e.converged and e.solver == solver and e.at_coulomb_limit == 0
        b = np.trace(probe(s, ISOTROPIC, 1e-7, ftol=1e-12, rate_steps=rate_steps)) / 3
        d = probe(s, PURE_SHEAR, 1e-7, ftol=1e-12, rate_steps=rate_steps)
        assert b == pytest.approx(e.bulk, rel=1e-3)
        assert (d[0, 0] - d[1, 1]) / 2 == pytest.approx(e.shear_xy, rel=1e-3)
        assert e.shear_xy_affine > e.shear_xy


def test_one_and_two_threads_give_the_same_bits(branch):
    sim, states = branch
    state = states[1][1]
    results = []
    for threads in (1, 2):
        s = Simulation(radius=sim.radius, position=sim.position, materials=[LINEAR_GLASS],
                       dt=sim.dt, box=sim.box, threads=threads)
        s._engine.import_state(state)
        results.append(elastic_tensor(s).stiffness)
    assert np.array_equal(results[0], results[1])


def test_bad_input_names_the_field():
    open_space = Simulation(radius=[1e-3, 1e-3], position=[[0, 0, 0], [1.9e-3, 0, 0]],
                            materials=[LINEAR_GLASS], dt=1e-8)
    with pytest.raises(ValueError, match="^box"):
        elastic_tensor(open_space)
    crystal = fcc(LINEAR_GLASS, "linear", 1e-3, 1.99e-3)
    with pytest.raises(ValueError, match="^rtol"):
        elastic_tensor(crystal, rtol=2.0)
    with pytest.raises(ValueError, match="^max_iter"):
        elastic_tensor(crystal, max_iter=-1)
