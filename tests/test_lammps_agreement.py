"""graindem and LAMMPS compute the same contact forces.

A dense packing is written as a LAMMPS deck (`graindem.io.lammps_deck`) and run there with the
classic granular styles; the contact pressure from LAMMPS's pair virial (`compute pressure NULL
pair`), its stress tensor and the number of touching pairs (`compute contact/atom`) must equal
graindem's `stress()` and `contacts()`.

Tolerances. On a configuration at rest both codes evaluate the same formula on the same doubles;
they differ only in the order of a few additions (LAMMPS adds the box length to a ghost's
position, graindem to the difference x_i − x_j; the virial sums run in different orders). Each
overlap δ = r_i + r_j − |l| loses log10(r/δ) ≈ 2–3 digits to cancellation, so a force carries a
relative error of ~1e-16 · r/δ ≈ 1e-13, and so does their sum: 1e-10 relative leaves three
orders of margin and still fails for any wrong constant (a factor, a missing sqrt, a radius
instead of a diameter). Along a trajectory the same round-off is amplified by the chaotic
dynamics of the packing; over the 200 steps run here (a small fraction of a contact time per
step) the measured growth is below 1e-13, so the same 1e-10 holds.

The dynamic tests use scenes where the dashpots map exactly: LAMMPS scales its damping by the
reduced mass of each pair, graindem's is per material pair, so they agree for equal masses or
for undamped contacts (see the module doc of `lammps_deck`).
"""

from __future__ import annotations

import numpy as np
import pytest

import graindem as g
from graindem.io import lammps_deck

pytestmark = pytest.mark.skipif(lammps_deck.lammps_executable() is None,
                                reason="LAMMPS (lmp) is not installed")

N = 400
RTOL = 1e-10


def _packing(seed: int, polydisperse: bool, phi: float = 0.68) -> g.Simulation:
    """A dense frictionless packing: random centres at φ = 0.2, overlaps resolved and the box
    compressed to ``phi`` in 30 steps under background damping, then relaxed."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.5e-3, 1.5e-3, N) if polydisperse else np.full(N, 1e-3)
    solid = float(np.sum(4.0 / 3.0 * np.pi * r**3))
    edge = (solid / 0.2) ** (1 / 3)
    mat = g.LINEAR_GLASS.replace(damping=0.0, tangential_stiffness=0.0, tangential_damping=0.0)
    sim = g.Simulation(radius=r, position=rng.uniform(0, edge, (N, 3)), materials=[mat],
                       law="linear", dt=2e-8, box=[edge] * 3, background_damping=1.0,
                       units=g.SI, attraction="clamped", max_overlap_fraction=10.0)
    sim.run(500)
    for k in range(1, 31):
        target = 0.2 + (phi - 0.2) * k / 30
        sim.deform_box_to([(solid / target) ** (1 / 3)] * 3)
        sim.run(100)
    sim.run(1000)
    return sim


@pytest.fixture(scope="module")
def polydisperse() -> g.Simulation:
    return _packing(1, True)


@pytest.fixture(scope="module")
def monodisperse() -> g.Simulation:
    return _packing(2, False)


def _scene(base: g.Simulation, law: str, material: g.Material, velocity=None,
           tangential: str | None = None) -> g.Simulation:
    return g.Simulation(radius=base.radius, position=base.position, materials=[material],
                        law=law, tangential=tangential, dt=2e-8, box=base.box, units=g.SI,
                        velocity=velocity)


def _assert_same_contacts(sim: g.Simulation, row: lammps_deck.ThermoRow) -> None:
    p = sim.pressure()
    s = sim.stress()
    assert p > 0
    assert abs(row.pressure - p) <= RTOL * p, (row.pressure, p)
    mine = [s[0, 0], s[1, 1], s[2, 2], s[0, 1], s[0, 2], s[1, 2]]
    np.testing.assert_allclose(row.stress, mine, rtol=0, atol=RTOL * p)
    assert row.contacts == len(sim.contacts()["i"])


def _lammps(sim: g.Simulation, tmp_path, steps: int = 0) -> lammps_deck.LammpsResult:
    deck = lammps_deck.write_deck(sim, tmp_path, steps=steps, thermo_every=max(steps // 4, 1))
    return lammps_deck.run(deck, timeout=120)


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_static_packing_has_the_same_pressure_stress_and_contacts(polydisperse, law, tmp_path):
    if law == "linear":
        sim = _scene(polydisperse, "linear", g.LINEAR_GLASS.replace(friction=0.3))
    else:
        sim = _scene(polydisperse, "hertz", g.GLASS.replace(friction=0.3), tangential="mindlin")
    res = _lammps(sim, tmp_path)
    expected = "gran/hooke/history" if law == "linear" else "gran/hertz/history"
    assert res.loops[0].atoms == N
    assert lammps_deck.pair_style(sim).style == expected
    _assert_same_contacts(sim, res.initial)


def test_hertz_stiffness_maps_to_twice_the_thesis_modulus(polydisperse):
    """kn = 2 E* = (4/3) E/(2(1−ν²)): for glass (G = 29 GPa, ν = 0.2) 4.8333e10 Pa."""
    sim = _scene(polydisperse, "hertz", g.GLASS)
    e = 2 * 29e9 * 1.2
    assert lammps_deck.pair_style(sim).kn == pytest.approx(4 / 3 * e / (2 * (1 - 0.2**2)),
                                                           rel=1e-15)


@pytest.mark.parametrize("case", ["undamped polydisperse linear", "damped monodisperse linear",
                                  "damped monodisperse hertz"])
def test_trajectories_agree_where_the_dashpots_map_exactly(polydisperse, monodisperse, case,
                                                           tmp_path):
    rng = np.random.default_rng(3)
    v = rng.normal(0.0, 0.05, (N, 3))
    if case == "undamped polydisperse linear":
        sim = _scene(polydisperse, "linear", g.LINEAR_GLASS.replace(
            damping=0.0, tangential_stiffness=0.0, tangential_damping=0.0), velocity=v)
    elif case == "damped monodisperse linear":
        sim = _scene(monodisperse, "linear", g.LINEAR_GLASS.replace(
            tangential_stiffness=0.0, tangential_damping=0.0), velocity=v)
    else:
        sim = _scene(monodisperse, "hertz", g.GLASS, velocity=v)
    res = _lammps(sim, tmp_path, steps=200)
    done = 0
    for row in res.timed.rows:
        sim.run(row.step - done)
        done = row.step
        _assert_same_contacts(sim, row)
        ke = sim.energies()["kinetic_translational"]
        assert abs(row.kinetic_energy - ke) <= RTOL * ke
    assert done == 200
