"""Preparation of §5.3.1 on random W = 3 packings with the linear law of Table 5.1
(LINEAR_GLASS, γ_b = 0.1 kg/s, Δt = 1e-8 s, 4000 steps a phase), and stress control.

Size: N = 1000 (the thesis uses 9261). The tolerances below are for this size; measured on
relaxed snapshots of four N = 1000 samples (seeds 31–34) and two N = 4000 samples:
- isotropy: q/P = 0.031–0.048 at ν = 0.8 for N = 1000 (0.014–0.017 for N = 4000: the
  scatter falls like 1/√N); at ν = 0.75 and 0.70 it reaches 0.068 and 0.074 for N = 1000, so
  the 5 % bound is checked at ν = 0.8 only;
- F_v = g₃ ν C (eq. 5.7): g₃ = 1.235–1.256 at ν = 0.8 for N = 1000 (1.240–1.243 for
  N = 4000), within 3 % of the thesis's 1.22 but 2 % above it. It rises towards jamming
  (N = 4000: 1.25 at ν = 0.75, 1.256 at 0.70; N = 1000 up to 1.28), because the rattlers,
  which carry no contacts, are mostly small spheres;
- jamming fraction: see :func:`test_decompression_branch_shows_the_jamming_fraction`.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from graindem import GLASS, LINEAR_GLASS, InstabilityError
from graindem.measure import measure
from graindem.packing import fcc_crystal, fcc_moduli, random_sample
from graindem.protocols.base import Phase, restore, take_snapshot, velocity_gradient_for
from graindem.protocols.prepare import (
    LINEAR_OVERLAP_LIMIT,
    jamming_fraction,
    prepare,
    thesis_phases,
)
from graindem.protocols.relax import CRITERIA, relax, relaxation_damping
from graindem.protocols.servo import servo_pressure, servo_stress

N = 1000
FRACTIONS = (0.8, 0.7)
G3 = 1.22
"""g₃ for W = 3 (thesis §5.2, after Göncü, Durán & Luding 2010)."""
NU_C_GONCU = 0.665
"""ν_c of frictionless W = 3 packings (Göncü, Durán & Luding 2010: ≈ 0.665–0.67)."""


def _prepare(friction: float, seed: int):
    s = random_sample(N, mean_radius=1e-3, polydispersity=3,
                      materials=[LINEAR_GLASS.replace(friction=friction)], seed=seed)
    # At ν_max = 0.82 a frictional packing (jamming near 0.60) is 11 % in linear strain past
    # jamming; overlaps then exceed half the smaller radius, the engine's default stop.
    return prepare(s, snapshot_fractions=FRACTIONS, record_every=100, max_overlap_fraction=1.0)


def _relaxed(prep, fractions) -> dict[float, tuple]:
    """(simulation, measurement) of the relaxed snapshots at ``fractions``."""
    out = {}
    for snap in prep.snapshots:
        if snap["volume_fraction"] in fractions:
            sim = restore(snap)
            rep = relax(sim, damping=relaxation_damping(sim), max_steps=100_000,
                        check_every=1000)
            assert rep.converged, rep
            out[snap["volume_fraction"]] = (sim, rep.measurement)
    return out


@pytest.fixture(scope="module")
def frictionless():
    return _prepare(0.0, seed=31)


@pytest.fixture(scope="module")
def frictionless_static(frictionless):
    return _relaxed(frictionless, (0.8, 0.7))


@pytest.fixture(scope="module")
def frictional_static():
    return _relaxed(_prepare(0.3, seed=31), (0.7,))


def test_phases_land_exactly_on_their_targets(frictionless):
    series = frictionless.series
    ends = series.group_by("phase", maintain_order=True).agg(pl.col("volume_fraction").last())
    nu = dict(zip(ends["phase"], ends["volume_fraction"], strict=True))
    assert list(nu) == ["randomize", "compress", "relax", "compress_max", "decompress"]
    # (I + L Δt)^n = M is exact up to the rounding of n products of a 3×3 map (~n·1e-16).
    assert nu["randomize"] == pytest.approx(0.3, rel=1e-12)
    assert nu["compress"] == pytest.approx(0.5, rel=1e-11)
    assert nu["relax"] == pytest.approx(0.5, rel=1e-11)
    assert nu["compress_max"] == pytest.approx(0.82, rel=1e-11)
    assert nu["decompress"] == pytest.approx(0.5, rel=1e-11)
    assert series["step"].to_list() == sorted(series["step"].to_list())
    assert series["step"][-1] == 5 * 4000


def test_velocity_gradient_reaches_the_strain_exactly():
    strain = np.array([[2e-3, 5e-4, 0.0], [5e-4, -1e-3, 0.0], [0.0, 0.0, 3e-4]])
    dt, n = 1e-8, 4000
    step = np.eye(3) + velocity_gradient_for(np.eye(3) + strain, n, dt) * dt
    # n products of maps near I accumulate ≈ n·ε_machine of rounding (measured 9e-13).
    eps = np.finfo(float).eps
    assert np.allclose(np.linalg.matrix_power(step, n), np.eye(3) + strain, rtol=0,
                       atol=4 * n * eps)


def test_snapshots_sit_on_the_branch_and_restore_exactly(frictionless):
    snaps = frictionless.snapshots
    assert [s["volume_fraction"] for s in snaps] == list(FRACTIONS)
    for s in snaps:
        assert s["measurement"]["volume_fraction"] == pytest.approx(s["volume_fraction"],
                                                                    rel=1e-11)
    a, b = restore(snaps[0]), restore(snaps[0])
    again = take_snapshot(a, frictionless.scene)
    assert np.array_equal(again["state"]["position"], snaps[0]["state"]["position"])
    a.run(300)
    b.run(300)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.velocity, b.velocity)


def test_decompression_branch_shows_the_jamming_fraction(frictionless):
    """The contact pressure of the decompression branch falls to zero near ν_c ≈ 0.665
    (Göncü, Durán & Luding 2010, frictionless, W = 3). Measured at the thesis's rate
    (4000 steps from 0.82 to 0.5), N = 1000: ν_c = 0.657–0.660 (seeds 31–34; N = 4000:
    0.658); five times slower, 0.667 — the fast decompression leaves a dynamic tail that pulls
    the fitted root down. The bound 0.015 covers that rate effect (0.008) and the scatter
    between N = 1000 samples (0.003) with margin; it fails for packings that jam elsewhere
    (crystallised: > 0.68; frictional: ≈ 0.60)."""
    nu_c = frictionless.jamming_fraction()
    assert abs(nu_c - NU_C_GONCU) < 0.015
    branch = frictionless.branch()
    below = branch.filter(pl.col("volume_fraction") < nu_c - 0.04)
    above = branch.filter(pl.col("volume_fraction") > nu_c + 0.04)
    # Pressure → 0: it falls by two orders of magnitude across ν_c ± 0.04.
    assert below["pressure"].max() < 0.01 * above["pressure"].min()


def test_fabric_follows_g3_nu_c(frictionless_static):
    m = frictionless_static[0.8][1]
    g3 = m.fabric_trace / (m.volume_fraction * m.coordination)
    assert g3 == pytest.approx(G3, rel=0.03)


def test_prepared_packing_is_isotropic_with_a_symmetric_stress(frictionless_static):
    m = frictionless_static[0.8][1]
    assert m.deviatoric_ratio < 0.05
    for _, m in frictionless_static.values():
        # Frictionless: l ∥ f for every contact, σ symmetric to round-off.
        assert m.stress_asymmetry < 1e-12


def test_friction_lowers_coordination_and_fabric_at_the_same_volume_fraction(
        frictionless_static, frictional_static):
    """Thesis §5.3.3: packings prepared with friction have fewer contacts at the same ν.
    Measured at ν = 0.7 (N = 1000, three seeds): C = 7.22–7.31, F_v = 6.35–6.45 frictionless,
    C = 6.53, F_v = 5.83 at μ = 0.3; seed-to-seed scatter ≈ 0.05, so a difference above 0.3 is
    more than six times the scatter."""
    m0 = frictionless_static[0.7][1]
    m3 = frictional_static[0.7][1]
    assert m0.coordination - m3.coordination > 0.3
    assert m0.fabric_trace - m3.fabric_trace > 0.3
    # In a static frictional packing Σ_i τ_i = 0, and σ − σᵀ reduces to the overlap term
    # Σ δ n × f_t (relative size ⟨δ/l⟩ f_t/f_n ≈ 1e-3 here, with random signs).
    assert m3.stress_asymmetry < 1e-3
    assert m3.coordination_nonrattler > 4.0


@pytest.mark.parametrize("criterion", ["kinetic", "force"])
def test_relaxation_brings_a_shaken_crystal_back_to_equilibrium(criterion):
    """Centres of a compressed FCC crystal displaced by 1 % of the overlap, at rest: not static
    although nothing moves. Relaxation must run (the kinetic criterion counts only after a
    first chunk) and end on the lattice, whose pressure is known in closed form; at the
    default thresholds the residual displacement is ≲ 1e-4 δ, so P is exact to 1e-4."""
    r, delta = 1e-3, 2e-5
    s = fcc_crystal(3, r, material=LINEAR_GLASS, overlap=delta)
    rng = np.random.default_rng(8)
    sim = s.simulation(law="linear", dt=1e-8, background_damping=0.1,
                       position=s.position + rng.normal(0, 0.01 * delta, s.position.shape))
    assert measure(sim).unbalanced_force_ratio > 1e-2
    rep = relax(sim, criterion=criterion, damping=relaxation_damping(sim), check_every=200)
    assert rep.converged and rep.criterion == criterion
    assert rep.threshold == CRITERIA[criterion] and rep.value < rep.threshold
    assert rep.steps >= 200
    assert rep.measurement.pressure == pytest.approx(fcc_moduli(1e8, r, delta)["pressure"],
                                                     rel=1e-4)
    assert sim.background_damping == 0.1


def test_servo_holds_a_target_pressure(frictionless_static):
    sim = frictionless_static[0.7][0]
    target = 1.5 * sim.pressure()
    rep = servo_pressure(sim, target, tolerance=1e-3)
    assert rep.converged
    assert measure(sim).pressure == pytest.approx(target, rel=1e-3)
    assert rep.history.height < 30
    assert np.all(sim.velocity_gradient == 0)


def test_servo_holds_target_principal_stresses(frictionless_static):
    sim = frictionless_static[0.8][0]
    p = sim.pressure()
    rep = servo_stress(sim, [1.05 * p, p, None], tolerance=2e-3)
    assert rep.converged
    s = np.diag(np.array(rep.measurement.stress))
    assert s[0] == pytest.approx(1.05 * p, rel=2e-3) and s[1] == pytest.approx(p, rel=2e-3)


def test_jamming_fraction_of_a_straight_line_is_its_root():
    nu = np.linspace(0.6, 0.8, 41)
    p = np.clip(3e9 * (nu - 0.66), 0, None)
    branch = pl.DataFrame({"volume_fraction": nu, "pressure": p})
    assert jamming_fraction(branch) == pytest.approx(0.66, abs=1e-12)


@pytest.mark.parametrize("make, field", [
    (lambda: Phase("x", -1), "steps"),
    (lambda: Phase("x", 10, volume_fraction=0.5, strain=(1e-3, 0, 0)), "strain"),
    (lambda: Phase("x", 10, volume_fraction=1.5), "volume_fraction"),
    (lambda: Phase("x", 10, strain=[[0, 1e-3, 0], [0, 0, 0], [0, 0, 0]]), "strain"),
    (lambda: Phase("x", 0, volume_fraction=0.5), "steps"),
    (lambda: thesis_phases("dem"), "law"),
    (lambda: thesis_phases(max_fraction=0.4), "max_fraction"),
])
def test_bad_phases_name_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_snapshot_fractions_must_lie_on_the_branch():
    s = random_sample(100, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=1)
    with pytest.raises(ValueError, match="snapshot_fractions"):
        prepare(s, phases=thesis_phases(steps=10), snapshot_fractions=[0.9])
    with pytest.raises(ValueError, match="sample"):
        prepare("gas")


# ---- the overlap guard of the preparation ------------------------------------------------------
# ``python examples/prepare_full.py --particles 256`` (seed 1) stopped at step 15743, 3743 steps
# into the compression to ν_max = 0.82 (ν ≈ 0.794): a sphere of r = 0.507 mm pressed into one of
# 1.345 mm by 0.501 of its radius, over the engine's default limit of 0.5. The overlap is the
# compression's, not the step's (LINEAR_OVERLAP_LIMIT documents the measurements).

PREPARE_FULL = Path(__file__).resolve().parents[1] / "examples" / "prepare_full.py"
SMALL = dict(n=256, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=1)


@pytest.fixture(scope="module")
def prepare_full():
    spec = importlib.util.spec_from_file_location("prepare_full_example", PREPARE_FULL)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def small_example(prepare_full):
    """The example's preparation at N = 256, seed 1 (20000 steps, about 1.5 s)."""
    return prepare_full.prepare_sample(256, seed=1, states=(0.82, 0.7))


def test_the_engine_default_limit_stops_the_small_sample_in_its_compression():
    """The failing condition itself: phases 1–4 under a guard of half a radius."""
    s = random_sample(**SMALL)
    with pytest.raises(InstabilityError, match="overlap reached") as info:
        prepare(s, phases=thesis_phases("linear")[:4], max_overlap_fraction=0.5)
    assert 12_000 <= info.value.step < 16_000  # in phase 4, the compression to 0.82


def test_the_documented_example_prepares_a_small_sample(small_example):
    assert [s["volume_fraction"] for s in small_example.snapshots] == [0.82, 0.7]
    assert small_example.scene["max_overlap_fraction"] == LINEAR_OVERLAP_LIMIT
    assert small_example.simulation.volume_fraction() == pytest.approx(0.5, rel=1e-12)


@pytest.mark.parametrize("law, settings, expected", [
    ("linear", {}, LINEAR_OVERLAP_LIMIT),
    ("linear", {"max_overlap_fraction": 0.6}, 0.6),
    ("hertz", {}, None),  # the engine's 0.5: Hertz's law is a small-strain law
])
def test_the_linear_preparation_guards_at_its_own_limit_unless_told(law, settings, expected):
    material = LINEAR_GLASS if law == "linear" else GLASS
    s = random_sample(50, mean_radius=1e-3, polydispersity=3, materials=[material], seed=2)
    prep = prepare(s, law=law, phases=thesis_phases(law, steps=10)[:1], **settings)
    assert prep.scene.get("max_overlap_fraction") == expected


def test_the_raised_limit_still_stops_a_runaway_within_a_few_steps(small_example):
    """At ν = 0.82 with Δt 1.5 times the stability limit the overlaps pass 0.8 within two steps
    (as they pass 0.5): the guard still does what it is for."""
    snap = small_example.snapshots[0]
    scene = dict(snap["scene"], allow_unstable_dt=True)
    sim = restore(dict(snap, scene=scene))
    start = sim.step
    sim.dt = 1.5 * sim.stability_limit()["dt_max"]
    with pytest.raises(InstabilityError) as info:
        sim.run(1000)
    assert info.value.step - start <= 5
