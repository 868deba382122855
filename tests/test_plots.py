"""Thesis figures from tables (graindem.plots): every figure is written as a non-empty PNG from a
small synthetic table, and the power-law exponents printed in the legends are those of the
synthetic data (within the printed uncertainty) and of graindem.fits on the same rows. Rows
that are not valid measurements (not relaxed, response not converged, unjammed) are drawn as
grey crosses and change no fit and no line; tables without those columns are drawn as before.
"""

from __future__ import annotations

import re

import numpy as np
import polars as pl
import pytest
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from graindem import plots
from graindem.experiments import velocity_fits
from graindem.fits import format_uncertain, power_law_fit

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DENSITIES = {"glass": 2540.0, "rubber": 1270.0}


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > 10_000   # two panels with axes, markers and text: tens of kB


def legend_texts(fig, panel=0):
    legend = fig.axes[panel].get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def printed_exponents(fig, symbol, panel=0):
    """(value, error) of every 'symbol = v ± e' in the legend of ``panel``."""
    out = []
    for text in legend_texts(fig, panel):
        m = re.search(rf"{symbol} = ([-0-9.]+) ± ([0-9.]+)", text)
        if m:
            out.append((float(m.group(1)), float(m.group(2))))
    return out


def hertz_table(seed=0, sigma=0.02):
    """B ∝ P^b, G ∝ P^g with 2 % log-normal scatter: μ = 0 (1/3, 1/3), μ = 0.5 (0.40, 0.35)."""
    rng = np.random.default_rng(seed)
    p = np.logspace(4, 7, 10)
    frames = []
    for mu, b, g in ((0.0, 1 / 3, 1 / 3), (0.5, 0.40, 0.35)):
        frames.append(pl.DataFrame({
            "friction": mu, "pressure": p,
            "bulk_modulus": 1e8 * (p / 1e5) ** b * np.exp(rng.normal(0, sigma, len(p))),
            "shear_modulus": 4e7 * (p / 1e5) ** g * np.exp(rng.normal(0, sigma, len(p))),
            "fabric_trace": 3.0 + 0.1 * np.log10(p), "volume_fraction": 0.6 + 0.01 * np.log10(p),
            "bulk_modulus_star": None, "shear_modulus_star": None, "pressure_star": None,
        }))
    return pl.concat(frames)


def test_thesis_columns_maps_long_names():
    t = plots.thesis_columns(hertz_table())
    for c in ("mu", "P", "B", "G", "Fv", "B_star"):
        assert c in t.columns
    both = pl.DataFrame({"P": [1.0], "pressure": [2.0]})
    assert plots.thesis_columns(both).columns == ["P", "pressure"]


@pytest.mark.parametrize(("figure", "column", "symbol", "exponents"), [
    (plots.fig_5_6, "bulk_modulus", "b", (1 / 3, 0.40)),
    (plots.fig_5_7, "shear_modulus", "g", (1 / 3, 0.35)),
])
def test_hertz_power_law_exponents_in_the_legend(tmp_path, figure, column, symbol, exponents):
    table = hertz_table()
    out = tmp_path / "fig.png"
    fig = figure(table, out)
    assert_png(out)
    printed = printed_exponents(fig, symbol)
    assert len(printed) == 2
    for (value, err), text, mu, true in zip(printed, legend_texts(fig), (0.0, 0.5), exponents,
                                            strict=True):
        rows = table.filter(pl.col("friction") == mu)
        f = power_law_fit(rows["pressure"].to_numpy(), rows[column].to_numpy())
        assert text.endswith(f"{symbol} = {format_uncertain(f.b, f.b_err)}")
        # 2 % scatter, 10 points over 3 decades: se = 0.02/√(S_xx = 48.6) ≈ 0.003; |b̂ − b| < 4 se
        # fails with probability 0.004 (t with 8 dof), and this seed is fixed
        assert abs(value - true) < 4 * err
    assert fig.axes[0].get_xscale() == "log" and fig.axes[0].get_yscale() == "log"


def test_legend_prints_the_fit_of_the_same_rows_exactly():
    table = hertz_table(seed=3)
    fig = plots.fig_5_6(table)
    texts = legend_texts(fig)
    for mu, text in zip((0.0, 0.5), texts, strict=True):
        rows = table.filter(pl.col("friction") == mu)
        f = power_law_fit(rows["pressure"].to_numpy(), rows["bulk_modulus"].to_numpy())
        assert text == f"μ = {mu:g}: b = {format_uncertain(f.b, f.b_err)}"


def test_fit_range_restricts_the_fit():
    # below P = 1e5 the synthetic moduli follow another law; fitting only above recovers 0.4
    p = np.logspace(3, 7, 17)
    b = np.where(p < 1e5, 1e8 * (p / 1e5) ** 0.8, 1e8 * (p / 1e5) ** 0.4)
    t = pl.DataFrame({"P": p, "B": b, "Fv": np.linspace(2, 4, len(p))})
    full = printed_exponents(plots.fig_5_6(t), "b")
    assert len(full) == 1 and full[0][0] > 0.5      # the kink: half the points have 0.8
    text = legend_texts(plots.fig_5_6(t, fit_range=(1e5, 1e7)))[0]
    assert text == "b = 0.4"                                 # exact data: no error printed


def linear_table():
    """B* and G* against ν and F_v for three μ and two seeds (F_v = 20 (ν − ν_J(μ)))."""
    rows = []
    for mu in (0.0, 0.1, 1.0):
        for nu in np.linspace(0.64, 0.82, 7):
            fv = 20 * (nu - 0.62 + 0.02 * mu)
            for seed in (1, 2):
                rows.append({"friction": mu, "volume_fraction": nu, "seed": seed,
                             "fabric_trace": fv, "bulk_modulus_star": 0.2 * fv,
                             "shear_modulus_star": 0.05 * fv / (1 + mu)})
    return pl.DataFrame(rows)


@pytest.mark.parametrize("figure", [plots.fig_5_4, plots.fig_5_5])
def test_moduli_vs_volume_fraction_and_fabric(tmp_path, figure):
    out = tmp_path / "fig.png"
    fig = figure(linear_table(), out)
    assert_png(out)
    assert legend_texts(fig, 0) == ["μ = 0", "μ = 0.1", "μ = 1"]
    assert fig.axes[0].get_xlabel() == "volume fraction ν"
    assert fig.axes[1].get_xlabel() == "isotropic fabric $F_v$"


def test_rows_without_values_are_left_out_and_none_at_all_is_an_error():
    t = plots.thesis_columns(hertz_table())     # Hertz: no k*, so B* is null everywhere
    with pytest.raises(ValueError, match="'B_star'"):
        plots.fig_5_4(t)
    with pytest.raises(ValueError, match="column 'Fv' needed by Fig. 5.4"):
        plots.fig_5_4(t.drop("Fv"))


def amplitude_scan_wide():
    """The probe's amplitude-scan columns: B, G loading/unloading and k*."""
    rows = []
    for mu in (1e-4, 1.0):
        for a in np.logspace(-7, -2, 6):
            rows.append({"friction": mu, "amplitude": a, "stiffness_scale": 5e10,
                         "bulk_modulus_loading": 2e10 * (1 + 50 * a),
                         "bulk_modulus_unloading": 2e10 * (1 - 30 * a),
                         "shear_modulus_loading": 4e9 * (1 + 80 * a),
                         "shear_modulus_unloading": 4e9 * (1 - 80 * a)})
    return pl.DataFrame(rows)


def test_fig_5_3_from_the_probe_columns(tmp_path):
    out = tmp_path / "fig53.png"
    fig = plots.fig_5_3(amplitude_scan_wide(), out)
    assert_png(out)
    texts = legend_texts(fig, 0)
    assert texts == ["μ = 0.0001, loading", "μ = 0.0001, unloading", "μ = 0.0001, reversible",
                     "μ = 1, loading", "μ = 1, unloading", "μ = 1, reversible"]
    # the reversible curve is the mean of loading and unloading: B* = 0.4 (1 + 10 a)
    line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label() == "μ = 1, reversible")
    a, y = line.get_data()
    np.testing.assert_allclose(y, 0.4 * (1 + 10 * np.asarray(a)), rtol=1e-12)
    assert fig.axes[0].get_xscale() == "log"


def test_fig_5_3_from_a_sign_column():
    long = plots.loading_unloading(amplitude_scan_wide())
    signed = long.with_columns(pl.when(pl.col("sign") == "loading").then(1).otherwise(-1)
                               .alias("sign"))
    fig = plots.fig_5_3(signed)
    assert len(legend_texts(fig, 1)) == 6
    with pytest.raises(ValueError, match="sign"):
        plots.fig_5_3(signed.with_columns(pl.lit(0).alias("sign")))
    with pytest.raises(ValueError, match="bulk_modulus_loading"):
        plots.fig_5_3(pl.DataFrame({"amplitude": [1e-6], "B_star": [0.4]}))


def mixture_table():
    """P(ν), B(P), G(P) per rubber fraction; three rubbers at 50 % (Fig. 6.1 b)."""
    rows = []
    exps = {0.0: (0.40, 0.36), 0.3: (0.42, 0.38), 1.0: (0.45, 0.41), 0.5: (0.43, 0.39)}
    for rf, (b, g) in exps.items():
        for rubber in (["rubber 1", "rubber 2", "rubber 3"] if rf == 0.5 else ["rubber 1"]):
            k = int(rubber[-1])
            for nu in np.linspace(0.62, 0.8, 8):
                p = 1e7 * (1.01 - rf) * k ** (rf / 2) * (nu - 0.6) ** 1.5
                rows.append({"rubber_fraction": rf, "rubber_stiffness": None if rf == 0
                             else rubber, "volume_fraction": nu, "pressure": p,
                             "bulk_modulus": 1e9 * (1.01 - rf) * (p / 1e5) ** b,
                             "shear_modulus": 3e8 * (1.01 - rf) * (p / 1e5) ** g,
                             "fabric_trace": 2 + 10 * (nu - 0.6)})
    return pl.DataFrame(rows), exps


def test_fig_6_1_per_rubber_fraction_and_per_rubber(tmp_path):
    table, _ = mixture_table()
    out = tmp_path / "fig61.png"
    fig = plots.fig_6_1(table, out)
    assert_png(out)
    assert legend_texts(fig, 0) == ["rubber 0 %", "rubber 30 %", "rubber 50 %", "rubber 100 %"]
    assert legend_texts(fig, 1) == ["rubber 1", "rubber 2", "rubber 3"]
    assert fig.axes[0].get_yscale() == "log"
    # without a rubber name panel (b) says there is nothing to draw
    fig = plots.fig_6_1(table.drop("rubber_stiffness"))
    assert "no rows" in fig.axes[1].texts[0].get_text()


@pytest.mark.parametrize(("figure", "symbol", "index"), [
    (plots.fig_6_2, "b", 0), (plots.fig_6_3, "g", 1)])
def test_mixture_moduli_exponents_per_rubber_fraction(tmp_path, figure, symbol, index):
    table, exps = mixture_table()
    table = table.filter(pl.col("rubber_stiffness").is_null()
                         | (pl.col("rubber_stiffness") == "rubber 1"))
    out = tmp_path / "fig.png"
    fig = figure(table, out)
    assert_png(out)
    texts = legend_texts(fig)
    for rf, text in zip(sorted(exps), texts, strict=True):
        assert text.startswith(f"rubber {100 * rf:g} %: {symbol} = ")
        # exact power laws: the exponent is printed alone, to 4 significant digits
        assert float(text.split(" = ")[1]) == pytest.approx(exps[rf][index], abs=5e-5)
    assert fig.axes[1].get_yscale() == "log"


def test_shear_wave_velocity_figure(tmp_path):
    table, _ = mixture_table()
    table = table.filter(pl.col("rubber_stiffness").is_null()
                         | (pl.col("rubber_stiffness") == "rubber 1"))
    out = tmp_path / "vs.png"
    fig = plots.fig_shear_wave_velocity(table, DENSITIES, out)
    assert_png(out)
    fits = velocity_fits(plots.thesis_columns(table), DENSITIES).sort("rubber_fraction")
    texts = legend_texts(fig, 0)
    for f, text in zip(fits.iter_rows(named=True), texts, strict=True):
        assert f"β = {format_uncertain(f['beta'], f['beta_err'])}" in text
        assert f"α = {format_uncertain(f['alpha'], f['alpha_err'])} m/s" in text
    right = legend_texts(fig, 1)
    assert right[0].startswith("Cha et al. 2014") and "1/6" in right[1]
    caption = fig.texts[-1].get_text()
    assert "Kim & Santamarina 2008: alpha beta per rubber fraction" in caption
    assert "oedometer" in caption


# ---- rows that are not valid measurements ----------------------------------------------------

VALID = {"relaxed": True, "response_converged": True, "contact_count": 600,
         "coordination_nonrattler": 6.5, "friction": 0.0, "particles": 256}
"""Columns of a relaxed, converged, jammed frictionless state (C* = 6.5 > 6 − 12/256)."""
BAD_PRESSURE, BAD_MODULUS = 3e5, 1e13    # inside the fitted span, five decades above the curve


def modulus_table(columns=None):
    """B ∝ P^0.4 with 3 % log-normal scatter at 8 pressures (long names), plus ``columns``."""
    rng = np.random.default_rng(7)
    p = np.logspace(4, 7, 8)
    b = 1e8 * (p / 1e5) ** 0.4 * np.exp(rng.normal(0, 0.03, len(p)))
    return pl.DataFrame({"pressure": p, "bulk_modulus": b}).with_columns(
        **{k: pl.lit(v) for k, v in (columns or {}).items()})


def with_bad_row(good, **columns):
    """``good`` with one row at (BAD_PRESSURE, BAD_MODULUS) and ``columns`` set, sorted by P."""
    bad = good.head(1).with_columns(pressure=pl.lit(BAD_PRESSURE),
                                    bulk_modulus=pl.lit(BAD_MODULUS),
                                    **{k: pl.lit(v) for k, v in columns.items()})
    return pl.concat([good, bad], how="vertical_relaxed").sort("pressure")


def polyfit_power_law(x, y):
    """(a at the geometric mean of x, b) by numpy's least squares on log–log."""
    x_ref = np.exp(np.mean(np.log(x)))
    b, log_a = np.polyfit(np.log(x / x_ref), np.log(y), 1)
    return np.exp(log_a), b


def new_axes():
    return Figure().add_subplot()


def excluded_lines(ax):
    return [ln for ln in ax.get_lines() if ln.get_label() == plots.EXCLUDED_LABEL]


def assert_excluded_drawn(ax, x, y):
    """One grey-cross artist at exactly (x, y), in the legend, and no other line through y."""
    (cross,) = excluded_lines(ax)
    assert cross.get_marker() == "x" and cross.get_linestyle() == "None"
    assert to_rgba(cross.get_color()) == to_rgba("grey")
    np.testing.assert_array_equal(cross.get_xydata(), np.column_stack([x, y]))
    assert legend_texts(ax.figure, ax.figure.axes.index(ax))[-1] == plots.EXCLUDED_LABEL
    for line in ax.get_lines():
        if line is not cross:
            assert not np.isin(np.asarray(line.get_ydata(), dtype=float), y).any()


@pytest.mark.parametrize("bad", [
    {"relaxed": False}, {"response_converged": False}, {"contact_count": 0},
    {"coordination_nonrattler": 5.9},          # frictionless, N = 256: below 6 − 12/256
], ids=["not_relaxed", "response_not_converged", "no_contacts", "hypostatic"])
def test_curves_fit_leaves_out_rows_that_are_not_valid_measurements(bad):
    good = modulus_table(VALID)
    ax = new_axes()
    fits = plots.curves(ax, with_bad_row(good, **bad), "pressure", "bulk_modulus", logx=True,
                        logy=True, fit=True)
    a, b = polyfit_power_law(good["pressure"].to_numpy(), good["bulk_modulus"].to_numpy())
    f = fits[None]
    assert f.n == good.height
    assert f.b == pytest.approx(b, rel=1e-10, abs=1e-12)
    assert f.a == pytest.approx(a, rel=1e-10)
    assert_excluded_drawn(ax, [BAD_PRESSURE], [BAD_MODULUS])
    markers = next(ln for ln in ax.get_lines() if ln.get_marker() == "o")
    np.testing.assert_array_equal(markers.get_ydata(), good["bulk_modulus"].to_numpy())


def test_curves_without_the_columns_draws_and_fits_every_row_as_before():
    table = with_bad_row(modulus_table())          # no relaxed/converged/jamming columns
    ax = new_axes()
    fits = plots.curves(ax, table, "pressure", "bulk_modulus", logx=True, logy=True, fit=True)
    a, b = polyfit_power_law(table["pressure"].to_numpy(), table["bulk_modulus"].to_numpy())
    assert fits[None].b == pytest.approx(b, rel=1e-10)
    assert fits[None].a == pytest.approx(a, rel=1e-10)
    assert fits[None].n == table.height
    assert not excluded_lines(ax)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        fits[None].exponent_label("b")]
    # all rows flagged valid draw the very same artists
    flagged = new_axes()
    plots.curves(flagged, table.with_columns(**{k: pl.lit(v) for k, v in VALID.items()}),
                 "pressure", "bulk_modulus", logx=True, logy=True, fit=True)
    assert len(flagged.get_lines()) == len(ax.get_lines()) == 3   # fit, markers, mean
    for mine, theirs in zip(flagged.get_lines(), ax.get_lines(), strict=True):
        np.testing.assert_array_equal(mine.get_xydata(), theirs.get_xydata())
        assert (mine.get_marker(), mine.get_linestyle(), mine.get_color()) == \
            (theirs.get_marker(), theirs.get_linestyle(), theirs.get_color())


@pytest.mark.parametrize(("row", "valid"), [
    ({"x": 1.0}, True),                                        # no information
    ({"relaxed": False}, False), ({"relaxed": None}, True), ({"relaxed": 0}, False),
    ({"response_converged": False}, False),
    ({"pressure": 0.0}, False), ({"P": -1.0}, False), ({"pressure": 1e3}, True),
    ({"contact_count": 0}, False), ({"coordination": 0.0}, False),
    ({"coordination_nonrattler": 0.0}, False),                 # all rattlers
    ({"coordination_nonrattler": 4.5}, True),                  # friction unknown: level 4
    ({"coordination_nonrattler": 3.9, "mu": 0.5}, False),
    ({"coordination_nonrattler": 4.2, "friction": 0.5}, True),
    ({"coordination_nonrattler": 5.99, "friction": 0.0}, False),   # N unknown: level 6
    ({"coordination_nonrattler": 5.96, "friction": 0.0, "particles": 256}, True),
    ({"coordination_nonrattler": 5.94, "friction": 0.0, "particles": 256}, False),
])
def test_valid_measurements_rule(row, valid):
    """Probed states (a table with ``relaxed``) are judged by every column present."""
    table = pl.DataFrame([{"relaxed": True, **row}] * 3)
    assert plots.valid_measurements(table).to_list() == [valid] * 3


def test_a_preparation_series_is_data_not_measurements():
    """Without ``relaxed`` or ``response_converged`` the table is not one of probed states: a
    gas at P = 0 with no contacts, in a preparation's time series, is drawn as every row."""
    series = pl.DataFrame({"time": [0.0, 1.0, 2.0], "pressure": [0.0, 0.0, 5.0],
                           "contact_count": [0, 0, 40], "coordination_nonrattler": [0.0] * 3})
    assert plots.valid_measurements(series).to_list() == [True] * 3
    fig = Figure()
    ax = fig.add_subplot()
    plots.curves(ax, series, "time", "pressure")
    assert not any(line.get_label() == plots.EXCLUDED_LABEL for line in ax.get_lines())


def test_fig_5_6_fits_and_draws_the_unrelaxed_row_apart():
    good = hertz_table(seed=3).with_columns(relaxed=pl.lit(True))
    bad = good.filter(pl.col("friction") == 0.5).head(1).with_columns(
        bulk_modulus=pl.lit(BAD_MODULUS), relaxed=pl.lit(False))
    fig = plots.fig_5_6(pl.concat([good, bad]))
    texts = legend_texts(fig)
    assert texts[-1] == plots.EXCLUDED_LABEL
    for mu, text in zip((0.0, 0.5), texts, strict=False):
        rows = good.filter(pl.col("friction") == mu)
        f = power_law_fit(rows["pressure"].to_numpy(), rows["bulk_modulus"].to_numpy())
        assert text == f"μ = {mu:g}: b = {format_uncertain(f.b, f.b_err)}"
    assert_excluded_drawn(fig.axes[0], bad["pressure"].to_numpy(), [BAD_MODULUS])
    assert_excluded_drawn(fig.axes[1], bad["fabric_trace"].to_numpy(), [BAD_MODULUS])


def test_fig_5_3_reversible_curve_leaves_out_the_unrelaxed_amplitude():
    wide = amplitude_scan_wide().with_columns(relaxed=pl.lit(True))
    a_bad = wide["amplitude"][2]
    bad = (pl.col("amplitude") == a_bad) & (pl.col("friction") == 1.0)
    wide = wide.with_columns(
        relaxed=~bad, **{f"bulk_modulus_{s}": pl.when(bad).then(k * BAD_MODULUS)
                         .otherwise(pl.col(f"bulk_modulus_{s}"))
                         for s, k in (("loading", 1), ("unloading", 2))})
    fig = plots.fig_5_3(wide)
    line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label() == "μ = 1, reversible")
    a, y = line.get_data()
    assert a_bad not in a
    np.testing.assert_allclose(y, 0.4 * (1 + 10 * np.asarray(a)), rtol=1e-12)
    assert_excluded_drawn(fig.axes[0], [a_bad, a_bad], [BAD_MODULUS / 5e10, 2 * BAD_MODULUS / 5e10])


def test_shear_wave_velocity_fits_leave_out_the_unrelaxed_row():
    table, _ = mixture_table()
    good = table.filter(pl.col("rubber_stiffness").is_null()
                        | (pl.col("rubber_stiffness") == "rubber 1")).with_columns(
        relaxed=pl.lit(True))
    bad = good.head(1).with_columns(shear_modulus=pl.lit(BAD_MODULUS), relaxed=pl.lit(False))
    fig = plots.fig_shear_wave_velocity(pl.concat([good, bad]), DENSITIES)
    fits = velocity_fits(plots.thesis_columns(good), DENSITIES).sort("rubber_fraction")
    texts = legend_texts(fig, 0)
    assert texts[-1] == plots.EXCLUDED_LABEL
    for f, text in zip(fits.iter_rows(named=True), texts, strict=False):
        assert f"β = {format_uncertain(f['beta'], f['beta_err'])}" in text
    (cross,) = excluded_lines(fig.axes[0])
    assert cross.get_xydata()[0, 0] == bad["pressure"][0]


@pytest.mark.parametrize(("figure", "column"), [
    (plots.fig_5_4, "bulk_modulus_star"), (plots.fig_5_5, "shear_modulus_star"),
    (plots.fig_6_1, "pressure"), (plots.fig_6_2, "bulk_modulus"),
    (plots.fig_6_3, "shear_modulus")])
def test_every_figure_draws_an_unrelaxed_row_apart(figure, column):
    table = linear_table() if figure in (plots.fig_5_4, plots.fig_5_5) else mixture_table()[0]
    table = table.with_columns(relaxed=pl.lit(True))
    bad = table.head(1).with_columns(pl.lit(BAD_MODULUS).alias(column), relaxed=pl.lit(False))
    fig = figure(pl.concat([table, bad]))
    assert_excluded_drawn(fig.axes[0], bad["volume_fraction" if figure in (
        plots.fig_5_4, plots.fig_5_5, plots.fig_6_1) else "pressure"].to_numpy(), [BAD_MODULUS])
