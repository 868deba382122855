"""Published experiments as data (graindem.experiments) and the DEM → V_s conversion.

The conversion is checked against its definitions (ρ_bulk = ν Σ φ_s ρ_s, V_s = sqrt(G/ρ_bulk))
and the fit against exact synthetic power laws: noise-free data give α and β to rounding
(1e-10 relative, far above the ~1e-15 of the logs and well below any physical difference).
"""

from __future__ import annotations

import math

import numpy as np
import polars as pl
import pytest

from graindem.experiments import (
    EMT_MODULUS_EXPONENT,
    EMT_VELOCITY_EXPONENT,
    FINDINGS,
    MISSING,
    SOURCES,
    bulk_density,
    cha_beta,
    findings,
    missing,
    records,
    shear_wave_velocity,
    velocity_fits,
    with_shear_wave_velocity,
)

DENSITIES = {"glass": 2540.0, "rubber": 1270.0}  # Tables 5.2 and 6.2


def test_every_record_has_a_known_source_and_every_source_is_used():
    for r in (*FINDINGS, *MISSING):
        assert r.source in SOURCES
    used = {r.source for r in FINDINGS}
    assert used == set(SOURCES)
    for s in SOURCES.values():
        assert s.doi is None or s.doi.startswith("10.")
        assert s.citation and s.setup


def test_findings_state_where_they_come_from_and_ranges_are_ordered():
    for f in FINDINGS:
        assert f.statement and f.where
        if f.low is not None and f.high is not None:
            assert f.low <= f.high


def test_kim_santamarina_fit_parameters_are_recorded_as_missing():
    quantities = {m.quantity for m in missing("kim_santamarina_2008")}
    assert "alpha_beta_per_rubber_fraction" in quantities
    assert all(m.reason for m in MISSING)
    # and no finding pretends to give them
    assert not any(f.quantity.startswith("alpha_beta_per") for f in FINDINGS)


def test_published_thresholds():
    ks = {f.quantity: f for f in findings("kim_santamarina_2008")}
    assert ks["rubber_fraction_sand_controlled"].high == 0.3
    assert ks["rubber_fraction_rubber_controlled"].low == 0.6
    lee = findings("lee_dodds_santamarina_2007")[0]
    assert (lee.low, lee.high) == (0.6, 0.8)
    pnas = {f.quantity: f for f in findings("pnas_2023")}
    assert (pnas["rubber_fraction_stiffer_regime"].low,
            pnas["rubber_fraction_stiffer_regime"].high) == (0.1, 0.2)
    with pytest.raises(ValueError, match="source"):
        findings("nobody_2020")


def test_records_table_holds_findings_and_missing():
    t = records()
    assert t.height == len(FINDINGS) + len(MISSING)
    assert t.filter(pl.col("kind") == "missing").height == len(MISSING)
    assert t["citation"].null_count() == 0
    assert t.filter(pl.col("source") == "cha_2014")["doi"][0] == \
        "10.1061/(ASCE)GT.1943-5606.0001157"


def test_bulk_density():
    assert bulk_density(0.6, {"glass": 1.0}, DENSITIES) == pytest.approx(0.6 * 2540.0)
    half = bulk_density(0.64, {"glass": 0.5, "rubber": 0.5}, DENSITIES)
    assert half == pytest.approx(0.64 * 0.5 * (2540.0 + 1270.0), rel=1e-15)
    assert bulk_density(0.64, [0.5, 0.5], [2540.0, 1270.0]) == pytest.approx(half, rel=1e-15)
    np.testing.assert_allclose(bulk_density(np.array([0.6, 0.7]), [1.0], [2000.0]),
                               [1200.0, 1400.0], rtol=1e-15)


@pytest.mark.parametrize(("args", "field"), [
    ((0.6, {"glass": 0.5, "rubber": 0.4}, DENSITIES), "solid_fractions"),
    ((0.6, {"sand": 1.0}, DENSITIES), "densities"),
    ((0.6, [1.0], DENSITIES), "densities"),
    ((0.6, [0.5, 0.5], [2540.0]), "densities"),
    ((1.2, [1.0], [2540.0]), "volume_fraction"),
    ((0.6, [1.0], [-1.0]), "densities"),
])
def test_bulk_density_bad_input(args, field):
    with pytest.raises(ValueError, match=field):
        bulk_density(*args)


def test_shear_wave_velocity_inverts_g_equals_rho_v_squared():
    rho = 0.62 * 2540.0
    assert shear_wave_velocity(rho * 150.0**2, rho) == pytest.approx(150.0, rel=1e-15)
    v = shear_wave_velocity([0.0, -1.0, 4.0], 1.0)
    assert np.isnan(v[0]) and np.isnan(v[1]) and v[2] == 2.0
    with pytest.raises(ValueError, match="density"):
        shear_wave_velocity(1.0, 0.0)


def test_cha_relation():
    assert cha_beta(1.0) == pytest.approx(0.73)
    assert cha_beta(100.0) == pytest.approx(0.73 - 0.54)
    assert cha_beta(10 ** (0.73 / 0.27)) == pytest.approx(0.0, abs=1e-14)
    with pytest.raises(ValueError, match="alpha"):
        cha_beta(0.0)


def synthetic_rows(alpha, beta, rubber_fraction, nu=0.64):
    """DEM-like rows whose V_s = α (P/1 kPa)^β exactly: G = ρ_bulk V_s²."""
    p = np.logspace(3.5, 6.5, 7)
    rho = nu * ((1 - rubber_fraction) * 2540.0 + rubber_fraction * 1270.0)
    g = rho * (alpha * (p / 1e3) ** beta) ** 2
    return pl.DataFrame({"rubber_fraction": rubber_fraction, "nu": nu, "P": p, "G": g})


def test_velocity_fits_recover_alpha_beta_and_place_them():
    table = pl.concat([synthetic_rows(120.0, 0.21, 0.0), synthetic_rows(60.0, 0.26, 0.3)])
    fits = velocity_fits(table, DENSITIES).sort("rubber_fraction")
    assert fits["alpha"].to_list() == pytest.approx([120.0, 60.0], rel=1e-10)
    assert fits["beta"].to_list() == pytest.approx([0.21, 0.26], rel=1e-10)
    assert fits["n"].to_list() == [7, 7]
    expected_cha = [0.73 - 0.27 * math.log10(120.0), 0.73 - 0.27 * math.log10(60.0)]
    assert fits["beta_cha"].to_list() == pytest.approx(expected_cha, rel=1e-10)
    assert fits["beta_minus_cha"].to_list() == pytest.approx(
        [0.21 - expected_cha[0], 0.26 - expected_cha[1]], rel=1e-9)
    assert fits["beta_emt"].to_list() == [1 / 6, 1 / 6]


def test_emt_modulus_exponent_maps_to_the_velocity_exponent():
    # G = G0 (P/P0)^{1/3} at fixed ν: V_s ∝ P^{1/6}
    p = np.logspace(4, 7, 6)
    table = pl.DataFrame({"nu": 0.64, "P": p, "G": 3e8 * (p / 1e5) ** EMT_MODULUS_EXPONENT})
    fits = velocity_fits(table, DENSITIES, by=None)
    assert fits["beta"][0] == pytest.approx(EMT_VELOCITY_EXPONENT, rel=1e-10)
    assert fits["beta_minus_emt"][0] == pytest.approx(0.0, abs=1e-10)


def test_composition_from_phi_columns_or_rho_bulk_agrees():
    base = synthetic_rows(80.0, 0.2, 0.4)
    with_phi = base.with_columns(phi_glass=pl.lit(0.6), phi_rubber=pl.lit(0.4))
    a = with_shear_wave_velocity(base, DENSITIES)
    b = with_shear_wave_velocity(with_phi, DENSITIES)
    c = with_shear_wave_velocity(base.with_columns(rho_bulk=a["rho_bulk"]), DENSITIES)
    np.testing.assert_allclose(b["rho_bulk"], a["rho_bulk"], rtol=1e-15)
    np.testing.assert_allclose(c["Vs"], a["Vs"], rtol=1e-15)
    assert a["rho_bulk"][0] == pytest.approx(0.64 * (0.6 * 2540.0 + 0.4 * 1270.0))


def test_velocity_table_bad_input():
    t = synthetic_rows(80.0, 0.2, 0.0)
    with pytest.raises(ValueError, match="'G'"):
        with_shear_wave_velocity(t.drop("G"), DENSITIES)
    with pytest.raises(ValueError, match="'nu'"):
        with_shear_wave_velocity(t.drop("nu"), DENSITIES)
    with pytest.raises(ValueError, match="'rubber'"):
        with_shear_wave_velocity(t, {"glass": 2540.0})
    with pytest.raises(ValueError, match="'P'"):
        velocity_fits(t.drop("P"), DENSITIES)
