"""Samples: the random gas of thesis §5.3.1 / appendix A.5 and the FCC crystal.

The random gas has radii uniform in [2⟨r⟩/(W+1), 2W⟨r⟩/(W+1)], a cube sized for ν₀ exactly,
no overlaps (random sequential addition), velocities uniform in [−v₀, v₀]; the same seed gives
the same sample. Statistical checks use the standard error of the sample mean with a 5σ margin
(a false alarm about once in 10⁶ runs); sizes are N = 500–2000.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from graindem import GLASS, LINEAR_GLASS, RUBBER_1
from graindem.packing import (
    fcc_crystal,
    fcc_moduli,
    radius_bounds,
    random_sample,
)


def _min_gap(s) -> float:
    """Smallest |x_i − x_j| − r_i − r_j over all pairs (minimum image in the cube)."""
    edge = s.box[0, 0]
    d = s.position[:, None, :] - s.position[None, :, :]
    d -= edge * np.round(d / edge)
    dist = np.linalg.norm(d, axis=2)
    gap = dist - (s.radius[:, None] + s.radius[None, :])
    np.fill_diagonal(gap, np.inf)
    return float(gap.min())


def test_radii_are_uniform_between_the_bounds_of_appendix_a5():
    n = 2000
    s = random_sample(n, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=4)
    lo, hi = radius_bounds(1e-3, 3)
    assert (lo, hi) == pytest.approx((0.5e-3, 1.5e-3), rel=1e-15)
    assert s.radius.min() >= lo and s.radius.max() <= hi
    # Uniform on [lo, hi]: the mean has standard error (hi − lo)/sqrt(12 n).
    assert abs(s.mean_radius - 1e-3) < 5 * (hi - lo) / math.sqrt(12 * n)
    # The extremes of n uniform draws lie within (hi − lo)·5/n of the bounds (5σ of the gap).
    assert s.radius.min() - lo < 5 * (hi - lo) / n
    assert hi - s.radius.max() < 5 * (hi - lo) / n
    # The variance of a uniform distribution: (hi − lo)²/12 (5 standard errors of it).
    var = (hi - lo) ** 2 / 12
    assert abs(np.var(s.radius) - var) < 5 * var * math.sqrt(0.8 / n)


@pytest.mark.parametrize("n", [20, 600])  # a box of one cell-list cell a side, and many
def test_box_gives_the_start_volume_fraction_and_spheres_do_not_overlap(n):
    s = random_sample(n, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS],
                      volume_fraction=0.3, seed=2)
    assert s.volume_fraction == pytest.approx(0.3, rel=1e-12)
    assert np.allclose(s.box, np.eye(3) * s.box[0, 0])
    assert _min_gap(s) >= 0.0
    assert np.all((s.position >= 0) & (s.position <= s.box[0, 0]))


def test_velocities_are_uniform_in_plus_minus_v0():
    n = 1000
    v0 = 0.1
    s = random_sample(n, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=3)
    assert np.all(np.abs(s.velocity) <= v0)
    # Mean 0 and variance v0²/3 per component (standard errors v0/sqrt(3·3n) and ≈v0²/sqrt(5n)).
    assert np.all(np.abs(s.velocity.mean(axis=0)) < 5 * v0 / math.sqrt(3 * n))
    assert abs(np.var(s.velocity) - v0**2 / 3) < 5 * v0**2 * 0.3 / math.sqrt(3 * n)


def test_same_seed_same_sample_other_seed_other_sample():
    kw = dict(mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS])
    a = random_sample(300, seed=11, **kw)
    b = random_sample(300, seed=11, **kw)
    c = random_sample(300, seed=12, **kw)
    for f in ("radius", "position", "velocity", "material"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
    assert not np.array_equal(a.radius, c.radius)


def _reference_gas(n: int, w: float, mean: float, nu0: float, v0: float, seed: int):
    """The gas of one material by its definition, one candidate at a time: radii, the material
    draw (a permutation), then largest first the first candidate centre at which the sphere
    overlaps none placed (|d|² ≥ (r_a + r_b)², minimum image, against all of them), then the
    velocities."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(2.0 / (w + 1.0), 2.0 * w / (w + 1.0), n) * mean
    rng.permutation(n)
    edge = (np.sum(4.0 / 3.0 * np.pi * radius**3) / nu0) ** (1.0 / 3.0)
    x = np.zeros((n, 3))
    placed: list[int] = []
    for i in np.argsort(-radius, kind="stable"):
        while True:
            p = rng.uniform(0.0, edge, 3)
            d = p - x[placed]
            d -= edge * np.round(d / edge)
            reach = radius[i] + radius[placed]
            if np.all(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2] >= reach**2):
                break
        x[i] = p
        placed.append(i)
    return radius, x, rng.uniform(-v0, v0, (n, 3))


@pytest.mark.parametrize("n, w, nu0, seed", [(300, 3, 0.3, 1), (300, 1, 0.3, 2),
                                             (200, 5, 0.2, 3), (1, 1, 0.3, 4)])
def test_the_gas_is_each_sphere_s_first_free_candidate_in_the_generator_s_order(n, w, nu0, seed):
    """The placement runs in the engine with a cell grid; it must make the decisions of the
    definition, with the candidates drawn from the seed's stream in the same order, so that the
    velocities drawn after it are the same too (bit for bit)."""
    s = random_sample(n, mean_radius=1e-3, polydispersity=w, materials=[LINEAR_GLASS],
                      volume_fraction=nu0, velocity=0.1, seed=seed)
    radius, position, velocity = _reference_gas(n, w, 1e-3, nu0, 0.1, seed)
    assert np.array_equal(s.radius, radius)
    assert np.array_equal(s.position, position)
    assert np.array_equal(s.velocity, velocity)


def test_a_gas_too_dense_for_random_addition_names_the_fraction():
    with pytest.raises(ValueError, match=r"^volume_fraction: no free place for sphere \d+ after "
                                         r"20 draws"):
        random_sample(200, mean_radius=1e-3, polydispersity=1, materials=[LINEAR_GLASS],
                      volume_fraction=0.45, max_draws=20, seed=1)


@pytest.mark.parametrize("radius, edge, max_draws, field", [
    ([1.0, 0.0], 10.0, 10, "radius[1]"), ([], 10.0, 10, "radius"),
    ([1.0], float("nan"), 10, "edge"), ([1.0], 10.0, 0, "max_draws"),
])
def test_the_engine_placement_names_a_bad_input(radius, edge, max_draws, field):
    from graindem import _graindem

    with pytest.raises(ValueError, match=rf"^{re.escape(field)}: "):
        _graindem.RandomAddition(np.array(radius, dtype=float), edge, max_draws)


def test_shares_by_volume_are_the_greedy_choice_of_their_definition():
    """Each particle, in the generator's random order, goes to the material furthest below its
    share: ``argmax(shares · Σ placed − placed)``, materials of share 0 never."""
    from graindem.packing import _assign_by_volume

    for shares, seed in (([0.5, 0.5], 1), ([0.3, 0.7], 2), ([0.2, 0.0, 0.8], 3)):
        shares = np.array(shares)
        scale3 = np.array([1.0, 0.8, 1.3][: len(shares)]) ** 3
        unit = np.random.default_rng(seed).uniform(0.5, 1.5, 2000) ** 3
        rng = np.random.default_rng(seed)
        got = _assign_by_volume(unit, shares, scale3, rng)
        ref_rng = np.random.default_rng(seed)
        want = np.empty(len(unit), dtype=np.int64)
        placed = np.zeros(len(shares))
        excluded = np.where(shares > 0, 0.0, -np.inf)
        for i in ref_rng.permutation(len(unit)):
            k = int(np.argmax(shares * placed.sum() - placed + excluded))
            want[i] = k
            placed[k] += unit[i] * scale3[k]
        assert np.array_equal(got, want)
        assert rng.bit_generator.state == ref_rng.bit_generator.state


def test_composition_by_count_is_exact():
    # Table 6.1, 30 % rubber: 3317 glass and 1587 rubber particles.
    s = random_sample(mean_radius=2e-3, polydispersity=3, materials=[GLASS, RUBBER_1],
                      counts=[3317, 1587], seed=5)
    assert s.n == 4904
    assert list(s.counts()) == [3317, 1587]


def test_composition_by_volume_meets_each_share_within_one_particle():
    s = random_sample(1000, mean_radius=[1e-3, 0.8e-3], polydispersity=3,
                      materials=[GLASS, RUBBER_1], volume_fractions=[0.7, 0.3], seed=6)
    v = 4 / 3 * np.pi * s.radius**3
    assert np.all(np.abs(s.solid_volume_shares() - [0.7, 0.3]) <= v.max() / v.sum())
    # Each material has its own mean radius, with the same W.
    for k, mean in enumerate((1e-3, 0.8e-3)):
        lo, hi = radius_bounds(mean, 3)
        r = s.radius[s.material == k]
        assert r.min() >= lo * (1 - 1e-12) and r.max() <= hi * (1 + 1e-12)


def test_sample_builds_a_simulation_of_the_same_packing():
    s = random_sample(200, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=7)
    sim = s.simulation(law="linear", dt=1e-8)
    assert sim.volume_fraction() == pytest.approx(s.volume_fraction, rel=1e-12)
    assert np.allclose(sim.velocity, s.velocity, rtol=1e-12, atol=0)
    assert len(sim.contacts()["i"]) == 0


@pytest.mark.parametrize("kwargs, field", [
    (dict(n=0), "n"),
    (dict(n=10, polydispersity=0.5), "polydispersity"),
    (dict(n=10, mean_radius=-1.0), "mean_radius"),
    (dict(n=10, volume_fraction=0.6), "volume_fraction"),
    (dict(n=10, velocity=-1.0), "velocity"),
    (dict(n=10, materials=[]), "materials"),
    (dict(n=10, materials=[GLASS, RUBBER_1]), "volume_fractions"),
    (dict(n=10, materials=[GLASS, RUBBER_1], volume_fractions=[0.5, 0.6]), "volume_fractions"),
    (dict(n=10, materials=[GLASS, RUBBER_1], counts=[3, 4]), "counts"),
    (dict(n=7, materials=[GLASS, RUBBER_1], counts=[3, 4], volume_fractions=[0.5, 0.5]),
     "counts"),
])
def test_bad_input_names_the_field(kwargs, field):
    base = dict(mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=1)
    base.update(kwargs)
    with pytest.raises(ValueError, match=field):
        random_sample(**base)


def test_fcc_crystal_has_twelve_neighbours_at_the_chosen_distance():
    r, delta = 1e-3, 2e-5
    s = fcc_crystal(3, r, material=LINEAR_GLASS, overlap=delta)
    assert s.n == 4 * 27
    d = 2 * r - delta
    # ν = π√2/6 (2r/d)³.
    assert s.volume_fraction == pytest.approx(math.pi * math.sqrt(2) / 6 * (2 * r / d) ** 3,
                                              rel=1e-12)
    c = s.simulation(law="linear", dt=1e-8).contacts()
    assert len(c["i"]) == 6 * s.n
    assert np.allclose(np.linalg.norm(c["branch"], axis=1), d, rtol=1e-12)
    assert np.allclose(c["overlap"], delta, rtol=1e-7)


def test_fcc_moduli_reduce_to_the_central_force_constants_without_overlap():
    # C11 = √2 k/d, C12 = k/(√2 d): B = (C11 + 2 C12)/3, G = (C11 − C12)/2.
    k, r = 1e8, 1e-3
    m = fcc_moduli(k, r, 0.0)
    c11, c12 = math.sqrt(2) * k / (2 * r), k / (math.sqrt(2) * 2 * r)
    assert m["pressure"] == 0.0
    assert m["bulk_modulus"] == pytest.approx((c11 + 2 * c12) / 3, rel=1e-14)
    assert m["shear_modulus"] == pytest.approx((c11 - c12) / 2, rel=1e-14)


def test_fcc_bad_input_names_the_field():
    with pytest.raises(ValueError, match="overlap"):
        fcc_crystal(3, 1e-3, material=LINEAR_GLASS)
    with pytest.raises(ValueError, match="cells"):
        fcc_crystal(1, 1e-3, material=LINEAR_GLASS, overlap=0.0)
    with pytest.raises(ValueError, match="nearest_neighbor_distance"):
        fcc_crystal(3, 1e-3, material=LINEAR_GLASS, nearest_neighbor_distance=0.5e-3)
