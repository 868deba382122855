"""Power-law fits y = a (x/x_ref)^b, by least squares in log–log (thesis §5.4.3, §6.2.1).

The moduli of a Hertzian packing follow power laws of the pressure, B ∝ P^b and G ∝ P^g; the
thesis reports b ≈ 0.4 and g ≈ 0.35 for frictional glass, against the 1/3 of effective-medium
theory for a fixed fabric. Such an exponent is the slope of a straight line through
(ln x, ln y):

    ln y = ln a + b ln(x/x_ref) + ε,

fitted by ordinary least squares. The model assumes the scatter ε is additive in ln y (relative
errors of equal size, a log-normal y), which is the natural noise of a modulus that spans
decades; under it the estimates of ln a and b are unbiased and their standard errors are

    se(b) = s / sqrt(S_xx),   se(ln a) = s sqrt(1/n + X̄²/S_xx),

with X = ln(x/x_ref), S_xx = Σ (X − X̄)², s² = Σ r² / (n − 2) the residual variance. The error
of a follows from the delta method, se(a) = a se(ln a). The reference x_ref sets where a is read
(a = y(x_ref)): choosing it inside the data (e.g. 1 kPa for a velocity–stress law, as in Cha et
al. 2014) keeps ln a and b nearly uncorrelated; the covariance of (ln a, b) is kept either way.

A case-resampling bootstrap (resample the (x, y) pairs with replacement, refit) gives standard
errors that do not lean on the log-normal model; it is an option.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import polars as pl

MIN_POINTS = 3
"""The fewest points that leave a residual variance (n − 2 ≥ 1 degrees of freedom)."""


@dataclass(frozen=True)
class PowerLawFit:
    """The fit y = a (x/x_ref)^b.

    Attributes:
        a: the prefactor, y at x = x_ref (units of y).
        a_err: its standard error (units of y).
        b: the exponent.
        b_err: its standard error.
        log_a_err: standard error of ln a.
        cov_log_a_b: covariance of (ln a, b).
        x_ref: the reference of x (units of x).
        n: number of points.
        residual_std: s, the residual standard deviation in ln y.
        method: 'least_squares' (analytic errors) or 'bootstrap' (errors from resampling).
        resamples: number of bootstrap resamples (0 for 'least_squares').
    """

    a: float
    a_err: float
    b: float
    b_err: float
    log_a_err: float
    cov_log_a_b: float
    x_ref: float
    n: int
    residual_std: float
    method: str
    resamples: int = 0

    def __call__(self, x) -> np.ndarray:
        """y = a (x/x_ref)^b."""
        return self.a * (np.asarray(x, dtype=float) / self.x_ref) ** self.b

    def exponent_label(self, symbol: str = "b") -> str:
        """e.g. 'b = 0.402 ± 0.013': the exponent with its standard error, both rounded to the
        error's second significant digit."""
        return f"{symbol} = {format_uncertain(self.b, self.b_err)}"

    def as_row(self, prefix: str = "") -> dict[str, float | int | str]:
        """The fields as one flat dict, each key with ``prefix``."""
        return {f"{prefix}{k}": v for k, v in asdict(self).items()}


ROUNDING = 1e-12
"""Errors below this fraction of the value are rounding of exact data (the logs and the solve
round at ~1e-16 relative, amplified by the conditioning of the fit), not uncertainty."""


def format_uncertain(value: float, err: float, digits: int = 2) -> str:
    """'value ± err' with err rounded to ``digits`` significant digits and value to the same
    decimal place; plain 'value' (4 significant digits) when err is zero, not finite, or below
    :data:`ROUNDING` of the value."""
    if not (math.isfinite(err) and err > ROUNDING * abs(value)):
        return f"{value:.4g}"
    decimals = max(0, digits - 1 - math.floor(math.log10(err)))
    return f"{value:.{decimals}f} ± {err:.{decimals}f}"


def _positive_data(name: str, v) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name}: must be one-dimensional, has shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a) | (a <= 0))
    if len(bad):
        raise ValueError(f"{name}[{bad[0]}]: = {a[bad[0]]!r} must be finite and > 0 for a "
                         "log–log fit")
    return a


def _check(x, y, x_ref: float) -> tuple[np.ndarray, np.ndarray]:
    x = _positive_data("x", x)
    y = _positive_data("y", y)
    if len(x) != len(y):
        raise ValueError(f"y: has {len(y)} values, x has {len(x)}")
    if len(x) < MIN_POINTS:
        raise ValueError(f"x: a fit with uncertainties needs at least {MIN_POINTS} points, "
                         f"got {len(x)}")
    if not (math.isfinite(x_ref) and x_ref > 0):
        raise ValueError(f"x_ref: = {x_ref!r} must be finite and > 0")
    if np.ptp(np.log(x)) == 0:
        raise ValueError("x: all values are equal; the exponent is undetermined")
    return x, y


def _ols(lx: np.ndarray, ly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Intercepts and slopes of ln y on ln x along the last axis (closed form)."""
    mx = lx.mean(axis=-1, keepdims=True)
    my = ly.mean(axis=-1, keepdims=True)
    dx = lx - mx
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.sum(dx * (ly - my), axis=-1) / np.sum(dx * dx, axis=-1)
    return my[..., 0] - slope * mx[..., 0], slope


def power_law_fit(x, y, *, x_ref: float = 1.0, bootstrap: int = 0,
                  seed: int | None = 0) -> PowerLawFit:
    """Fits y = a (x/x_ref)^b by least squares on (ln x, ln y).

    Args:
        x, y: positive data, at least 3 points with x not all equal.
        x_ref: where the prefactor a = y(x_ref) is read (units of x).
        bootstrap: if > 0, the standard errors are the standard deviations of a, ln a and b
            over this many case resamples (resamples whose x are all equal are skipped); the
            estimates themselves stay those of the full data.
        seed: seed of the resampling.

    Raises:
        ValueError: naming ``x``, ``y``, ``x_ref`` or ``bootstrap``.
    """
    x, y = _check(x, y, float(x_ref))
    if isinstance(bootstrap, bool) or not isinstance(bootstrap, int) or bootstrap < 0:
        raise ValueError(f"bootstrap: = {bootstrap!r} must be a non-negative integer")
    lx = np.log(x / x_ref)
    ly = np.log(y)
    n = len(x)
    design = np.column_stack([np.ones(n), lx])
    (log_a, b), *_ = np.linalg.lstsq(design, ly, rcond=None)
    resid = ly - design @ np.array([log_a, b])
    s2 = float(resid @ resid) / (n - 2)
    cov = s2 * np.linalg.inv(design.T @ design)
    a = math.exp(log_a)
    fit = dict(a=a, b=float(b), log_a_err=math.sqrt(cov[0, 0]), b_err=math.sqrt(cov[1, 1]),
               cov_log_a_b=float(cov[0, 1]), x_ref=float(x_ref), n=n,
               residual_std=math.sqrt(s2), method="least_squares")
    fit["a_err"] = a * fit["log_a_err"]
    if bootstrap:
        idx = np.random.default_rng(seed).integers(0, n, size=(bootstrap, n))
        keep = np.ptp(lx[idx], axis=1) > 0
        if keep.sum() < 2:
            raise ValueError(f"bootstrap: = {bootstrap} leaves fewer than 2 usable resamples")
        la, bb = _ols(lx[idx[keep]], ly[idx[keep]])
        cov_b = np.cov(la, bb)
        fit.update(a_err=float(np.std(np.exp(la), ddof=1)), b_err=math.sqrt(cov_b[1, 1]),
                   log_a_err=math.sqrt(cov_b[0, 0]), cov_log_a_b=float(cov_b[0, 1]),
                   method="bootstrap", resamples=int(keep.sum()))
    return PowerLawFit(**fit)


def fit_groups(table: pl.DataFrame, x: str, y: str, by: str | Sequence[str] | None = None, *,
               x_ref: float = 1.0, bootstrap: int = 0, seed: int | None = 0) -> pl.DataFrame:
    """One power-law fit of column ``y`` against column ``x`` per group of ``by``.

    Rows where x or y is null, NaN, infinite or not positive are left out of the fit (a modulus
    of a state below jamming, a mode that was not probed); ``n`` counts the rows used and
    ``dropped`` those left out. Groups with fewer than 3 usable rows are left out of the
    result. Columns: the ``by`` columns, then the fields of :class:`PowerLawFit`, then
    ``dropped``.
    """
    for option, name in (("x", x), ("y", y)):
        if name not in table.columns:
            raise ValueError(f"{option}: column {name!r} is not in the table")
    keys = [] if by is None else [by] if isinstance(by, str) else list(by)
    for k in keys:
        if k not in table.columns:
            raise ValueError(f"by: column {k!r} is not in the table")
    groups = ([((), table)] if not keys
              else table.partition_by(keys, as_dict=True, maintain_order=True).items())
    rows = []
    for key, group in groups:
        gx = group[x].cast(pl.Float64).to_numpy()
        gy = group[y].cast(pl.Float64).to_numpy()
        ok = np.isfinite(gx) & np.isfinite(gy) & (gx > 0) & (gy > 0)
        if ok.sum() < MIN_POINTS or np.ptp(np.log(gx[ok])) == 0:
            continue
        f = power_law_fit(gx[ok], gy[ok], x_ref=x_ref, bootstrap=bootstrap, seed=seed)
        rows.append({**dict(zip(keys, key, strict=True)), **f.as_row(),
                     "dropped": int((~ok).sum())})
    if not rows:
        schema = {k: table.schema[k] for k in keys}
        schema.update({k: pl.Float64 for k in PowerLawFit.__dataclass_fields__})
        schema.update(n=pl.Int64, method=pl.String, resamples=pl.Int64, dropped=pl.Int64)
        return pl.DataFrame(schema=schema)
    return pl.DataFrame(rows)
