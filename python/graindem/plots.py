"""The thesis's figures, drawn from result tables (polars DataFrames), never from live
simulations: Figs. 5.3–5.7 (elastic moduli of the linear and Hertz glass packings), 6.1–6.3
(glass–rubber mixtures), and the shear-wave speed against confining stress beside the
experiments (:mod:`graindem.experiments`).

**Columns.** The figures read these names (SI units):

============== ===========================================================================
``nu``         volume fraction ν (eq. 5.1)
``P``          pressure [Pa] (eq. 5.5); ``P_star`` = P/k* (eq. 5.9, linear law)
``B``, ``G``   bulk and shear modulus [Pa] (eqs. 5.11, 5.12); ``B_star``, ``G_star`` = B/k*, G/k*
``Fv``         isotropic fabric F_v = tr F (eq. 5.7)
``C``          coordination number
``mu``         friction coefficient μ
``rubber_fraction``  the rubber's share of the solid volume (0 … 1)
``rubber``     name of the rubber material (rubber stiffness, Table 6.2)
``amplitude``  strain amplitude of a probe; ``sign`` 'loading'/'unloading' (or +1/−1)
``seed``       sample seed; ``method`` how the moduli were measured
============== ===========================================================================

The tables written by the probe and the sweeps use longer names; :func:`thesis_columns` maps
them (``volume_fraction`` → ``nu``, ``pressure`` → ``P``, ``bulk_modulus`` → ``B``,
``shear_modulus_star`` → ``G_star``, ``fabric_trace`` → ``Fv``, ``friction`` → ``mu``,
``rubber_stiffness`` → ``rubber``, …), and every figure applies it first. Rows whose plotted
values are null or NaN (a mode not probed, a non-dimensional modulus without a stiffness
scale) are left out; on logarithmic axes so are values ≤ 0 (states below jamming).

**Valid measurements.** In a table of probed states (one with ``relaxed`` or
``response_converged``) a row is a measurement of a static, jammed state only if its relaxation
converged, its linear response (if any) converged and the state is jammed
(:func:`valid_measurements`, from whichever of the columns ``relaxed``, ``response_converged``,
``P``, ``contact_count``, ``C``, ``coordination_nonrattler`` the table has); a preparation's
time series is drawn whole. Every figure and :func:`curves` draw the other rows as grey
crosses, with one legend entry 'not valid: unrelaxed, unsolved or unjammed' (short, so that the
legend leaves room for the points), and leave them out of every fit and of every line through
points: their moduli are those of a state still moving or of a network that carries no load,
and would bias the fits unseen.

**Power laws.** On log–log axes of modulus against pressure, each curve gets the fit
y = a (P/P_ref)^b of :func:`graindem.fits.power_law_fit` (P_ref the geometric mean of the
curve's pressures), drawn dashed, with its exponent and standard error in the legend
('μ = 0.5: b = 0.402 ± 0.013'); ``fit_range`` restricts the fitted pressures (near jamming
the moduli leave the power law).

Each function returns the :class:`matplotlib.figure.Figure` and, given ``path``, writes it as
PNG there. Figures are built without pyplot (Agg canvas), so nothing global is touched.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import polars as pl
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from graindem import experiments
from graindem.fits import PowerLawFit, format_uncertain, power_law_fit

COLUMN_ALIASES: dict[str, str] = {
    "volume_fraction": "nu",
    "pressure": "P",
    "bulk_modulus": "B",
    "shear_modulus": "G",
    "bulk_modulus_star": "B_star",
    "shear_modulus_star": "G_star",
    "pressure_star": "P_star",
    "fabric_trace": "Fv",
    "coordination": "C",
    "friction": "mu",
    "rubber_stiffness": "rubber",
}
"""Long column names of the probe and sweep tables → the names the figures read."""

AXIS_LABELS: dict[str, str] = {
    "nu": "volume fraction ν",
    "P": "P [Pa]",
    "P_star": "P*",
    "B": "B [Pa]",
    "G": "G [Pa]",
    "B_star": "B*",
    "G_star": "G*",
    "Fv": "isotropic fabric $F_v$",
    "C": "coordination number C",
    "amplitude": "strain amplitude δε",
    "Vs": "$V_s$ [m/s]",
}

EXPONENT_SYMBOLS = {"B": "b", "B_star": "b", "G": "g", "G_star": "g", "Vs": "β"}
"""The exponent's name in the legend: B ∝ P^b, G ∝ P^g (thesis §5.4.3), V_s ∝ σ'^β."""


# ---- tables ----------------------------------------------------------------------------------


def thesis_columns(table: pl.DataFrame) -> pl.DataFrame:
    """``table`` with the long names of :data:`COLUMN_ALIASES` renamed to the short ones (a
    long name is left alone when its short name is already a column)."""
    rename = {long: short for long, short in COLUMN_ALIASES.items()
              if long in table.columns and short not in table.columns}
    return table.rename(rename)


def loading_unloading(table: pl.DataFrame) -> pl.DataFrame:
    """Rows of an amplitude scan in long form: one row per amplitude and ``sign``
    ('loading' or 'unloading') with ``B``, ``G`` and, where the table has a
    ``stiffness_scale`` k*, ``B_star``, ``G_star``.

    A table that already has ``sign`` (+1/−1 or the words) only has its signs spelt out; one
    with the probe's ``bulk_modulus_loading`` … ``shear_modulus_unloading`` columns is
    unfolded."""
    table = thesis_columns(table)
    if "sign" in table.columns:
        sign = table["sign"]
        if sign.dtype.is_numeric():
            bad = sign.filter(~sign.is_in([1, -1]))
            if len(bad):
                raise ValueError(f"sign: = {bad[0]!r} must be +1 (loading) or −1 (unloading)")
            return table.with_columns(
                pl.when(pl.col("sign") > 0).then(pl.lit("loading"))
                .otherwise(pl.lit("unloading")).alias("sign"))
        bad = sign.filter(~sign.is_in(["loading", "unloading"]))
        if len(bad):
            raise ValueError(f"sign: = {bad[0]!r} must be 'loading' or 'unloading'")
        return table
    needed = [f"{m}_modulus_{s}" for m in ("bulk", "shear") for s in ("loading", "unloading")]
    missing = [c for c in needed if c not in table.columns]
    if missing:
        raise ValueError(f"table: needs a 'sign' column or the columns {', '.join(needed)} "
                         f"(missing {', '.join(missing)})")
    keep = [c for c in table.columns if c not in needed and c not in ("B", "G", "B_star",
                                                                      "G_star")]
    parts = []
    for s in ("loading", "unloading"):
        part = table.select(*keep, pl.col(f"bulk_modulus_{s}").alias("B"),
                            pl.col(f"shear_modulus_{s}").alias("G")).with_columns(
            pl.lit(s).alias("sign"))
        if "stiffness_scale" in table.columns:
            part = part.with_columns((pl.col("B") / pl.col("stiffness_scale")).alias("B_star"),
                                     (pl.col("G") / pl.col("stiffness_scale")).alias("G_star"))
        parts.append(part)
    return pl.concat(parts, how="diagonal_relaxed")


def _require(table: pl.DataFrame, columns: Sequence[str], figure: str) -> None:
    for c in columns:
        if c not in table.columns:
            raise ValueError(f"table: column {c!r} needed by {figure} is missing; the columns "
                             f"are {', '.join(table.columns)}")


def _usable(table: pl.DataFrame, x: str, y: str, logx: bool, logy: bool) -> pl.DataFrame:
    ok = pl.col(x).cast(pl.Float64).is_finite() & pl.col(y).cast(pl.Float64).is_finite()
    if logx:
        ok = ok & (pl.col(x) > 0)
    if logy:
        ok = ok & (pl.col(y) > 0)
    return table.filter(ok.fill_null(False))


def _equals(column: str, value: float) -> pl.Expr:
    """Rows whose float ``column`` equals ``value`` to rounding (1e-12 relative)."""
    return (pl.col(column).cast(pl.Float64) - value).abs() <= 1e-12 * max(1.0, abs(value))


def _groups(table: pl.DataFrame, by: str | None) -> list[tuple[object, pl.DataFrame]]:
    if by is None or by not in table.columns:
        return [(None, table)]
    parts = table.partition_by(by, as_dict=True, maintain_order=True)
    return sorted(((k[0], v) for k, v in parts.items()),
                  key=lambda kv: (kv[0] is None, kv[0] if kv[0] is not None else 0))


def group_label(by: str | None, value: object) -> str | None:
    """Legend text of one curve: 'μ = 0.5', 'rubber 30 %', 'rubber 1'; None for no grouping."""
    if by is None:
        return None
    if value is None and by != "rubber":
        return f"{by} unset"
    if by == "mu":
        return f"μ = {value:g}"
    if by == "rubber_fraction":
        return f"rubber {100 * float(value or 0.0):g} %"
    if by == "rubber":
        return "no rubber" if value is None else str(value)
    return f"{by} = {value}"


# ---- valid measurements ----------------------------------------------------------------------

ISOSTATIC_COORDINATION = 6.0
"""C* at which a frictionless packing jams: 2d, the isostatic count in three dimensions."""
FRICTIONAL_ISOSTATIC_COORDINATION = 4.0
"""The least C* of a jammed frictional packing: d + 1, the isostatic count as μ → ∞ (finite μ
jams between this and :data:`ISOSTATIC_COORDINATION`)."""
FINITE_SIZE_ALLOWANCE = 12.0
"""A packing of N spheres can jam with C* somewhat below the isostatic count: C* ≥ count − 12/N
is accepted (more lenient than the least rigid periodic packing, d(N − 1) + 1 contacts, i.e.
6 − 4/N without friction)."""
EXCLUDED_LABEL = "not valid: unrelaxed, unsolved or unjammed"
"""Legend entry of the rows :func:`valid_measurements` rejects."""


def valid_measurements(table: pl.DataFrame) -> pl.Series:
    """Per row of ``table`` (long or short column names), whether it is a valid measurement.

    A row is rejected when a column it has says so:

    - ``relaxed`` false: the relaxation (damped, or FIRE before a linear response) did not meet
      its criterion, so the state still moves and its moduli are not those of a static state;
    - ``response_converged`` false: the linear-response solves did not converge;
    - not jammed: ``P`` ≤ 0, ``contact_count`` or ``C`` = 0 (no load-bearing network), or
      ``coordination_nonrattler`` C* below the isostatic level — 6 for a frictionless state
      (``mu`` = 0), else 4, the least any friction allows — less 12/N where ``particles`` gives
      N (finite packings jam slightly below the isostatic count).

    Only tables of probed states are judged, those with a ``relaxed`` or ``response_converged``
    column: in a preparation's time series (``series.parquet``) a state below jamming is
    data, not a failed measurement. Absent columns, and null values, carry no information:
    such rows count as valid."""
    t = thesis_columns(table)
    flags = [pl.col(c).cast(pl.Boolean) for c in ("relaxed", "response_converged")
             if c in t.columns]
    if not flags:
        return pl.Series("valid", [True] * t.height, dtype=pl.Boolean)
    valid = pl.all_horizontal(*flags, *_jammed(t)).fill_null(True)
    return t.with_columns(valid.alias("valid"))["valid"]


def _jammed(table: pl.DataFrame) -> list[pl.Expr]:
    """The jamming checks of :func:`valid_measurements` that ``table``'s columns allow."""
    checks = [pl.col(c) > 0 for c in ("P", "contact_count", "C") if c in table.columns]
    if "coordination_nonrattler" in table.columns:
        checks.append(pl.col("coordination_nonrattler") >= _isostatic_level(table))
    return checks


def _isostatic_level(table: pl.DataFrame) -> pl.Expr:
    """The least C* of a jammed state per row: frictionless (``mu`` = 0) or not, less the
    finite-size allowance where ``particles`` is known."""
    frictionless = (pl.col("mu") == 0).fill_null(False) if "mu" in table.columns \
        else pl.lit(False)
    level = pl.when(frictionless).then(ISOSTATIC_COORDINATION) \
        .otherwise(FRICTIONAL_ISOSTATIC_COORDINATION)
    if "particles" in table.columns:
        level = level - FINITE_SIZE_ALLOWANCE / pl.col("particles")
    return level


# ---- drawing ---------------------------------------------------------------------------------


def _new_figure(panels: int, *, width: float = 5.0) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(width * panels, 4.2), dpi=110)
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, panels, k + 1) for k in range(panels)]
    return fig, axes


def _finish(fig: Figure, path: str | Path | None) -> Figure:
    fig.tight_layout()
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, format="png")
    return fig


def _axes_style(ax: Axes, x: str, y: str, logx: bool, logy: bool, panel: str) -> None:
    ax.set_xscale("log" if logx else "linear")
    ax.set_yscale("log" if logy else "linear")
    ax.set_xlabel(AXIS_LABELS.get(x, x))
    ax.set_ylabel(AXIS_LABELS.get(y, y))
    ax.set_title(f"({panel})", loc="left", fontsize="medium")
    ax.grid(True, which="both", alpha=0.25)


def curves(ax: Axes, table: pl.DataFrame, x: str, y: str, *, by: str | None = None,
           logx: bool = False, logy: bool = False, fit: bool = False,
           fit_range: tuple[float, float] | None = None, panel: str = "a",
           marker: str = "o", linestyle: str = "-",
           label_suffix: str = "") -> dict[object, PowerLawFit]:
    """Draws ``y`` against ``x`` on ``ax``, one curve per value of ``by``: markers for every
    valid row and a line through the mean of ``y`` at each ``x`` (samples of several seeds at
    the same state). With ``fit``, a power law per curve (fitted to the valid rows with x in
    ``fit_range``) is drawn dashed and its exponent put in the legend. Rows that are not valid
    measurements (:func:`valid_measurements`: not relaxed, response not converged, unjammed)
    are drawn as grey crosses and left out of the lines and the fits. Returns the fits by
    group value."""
    data = _usable(table, x, y, logx, logy)
    if data.is_empty():
        raise ValueError(f"y: column {y!r} has no values to plot against {x!r}")
    if by is not None and by not in data.columns:
        by = None
    valid = valid_measurements(data)
    fits: dict[object, PowerLawFit] = {}
    for k, (value, group) in enumerate(_groups(data.filter(valid), by)):
        color = f"C{k % 10}"
        gx = group[x].cast(pl.Float64).to_numpy()
        gy = group[y].cast(pl.Float64).to_numpy()
        mean = group.group_by(x).agg(pl.col(y).mean()).sort(x)
        label = group_label(by, value)
        if fit:
            sel = np.ones(len(gx), dtype=bool) if fit_range is None else \
                (gx >= fit_range[0]) & (gx <= fit_range[1])
            if sel.sum() >= 3 and np.ptp(np.log(gx[sel])) > 0:
                f = power_law_fit(gx[sel], gy[sel],
                                  x_ref=float(np.exp(np.mean(np.log(gx[sel])))))
                fits[value] = f
                xs = np.geomspace(gx[sel].min(), gx[sel].max(), 50)
                ax.plot(xs, f(xs), "--", color=color, lw=1.0)
                text = f.exponent_label(EXPONENT_SYMBOLS.get(y, "b"))
                label = text if label is None else f"{label}: {text}"
        ax.plot(gx, gy, marker, ls="none", ms=4, color=color, alpha=0.8)
        ax.plot(mean[x].to_numpy(), mean[y].to_numpy(), linestyle, color=color, lw=1.0,
                label=None if label is None else label + label_suffix)
    _draw_excluded(ax, data.filter(~valid), x, y)
    _axes_style(ax, x, y, logx, logy, panel)
    if ax.get_legend_handles_labels()[1]:
        ax.legend(fontsize="small")
    return fits


def _draw_excluded(ax: Axes, rows: pl.DataFrame, x: str, y: str) -> None:
    """Grey crosses at the ``rows`` that are not valid measurements, labelled
    :data:`EXCLUDED_LABEL` once per axes."""
    if rows.is_empty():
        return
    labelled = EXCLUDED_LABEL in ax.get_legend_handles_labels()[1]
    ax.plot(rows[x].cast(pl.Float64).to_numpy(), rows[y].cast(pl.Float64).to_numpy(), "x",
            ls="none", ms=5, color="grey", label=None if labelled else EXCLUDED_LABEL)


def _no_data(ax: Axes, text: str, panel: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, wrap=True)
    ax.set_title(f"({panel})", loc="left", fontsize="medium")
    ax.set_xticks([])
    ax.set_yticks([])


# ---- chapter 5 -------------------------------------------------------------------------------


def fig_5_3(table: pl.DataFrame, path: str | Path | None = None, *,
            star: bool = True) -> Figure:
    """Fig. 5.3: (a) B* and (b) G* against the strain amplitude, loading and unloading and
    their mean (the reversible part), one colour per μ; the flat part at small amplitude is
    the elastic regime. Rows that are not valid measurements (:func:`valid_measurements`) are
    grey crosses, left out of the curves.

    Columns: ``amplitude``, ``mu`` (optional), and either ``sign`` with ``B_star``/``G_star``
    (``B``/``G`` with ``star=False``), or the probe's ``bulk_modulus_loading`` …
    ``shear_modulus_unloading`` with ``stiffness_scale`` (see :func:`loading_unloading`)."""
    long = loading_unloading(table)
    ys = ("B_star", "G_star") if star else ("B", "G")
    _require(long, ("amplitude", *ys), "Fig. 5.3")
    fig, axes = _new_figure(2)
    for ax, y, panel in zip(axes, ys, "ab", strict=True):
        data = _usable(long, "amplitude", y, True, False)
        if data.is_empty():
            raise ValueError(f"y: column {y!r} has no values to plot against 'amplitude'")
        by = "mu" if "mu" in data.columns else None
        valid = valid_measurements(data)
        for k, (value, group) in enumerate(_groups(data.filter(valid), by)):
            color = f"C{k % 10}"
            base = group_label(by, value)
            per_sign = {}
            for sign, style in (("loading", "o-"), ("unloading", "s:")):
                g = group.filter(pl.col("sign") == sign).group_by("amplitude").agg(
                    pl.col(y).mean()).sort("amplitude")
                per_sign[sign] = g
                ax.plot(g["amplitude"].to_numpy(), g[y].to_numpy(), style, ms=4, color=color,
                        lw=1.0, label=f"{base}, {sign}" if base else sign)
            both = per_sign["loading"].join(per_sign["unloading"], on="amplitude",
                                            suffix="_u").sort("amplitude")
            if not both.is_empty():
                ax.plot(both["amplitude"].to_numpy(),
                        0.5 * (both[y].to_numpy() + both[f"{y}_u"].to_numpy()), "-",
                        color=color, lw=2.0, alpha=0.5,
                        label=f"{base}, reversible" if base else "reversible")
        _draw_excluded(ax, data.filter(~valid), "amplitude", y)
        _axes_style(ax, "amplitude", y, True, False, panel)
        ax.legend(fontsize="x-small")
    return _finish(fig, path)


def _moduli_vs_state(table: pl.DataFrame, y: str, path, *, by: str, figure: str) -> Figure:
    t = thesis_columns(table)
    _require(t, ("nu", "Fv", y), figure)
    fig, axes = _new_figure(2)
    curves(axes[0], t, "nu", y, by=by, panel="a")
    curves(axes[1], t, "Fv", y, by=by, panel="b")
    return _finish(fig, path)


def fig_5_4(table: pl.DataFrame, path: str | Path | None = None, *,
            by: str = "mu") -> Figure:
    """Fig. 5.4: B* against (a) ν and (b) F_v, one curve per μ (linear law). Against F_v the
    curves of all μ collapse (thesis §5.3.3). Columns: ``nu``, ``Fv``, ``B_star``, ``mu``."""
    return _moduli_vs_state(table, "B_star", path, by=by, figure="Fig. 5.4")


def fig_5_5(table: pl.DataFrame, path: str | Path | None = None, *,
            by: str = "mu") -> Figure:
    """Fig. 5.5: G* against (a) ν and (b) F_v, one curve per μ (linear law); unlike B* they do
    not collapse against F_v. Columns: ``nu``, ``Fv``, ``G_star``, ``mu``."""
    return _moduli_vs_state(table, "G_star", path, by=by, figure="Fig. 5.5")


def _moduli_vs_pressure(table: pl.DataFrame, y: str, x: str, path, *, by: str, figure: str,
                        fit_range: tuple[float, float] | None,
                        logy_fabric: bool = False) -> Figure:
    t = thesis_columns(table)
    _require(t, (x, "Fv", y), figure)
    fig, axes = _new_figure(2)
    curves(axes[0], t, x, y, by=by, logx=True, logy=True, fit=True, fit_range=fit_range,
           panel="a")
    curves(axes[1], t, "Fv", y, by=by, logy=logy_fabric, panel="b")
    return _finish(fig, path)


def fig_5_6(table: pl.DataFrame, path: str | Path | None = None, *, by: str = "mu",
            fit_range: tuple[float, float] | None = None) -> Figure:
    """Fig. 5.6: B against (a) P on log–log axes with the power-law fits B ∝ P^b (the thesis
    finds b ≈ 0.4 for frictional Hertz glass, against 1/3 from effective-medium theory) and
    (b) F_v, one curve per μ (Hertz law). Columns: ``P``, ``Fv``, ``B``, ``mu`` (optional)."""
    return _moduli_vs_pressure(table, "B", "P", path, by=by, figure="Fig. 5.6",
                               fit_range=fit_range)


def fig_5_7(table: pl.DataFrame, path: str | Path | None = None, *, by: str = "mu",
            fit_range: tuple[float, float] | None = None, star: bool = False) -> Figure:
    """Fig. 5.7: G against (a) P on log–log axes with G ∝ P^g (thesis: g ≈ 0.35) and (b) F_v,
    one curve per μ (Hertz law). The thesis labels the axes G* and P*; the Hertz law has no
    k* of eq. 5.9, so the default plots G and P in Pa, and ``star=True`` plots ``G_star``
    against ``P_star`` where a table has them. Columns: ``P`` (``P_star``), ``Fv``, ``G``
    (``G_star``), ``mu`` (optional)."""
    y, x = ("G_star", "P_star") if star else ("G", "P")
    return _moduli_vs_pressure(table, y, x, path, by=by, figure="Fig. 5.7",
                               fit_range=fit_range)


# ---- chapter 6 -------------------------------------------------------------------------------


def fig_6_1(table: pl.DataFrame, path: str | Path | None = None, *,
            rubber: str | None = None, rubber_fraction: float = 0.5) -> Figure:
    """Fig. 6.1: P against ν (log P) (a) one curve per rubber fraction, for the rubber
    ``rubber`` (default: the first rubber name in sorted order; pure-glass rows, whose rubber
    is null, are kept), and (b) one curve per rubber stiffness at ``rubber_fraction`` (0.5 in
    the thesis). Rows of the decompression branch or of probed states. Columns: ``nu``,
    ``P``, ``rubber_fraction``, ``rubber`` (optional; without it panel (b) says so)."""
    t = thesis_columns(table)
    _require(t, ("nu", "P", "rubber_fraction"), "Fig. 6.1")
    fig, axes = _new_figure(2)
    has_rubber = "rubber" in t.columns and t["rubber"].drop_nulls().len() > 0
    a = t
    if has_rubber:
        ref = rubber if rubber is not None else sorted(t["rubber"].drop_nulls().unique())[0]
        a = t.filter(pl.col("rubber").is_null() | (pl.col("rubber") == ref)
                     | (pl.col("rubber_fraction") == 0))
        if a.is_empty():
            raise ValueError(f"rubber: no rows with rubber {ref!r}")
    curves(axes[0], a, "nu", "P", by="rubber_fraction", logy=True, panel="a")
    b = t.filter(_equals("rubber_fraction", rubber_fraction)) if has_rubber else t.clear()
    if b.is_empty() or b["rubber"].n_unique() < 2:
        _no_data(axes[1], f"no rows with several rubbers at rubber fraction "
                          f"{100 * rubber_fraction:g} %", "b")
    else:
        curves(axes[1], b, "nu", "P", by="rubber", logy=True, panel="b")
        axes[1].set_title(f"(b) rubber {100 * rubber_fraction:g} %", loc="left",
                          fontsize="medium")
    return _finish(fig, path)


def fig_6_2(table: pl.DataFrame, path: str | Path | None = None, *,
            fit_range: tuple[float, float] | None = None) -> Figure:
    """Fig. 6.2: B against (a) P on log–log axes with B ∝ P^b per rubber fraction and (b) F_v
    (log B), one curve per rubber fraction. Columns: ``P``, ``Fv``, ``B``,
    ``rubber_fraction``."""
    return _moduli_vs_pressure(table, "B", "P", path, by="rubber_fraction", figure="Fig. 6.2",
                               fit_range=fit_range, logy_fabric=True)


def fig_6_3(table: pl.DataFrame, path: str | Path | None = None, *,
            fit_range: tuple[float, float] | None = None) -> Figure:
    """Fig. 6.3: G against (a) P on log–log axes with G ∝ P^g per rubber fraction and (b) F_v
    (log G), one curve per rubber fraction. Columns: ``P``, ``Fv``, ``G``,
    ``rubber_fraction``."""
    return _moduli_vs_pressure(table, "G", "P", path, by="rubber_fraction", figure="Fig. 6.3",
                               fit_range=fit_range, logy_fabric=True)


def fig_shear_wave_velocity(table: pl.DataFrame, densities: Mapping[str, float],
                            path: str | Path | None = None, *,
                            alpha_range: tuple[float, float] = (10.0, 1000.0)) -> Figure:
    """V_s against confining stress beside the experiments: (a) V_s = sqrt(G/ρ_bulk) against P
    on log–log axes per rubber fraction, with V_s = α (P/1 kPa)^β fitted; (b) the fitted β
    against α (± standard errors) with the Cha et al. (2014) relation
    β = 0.73 − 0.27 log10 α drawn over ``alpha_range`` [m/s] and the effective-medium β = 1/6.
    The caption lists what is missing from the experiments (:data:`experiments.MISSING`) and
    the conditions that differ. Rows that are not valid measurements
    (:func:`valid_measurements`) are grey crosses in (a), left out of the fits.

    Columns: ``P``, ``G`` and the composition of
    :func:`graindem.experiments.with_shear_wave_velocity` (``rho_bulk``, or ``nu`` with
    ``phi_<species>`` or ``rubber_fraction``)."""
    t = thesis_columns(table)
    _require(t, ("P", "G"), "the V_s comparison")
    by = "rubber_fraction" if "rubber_fraction" in t.columns else None
    if by is not None:     # pure glass may carry a null rubber fraction
        t = t.with_columns(pl.col(by).cast(pl.Float64).fill_null(0.0))
    v = experiments.with_shear_wave_velocity(t, densities)
    fits = experiments.velocity_fits(t.filter(valid_measurements(t)), densities, by=by)
    fig, axes = _new_figure(2, width=5.5)
    fig.set_figheight(5.2)
    data = _usable(v, "P", "Vs", True, True)
    if data.is_empty():
        raise ValueError("G: no positive shear modulus to convert to V_s")
    valid = valid_measurements(data)
    for k, (value, group) in enumerate(_groups(data.filter(valid), by)):
        color = f"C{k % 10}"
        gx, gy = group["P"].to_numpy(), group["Vs"].to_numpy()
        label = group_label(by, value) or "DEM"
        row = fits if by is None else fits.filter(_equals(by, value))
        if row.height:
            f = row.row(0, named=True)
            label += (f": α = {format_uncertain(f['alpha'], f['alpha_err'])} m/s, "
                      f"β = {format_uncertain(f['beta'], f['beta_err'])}")
            xs = np.geomspace(gx.min(), gx.max(), 50)
            axes[0].plot(xs, f["alpha"] * (xs / experiments.REFERENCE_STRESS) ** f["beta"],
                         "--", color=color, lw=1.0)
        axes[0].plot(gx, gy, "o", ms=4, color=color, label=label)
    _draw_excluded(axes[0], data.filter(~valid), "P", "Vs")
    _axes_style(axes[0], "P", "Vs", True, True, "a")
    axes[0].set_xlabel("confining stress σ' = P [Pa]")
    axes[0].legend(fontsize="x-small")

    ax = axes[1]
    alpha = np.geomspace(*alpha_range, 100)
    ax.plot(alpha, experiments.cha_beta(alpha), "k-", lw=1.2,
            label="Cha et al. 2014 (sediments): β = 0.73 − 0.27 log α")
    ax.axhline(experiments.EMT_VELOCITY_EXPONENT, color="0.4", ls=":", lw=1.2,
               label="effective medium, fixed fabric: β = 1/6")
    for k, f in enumerate(fits.iter_rows(named=True)):
        ax.errorbar(f["alpha"], f["beta"], xerr=f["alpha_err"], yerr=f["beta_err"], fmt="o",
                    color=f"C{k % 10}", ms=5, capsize=2,
                    label=f"DEM {group_label(by, f.get('rubber_fraction')) or ''}".rstrip())
    ax.set_xscale("log")
    ax.set_xlabel("α = $V_s$ at 1 kPa [m/s]")
    ax.set_ylabel("β")
    ax.set_title("(b)", loc="left", fontsize="medium")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize="x-small")
    fig.text(0.01, 0.01, velocity_caption(), fontsize="x-small", va="bottom", wrap=True)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, format="png")
    return fig


def velocity_caption() -> str:
    """The caption of :func:`fig_shear_wave_velocity`: the missing experimental data, by
    source, and the conditions that differ."""
    lines = ["Missing from the experiments (not in the public text available):"]
    for m in experiments.MISSING:
        if m.source in ("kim_santamarina_2008", "cha_2014"):
            lines.append(f"  {experiments.SOURCES[m.source].label}: "
                         f"{m.quantity.replace('_', ' ')}")
    lines.append("DEM: isotropic periodic packings, σ' = P; Kim & Santamarina 2008: oedometer "
                 "(zero lateral strain), D_rubber/D_sand ≈ 10.")
    return "\n".join(lines)
