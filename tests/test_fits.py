"""Power-law fits in log–log (graindem.fits): exact recovery, the stated standard errors against
their sampling distribution, the bootstrap option, and the table helper.

Synthetic data are y = a (x/x_ref)^b exp(ε) with ε ~ N(0, σ²): the model the fit assumes, under
which (b̂ − b)/se(b̂) follows Student's t with n − 2 degrees of freedom exactly. A coverage test
therefore has an exact target, P(|T_{n−2}| < k), and its tolerance is the binomial spread of the
hit fraction over M independent data sets.
"""

from __future__ import annotations

import math

import numpy as np
import polars as pl
import pytest

from graindem.fits import PowerLawFit, fit_groups, format_uncertain, power_law_fit


def student_t_within(k: float, dof: int) -> float:
    """P(|T| < k) for Student's t with ``dof`` degrees of freedom (trapezoid rule on 2·10⁴
    intervals: error ~1e-9, far below the binomial tolerances used here)."""
    t = np.linspace(0.0, k, 20001)
    c = math.gamma((dof + 1) / 2) / (math.sqrt(dof * math.pi) * math.gamma(dof / 2))
    return float(2 * np.trapezoid(c * (1 + t * t / dof) ** (-(dof + 1) / 2), t))


def synthetic(rng, x, a=3e7, b=0.4, x_ref=1e3, sigma=0.05):
    return a * (x / x_ref) ** b * np.exp(rng.normal(0.0, sigma, len(x)))


def test_exact_power_law_is_recovered_to_rounding():
    # noise-free data: ln a and b are exact up to the rounding of log/exp (~1e-15 relative)
    x = np.logspace(3, 6, 12)
    f = power_law_fit(x, 2.5e8 * (x / 1e4) ** (1 / 3), x_ref=1e4)
    assert f.b == pytest.approx(1 / 3, abs=1e-12)
    assert f.a == pytest.approx(2.5e8, rel=1e-12)
    assert f.b_err < 1e-12 and f.residual_std < 1e-12
    assert f(1e4) == pytest.approx(2.5e8, rel=1e-12)


def test_prefactor_moves_with_reference_but_exponent_does_not():
    rng = np.random.default_rng(3)
    x = np.logspace(3, 6, 15)
    y = synthetic(rng, x)
    f1 = power_law_fit(x, y, x_ref=1.0)
    f2 = power_law_fit(x, y, x_ref=1e3)
    assert f1.b == pytest.approx(f2.b, rel=1e-12)
    assert f1.b_err == pytest.approx(f2.b_err, rel=1e-10)
    # a(x_ref) = a(1) x_ref^b: the same line read at another place
    assert f2.a == pytest.approx(f1.a * 1e3**f1.b, rel=1e-10)
    # corr(ln a, b) = −X̄ / sqrt(X̄² + S_xx/n), X = ln(x/x_ref): −0.979 at x_ref = 1 (X̄ = 10.4,
    # outside the data), −0.85 at 1 kPa (X̄ = 3.45): reading a inside the data decorrelates
    for f in (f1, f2):
        lx = np.log(x / f.x_ref)
        expected = -lx.mean() / math.sqrt(lx.mean() ** 2 + np.var(lx))
        assert f.cov_log_a_b / (f.log_a_err * f.b_err) == pytest.approx(expected, rel=1e-10)


def test_standard_error_matches_the_textbook_formula():
    rng = np.random.default_rng(5)
    x = np.logspace(2, 5, 25)
    y = synthetic(rng, x, x_ref=1.0)
    f = power_law_fit(x, y)
    lx, ly = np.log(x), np.log(y)
    b = np.polyfit(lx, ly, 1)[0]
    r = ly - np.polyval(np.polyfit(lx, ly, 1), lx)
    s = math.sqrt(r @ r / (len(x) - 2))
    sxx = np.sum((lx - lx.mean()) ** 2)
    assert f.b == pytest.approx(b, rel=1e-12)
    assert f.b_err == pytest.approx(s / math.sqrt(sxx), rel=1e-10)
    assert f.log_a_err == pytest.approx(s * math.sqrt(1 / len(x) + lx.mean() ** 2 / sxx),
                                        rel=1e-10)
    assert f.a_err == pytest.approx(f.a * f.log_a_err, rel=1e-12)


def test_coverage_of_the_stated_uncertainty():
    # M = 2000 data sets of n = 20 points: the fraction with |b̂ − b| < k se must be
    # P(|T_18| < k) = 0.669 (k = 1) and 0.939 (k = 2); binomial sd ≤ 0.0105, tolerance 4 sd.
    # An error off by √2 either way would give 0.52/0.84 or 0.84/0.995: far outside.
    rng = np.random.default_rng(11)
    x = np.logspace(3, 6, 20)
    m = 2000
    z = np.empty(m)
    for k in range(m):
        f = power_law_fit(x, synthetic(rng, x), x_ref=1e3)
        z[k] = abs(f.b - 0.4) / f.b_err
    for k in (1.0, 2.0):
        p = student_t_within(k, 18)
        tol = 4 * math.sqrt(p * (1 - p) / m)
        assert np.mean(z < k) == pytest.approx(p, abs=tol)


def test_fitted_exponent_within_its_uncertainty_for_a_thesis_like_set():
    # B ∝ P^0.4 over three decades of P with 5 % scatter, 10 points: |b̂ − b| < 3 se holds with
    # probability 0.983 (t with 8 dof); this seed is one draw of it
    rng = np.random.default_rng(2016)
    p = np.logspace(4, 7, 10)
    f = power_law_fit(p, synthetic(rng, p, a=1e8, b=0.4, x_ref=1e5), x_ref=1e5)
    assert abs(f.b - 0.4) < 3 * f.b_err
    assert 0.004 < f.b_err < 0.012    # σ/√S_xx = 0.05/√48.6 = 0.0072, times s/σ ∈ (0.6, 1.6)


def test_bootstrap_errors_agree_with_the_analytic_ones():
    # 200 data sets of n = 40, 400 resamples each: the mean ratio of the bootstrap se to the
    # true sd σ/√S_xx must be 1 within 0.06 — the ratio's sd over data sets is 0.16 (0.011 for
    # the mean of 200), and the pairs bootstrap underestimates by O(1/n) (≈ 1 − √(38/40) = 0.025).
    # Its ±2 se coverage must be 0.95 within 4 binomial sd (0.062).
    rng = np.random.default_rng(7)
    x = np.logspace(3, 6, 40)
    true_sd = 0.05 / math.sqrt(np.sum((np.log(x) - np.log(x).mean()) ** 2))
    ratio, hits = [], 0
    for _ in range(200):
        f = power_law_fit(x, synthetic(rng, x), x_ref=1e3, bootstrap=400,
                          seed=int(rng.integers(1 << 31)))
        assert f.method == "bootstrap" and f.resamples == 400
        ratio.append(f.b_err / true_sd)
        hits += abs(f.b - 0.4) < 2 * f.b_err
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.06)
    assert hits / 200 == pytest.approx(0.95, abs=4 * math.sqrt(0.95 * 0.05 / 200))


def test_bootstrap_keeps_the_point_estimates_and_is_reproducible():
    rng = np.random.default_rng(1)
    x = np.logspace(3, 6, 12)
    y = synthetic(rng, x)
    ls = power_law_fit(x, y, x_ref=1e3)
    b1 = power_law_fit(x, y, x_ref=1e3, bootstrap=300, seed=4)
    b2 = power_law_fit(x, y, x_ref=1e3, bootstrap=300, seed=4)
    assert (b1.a, b1.b) == (ls.a, ls.b)
    assert b1 == b2


@pytest.mark.parametrize(("kwargs", "field"), [
    (dict(x=[1, 2, 3], y=[1, -2, 3]), "y[1]"),
    (dict(x=[1, 0, 3], y=[1, 2, 3]), "x[1]"),
    (dict(x=[1, 2, float("nan")], y=[1, 2, 3]), "x[2]"),
    (dict(x=[1, 2, 3], y=[1, 2]), "y:"),
    (dict(x=[1, 2], y=[1, 2]), "x:"),
    (dict(x=[2, 2, 2], y=[1, 2, 3]), "x:"),
    (dict(x=[1, 2, 3], y=[1, 2, 3], x_ref=0.0), "x_ref"),
    (dict(x=[1, 2, 3], y=[1, 2, 3], bootstrap=-1), "bootstrap"),
])
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        power_law_fit(**kwargs)


def test_format_uncertain_rounds_to_the_error():
    assert format_uncertain(0.40213, 0.0132) == "0.402 ± 0.013"
    assert format_uncertain(123.456, 7.8) == "123.5 ± 7.8"
    assert format_uncertain(0.5, 0.0) == "0.5"
    f = PowerLawFit(a=1.0, a_err=0.1, b=0.3512, b_err=0.0049, log_a_err=0.1, cov_log_a_b=0.0,
                    x_ref=1.0, n=5, residual_std=0.01, method="least_squares")
    assert f.exponent_label("g") == "g = 0.3512 ± 0.0049"


def test_fit_groups_one_row_per_group_and_drops_unusable_rows():
    rng = np.random.default_rng(9)
    p = np.logspace(4, 6, 8)
    frames = []
    for mu, b in ((0.0, 1 / 3), (0.5, 0.4)):
        frames.append(pl.DataFrame({"mu": mu, "P": p, "B": 1e8 * (p / 1e5) ** b
                                    * np.exp(rng.normal(0, 1e-3, len(p)))}))
    # an unjammed state (B = 0) and an unprobed one (NaN) are not part of the law
    frames.append(pl.DataFrame({"mu": [0.5, 0.5], "P": [1e3, 2e3], "B": [0.0, float("nan")]}))
    # a group with too few points gives no row
    frames.append(pl.DataFrame({"mu": [1.0, 1.0], "P": [1e4, 1e5], "B": [1e7, 2e7]}))
    fits = fit_groups(pl.concat(frames), "P", "B", by="mu", x_ref=1e5).sort("mu")
    assert fits["mu"].to_list() == [0.0, 0.5]
    assert fits["n"].to_list() == [8, 8]
    assert fits["dropped"].to_list() == [0, 2]
    # 1e-3 scatter, 8 points over two decades: se(b) ≈ 1e-3/√(S_xx = 18.2) ≈ 2.3e-4; 5 se
    assert fits["b"][0] == pytest.approx(1 / 3, abs=5 * fits["b_err"][0])
    assert fits["b"][1] == pytest.approx(0.4, abs=5 * fits["b_err"][1])
    assert fits["a"][1] == pytest.approx(1e8, rel=5 * fits["log_a_err"][1])


def test_fit_groups_names_missing_columns():
    t = pl.DataFrame({"P": [1.0, 2.0, 3.0], "B": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match="y: column 'G'"):
        fit_groups(t, "P", "G")
    with pytest.raises(ValueError, match="by: column 'mu'"):
        fit_groups(t, "P", "B", by="mu")
    assert fit_groups(t, "P", "B")["n"].to_list() == [3]
