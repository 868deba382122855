"""The qualitative findings of the thesis on small samples with fixed seeds (chapters 5–6).

(a) linear law (§5.3.3): B* rises with ν for every μ; at fixed ν, G* falls as μ rises
    (among frictional packings: μ = 0 has no tangential springs); against F_v the B* curves
    of the frictional μ collapse and the G* curves do not;
(b) Hertz law (§5.4.3): B ∝ P^b and G ∝ P^g with exponents near 1/3–1/2;
(c) glass–rubber mixtures (§6.2): at fixed ν the pressure, B and G fall as the rubber
    fraction rises.

Sizes. N = 216 spheres (W = 3) is the smallest sample whose probed states stay well away from
isostaticity: at ν ≥ 0.66 the coordination is 5.4–9 (frictionless jamming needs 6 − 12/N ≈ 5.94,
frictional 4), about 600–1000 contacts, so the moduli are those of a rigid network and not of a
few floppy chains. The preparation is the thesis's (§5.3.1: 4000 steps a phase for the linear
law, 20000 for Hertz, §5.4.2) and costs a few seconds at this N. The linear law is probed
dynamically (§5.3.2: relaxation, both signs of each increment), capped at 20000 steps a
relaxation instead of 200000, which leaves loading and unloading moduli within 1e-3 of each
other. Hertz glass and the mixtures are probed by linear response (FIRE to max|F|/⟨f⟩ < 1e-9,
then the tangent stiffness of the contact network, :mod:`graindem.protocols.linear_response`):
their damped relaxations do not reach a static state in any affordable number of steps (a
Hertz glass contact oscillates over ~2000 steps of Δt = 1e-8 s, a rubber one over ~1e5).
Each sample takes 10–30 s on one core; each test (two workers) under a minute.
"""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from graindem.fits import power_law_fit
from graindem.studies import Study, Sweep

pytestmark = pytest.mark.slow


def _phases(steps: int, nu_max: float) -> list[dict]:
    """The phases of §5.3.1, ``steps`` each, decompressing from ``nu_max`` to 0.6."""
    return [{"name": "randomize", "steps": steps},
            {"name": "compress", "steps": steps, "volume_fraction": 0.5},
            {"name": "relax", "steps": steps},
            {"name": "compress", "steps": steps, "volume_fraction": nu_max},
            {"name": "decompress", "steps": steps, "volume_fraction": 0.6}]


def _run(study: Study, tmp_path_factory) -> pl.DataFrame:
    result = Sweep(study, tmp_path_factory.mktemp(study.name)).run(workers=2, progress=False)
    assert not result.failed
    return result.table


# ---- (a) linear law, friction --------------------------------------------------------------

FRICTION_STATES = (0.80, 0.74, 0.68)


@pytest.fixture(scope="module")
def friction_table(tmp_path_factory) -> pl.DataFrame:
    study = Study(
        name="findings_friction", materials={"glass": "linear_glass"},
        contact={"law": "linear", "max_overlap_fraction": 0.8},
        packing={"particles": 216}, prepare={"phases": _phases(4000, 0.82)},
        probe={"relaxation": {"max_steps": 20000}},
        sweep={"friction": [0.0, 0.5], "volume_fraction": list(FRICTION_STATES), "seeds": [1]})
    return _run(study, tmp_path_factory)


def test_bulk_modulus_rises_with_volume_fraction(friction_table):
    for mu, part in friction_table.group_by("friction"):
        b = part.sort("volume_fraction")["bulk_modulus_star"].to_numpy()
        assert np.all(np.diff(b) > 0), (mu, b)


@pytest.mark.xfail(strict=True, reason=(
    "measured the other way between μ = 0 and μ = 0.5: μ = 0 carries no tangential springs, "
    "and G* jumps up from μ = 0 to 0.1 before it falls with μ (N = 512, ν = 0.80: G* = 0.153, "
    "0.310, 0.240, 0.225 for μ = 0, 0.1, 0.5, 1); see docs/results.md and the frictional test "
    "below"))
def test_shear_modulus_falls_with_friction_at_fixed_volume_fraction(friction_table):
    for nu in FRICTION_STATES:
        at = friction_table.filter((pl.col("volume_fraction") - nu).abs() < 1e-3)
        g = at.sort("friction")["shear_modulus_star"].to_numpy()
        assert len(g) == 2 and g[1] < g[0], (nu, g)


FRICTIONAL_STATES = (0.80, 0.77, 0.74, 0.71, 0.68)
"""Five states, so that the two friction curves overlap over most of their F_v range."""


@pytest.fixture(scope="module")
def frictional_table(tmp_path_factory) -> pl.DataFrame:
    """Frictional packings only, μ = 0.1 and 1: the only friction values the thesis names are
    1e-4 and 1 (Fig. 5.3), both with tangential springs."""
    study = Study(
        name="findings_frictional", materials={"glass": "linear_glass"},
        contact={"law": "linear", "max_overlap_fraction": 0.8},
        packing={"particles": 216}, prepare={"phases": _phases(4000, 0.82)},
        probe={"relaxation": {"max_steps": 20000}},
        sweep={"friction": [0.1, 1.0], "volume_fraction": list(FRICTIONAL_STATES), "seeds": [1]})
    return _run(study, tmp_path_factory)


def test_shear_modulus_falls_with_friction_among_frictional_packings(frictional_table):
    for nu in FRICTIONAL_STATES:
        at = frictional_table.filter((pl.col("volume_fraction") - nu).abs() < 1e-3)
        g = at.sort("friction")["shear_modulus_star"].to_numpy()
        assert len(g) == 2 and g[1] < g[0], (nu, g)


def _spread(curves: list[np.ndarray]) -> float:
    """The mean over abscissae of (max − min)/mean across the curves (one row per curve)."""
    y = np.array(curves)
    return float(np.mean((y.max(axis=0) - y.min(axis=0)) / y.mean(axis=0)))


def _spreads(table: pl.DataFrame, modulus: str) -> tuple[float, float]:
    """The spread of ``modulus`` across μ against ν (the probed states, common to every μ) and
    against F_v (each curve interpolated linearly at five abscissae spanning the F_v range all
    curves share)."""
    curves = [part.sort("volume_fraction") for _, part in table.group_by("friction")]
    fabric = [c["fabric_trace"].to_numpy() for c in curves]
    at = np.linspace(max(f.min() for f in fabric), min(f.max() for f in fabric), 5)
    against_nu = _spread([c[modulus].to_numpy() for c in curves])
    against_fv = _spread([np.interp(at, f, c[modulus].to_numpy())
                          for f, c in zip(fabric, curves, strict=True)])
    return against_nu, against_fv


def test_bulk_modulus_collapses_on_fabric_and_shear_modulus_does_not(frictional_table):
    """Thesis Figs. 5.4b–5.5b: against F_v the B* curves of all μ fall on one (F_v carries the
    μ-dependence of B* through the coordination), the G* curves do not (sliding and tangential
    springs act in shear at fixed fabric). Two orderings, no fitted tolerance: F_v must bring
    the μ curves of B* closer than ν does, and G*'s spread against F_v must stay at least twice
    B*'s. Measured on seeds 0, 1, 2 at this size: B* spreads 6.3–11 % against ν and 3.0–5.7 %
    against F_v (at most 0.52 of the ν spread), G* 17–29 % against F_v (3.0–8.1 times B*'s);
    seed 1 gives 0.111, 0.045 and 0.288 (docs/results.md)."""
    b_nu, b_fv = _spreads(frictional_table, "bulk_modulus_star")
    _, g_fv = _spreads(frictional_table, "shear_modulus_star")
    assert b_fv < b_nu, (b_fv, b_nu)
    assert g_fv > 2.0 * b_fv, (g_fv, b_fv)


# ---- (b) Hertz law, power laws of the pressure -------------------------------------------

LINEAR_RESPONSE = {"method": "linear_response", "ftol": 1e-9, "relaxation": {"max_steps": 60000}}
"""The probe of (b) and (c): FIRE to max|F|/⟨f⟩ < 1e-9 (at most 60000 iterations), then the
linear response of the relaxed contact network."""


def _static(table: pl.DataFrame) -> None:
    """Every probed state reached FIRE's tolerance and every solve of the response converged:
    the moduli are those of a static packing."""
    assert table["method"].unique().to_list() == ["linear_response"]
    assert table["relaxed"].all() and table["response_converged"].all(), table.select(
        "volume_fraction", "relaxed", "relaxation_residual", "response_converged")


HERTZ_STATES = (0.80, 0.77, 0.74, 0.71, 0.68, 0.66)
T_975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306}
"""Student's t quantile 0.975 by degrees of freedom: a two-sided 95 % interval of a slope."""
BAND = (0.25, 2.0 / 3.0)
"""Where the exponents may lie: 1/3 is a Hertz contact network of fixed fabric (EMT); contacts
gained with pressure raise it, up to the 2/3 of G for frictionless Hertz spheres at jamming
(G/B ∝ ΔC ∝ P^(1/3)). Below 1/4 a packing would stiffen more slowly than its contacts."""


@pytest.fixture(scope="module")
def hertz_table(tmp_path_factory) -> pl.DataFrame:
    study = Study(
        name="findings_hertz", materials={"glass": "glass"}, contact={"law": "hertz"},
        packing={"particles": 216, "mean_radius": 2e-3}, prepare={"phases": _phases(20000, 0.82)},
        probe=LINEAR_RESPONSE,
        sweep={"friction": [0.5], "volume_fraction": list(HERTZ_STATES), "seeds": [1]})
    return _run(study, tmp_path_factory)


def _exponent_interval(table: pl.DataFrame, modulus: str) -> tuple[float, float, float]:
    """(b, low, high): the exponent of y = a P^b and its two-sided 95 % interval."""
    _static(table)
    p = table["pressure"].to_numpy()
    y = table[modulus].to_numpy()
    assert np.all(np.diff(y[np.argsort(p)]) > 0), "the modulus rises with P"
    fit = power_law_fit(p, y, x_ref=float(np.exp(np.mean(np.log(p)))))
    half_width = T_975[fit.n - 2] * fit.b_err    # Student t, n − 2 degrees of freedom
    return fit.b, fit.b - half_width, fit.b + half_width


@pytest.mark.parametrize("modulus", ["bulk_modulus", "shear_modulus"])
def test_hertz_moduli_are_sublinear_power_laws_of_pressure(hertz_table, modulus):
    b, low, high = _exponent_interval(hertz_table, modulus)
    assert BAND[0] <= low and high <= BAND[1], (modulus, b, low, high)


@pytest.mark.parametrize("modulus", [
    pytest.param("bulk_modulus", marks=pytest.mark.xfail(strict=True, reason=(
        "measured by linear response of FIRE-relaxed states b = 0.525 ± 0.007 (95 % interval "
        "0.505–0.544), above the thesis's 0.4, as the dynamic probe found: the coordination "
        "rises from 5.7 to 7.6 over P = 1.4e8–9e8 Pa and even the affine B has b = 0.50, so "
        "the exponent is set by contacts gained with pressure, not by the probe; see "
        "docs/results.md"))),
    "shear_modulus",
])
def test_hertz_exponents_lie_between_emt_and_one_half(hertz_table, modulus):
    """The thesis's b ≈ 0.4, g ≈ 0.35 lie between the EMT 1/3 and 1/2: the 95 % interval of
    the exponent must reach into [1/3, 1/2]."""
    b, low, high = _exponent_interval(hertz_table, modulus)
    assert low <= 0.5 and high >= 1.0 / 3.0, (modulus, b, low, high)


# ---- (c) glass–rubber mixtures -------------------------------------------------------------

RUBBER_STATES = (0.70, 0.68)
"""Above jamming of W = 3 spheres (ν_c ≈ 0.65 frictionless, lower with friction) yet low
enough for rubber: at ν = 0.70 a 50 % mixture compressed to 0.72 already has rubber overlaps
of 0.4 of the smaller radius, so the guard is raised to a full radius (the Hertz law is then
used beyond small strain, as the thesis's compression of rubber to ν = 0.82 implies)."""
RUBBER_FRICTION = 0.5
"""Table 6.2 gives both materials a tangential stiffness but no friction coefficient; μ = 0.5
is assumed, as in ``examples/glass_rubber.toml``. Frictionless mixtures are not the thesis's
case, and at N = 216 they are not a usable test of it: the converged minimum FIRE finds
depends on its step cap, with G_xy of the 50 % mixture between 0.8e6 and 3.2e6 Pa (and
tangent moduli of either sign) against 0.7e6 to 1.1e6 Pa for pure rubber at ν = 0.70, and
with the probe's own relaxation the mixture's G_xy (1.13e6 Pa) is not below pure rubber's
(1.17e6 Pa) (docs/results.md)."""


@pytest.fixture(scope="module")
def rubber_table(tmp_path_factory) -> pl.DataFrame:
    study = Study(
        name="findings_rubber", materials={"glass": "glass", "rubber": "rubber_1"},
        composition={"fractions": {"glass": 1.0}, "rubber": "rubber"},
        contact={"law": "hertz", "max_overlap_fraction": 1.0},
        packing={"particles": 216, "mean_radius": 2e-3}, prepare={"phases": _phases(20000, 0.72)},
        probe=LINEAR_RESPONSE,
        sweep={"friction": [RUBBER_FRICTION], "rubber_fraction": [0.0, 0.5, 1.0],
               "volume_fraction": list(RUBBER_STATES), "seeds": [1]})
    return _run(study, tmp_path_factory)


def _at(table: pl.DataFrame, nu: float) -> pl.DataFrame:
    return table.filter((pl.col("volume_fraction") - nu).abs() < 1e-3).sort("rubber_fraction")


def test_rubber_lowers_pressure_at_fixed_volume_fraction(rubber_table):
    for nu in RUBBER_STATES:
        p = _at(rubber_table, nu)["pressure"].to_numpy()
        assert len(p) == 3 and np.all(p > 0) and np.all(np.diff(p) < 0), (nu, p)


@pytest.mark.parametrize("modulus", ["bulk_modulus", "shear_modulus"])
def test_rubber_lowers_moduli_at_fixed_volume_fraction(rubber_table, modulus):
    _static(rubber_table)
    for nu in RUBBER_STATES:
        v = _at(rubber_table, nu)[modulus].to_numpy()
        assert len(v) == 3 and np.all(v > 0) and np.all(np.diff(v) < 0), (nu, v)
