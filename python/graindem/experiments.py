"""What published experiments on glass/sand–rubber mixtures state, and how DEM moduli are put
beside them (thesis ch. 6, "Experimental comparison").

**The records.** :data:`SOURCES` are the publications; :data:`FINDINGS` what each states — a
number or range where it gives one (``low``/``high`` in ``unit``; ``None`` for an open side),
the statement itself always — and where in the publication it is stated; :data:`MISSING` what
a comparison would need but the public text of the publication does not give, with the reason.
Only published numbers are recorded: nothing is read off a figure or guessed, and a number that
is not available is a :class:`Missing` record, never a placeholder.

**The conversion.** Experiments measure wave speeds; the DEM gives moduli. A shear modulus G
[Pa] of a packing of bulk density ρ_bulk [kg/m³] gives the shear-wave speed

    V_s = sqrt(G / ρ_bulk),    ρ_bulk = ν Σ_s φ_s ρ_s,

ν the solid volume fraction, φ_s the share of species s in the solid volume, ρ_s its density.
Experiments fit V_s = α (σ'/1 kPa)^β (α [m/s] the speed at 1 kPa, β the stress sensitivity;
Cha et al. 2014, σ' the mean effective stress in the polarisation plane, equal to P in an
isotropic DEM sample), and across soils Cha et al. find β ≈ 0.73 − 0.27 log10(α/(m/s)). For a
Hertzian packing of fixed fabric, effective-medium theory gives G ∝ P^{1/3}, hence
β = 1/6 at fixed density; a coordination number rising with pressure raises it (the thesis's
G ∝ P^{0.35} corresponds to β ≈ 0.175 at constant ν). :func:`velocity_fits` fits α and β to DEM
rows per rubber fraction and puts them beside both.

Conditions that differ and are stated with every comparison: the DEM samples are isotropic and
periodic with W = 3 and equal-sized species on average; Kim & Santamarina (2008) test in an
oedometer (zero lateral strain, vertical stress) with D_rubber/D_sand ≈ 10.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np
import polars as pl

from graindem.fits import fit_groups

EMT_MODULUS_EXPONENT = 1.0 / 3.0
"""B, G ∝ P^{1/3}: effective-medium theory for Hertzian spheres of fixed fabric (thesis §5.4.3)."""
EMT_VELOCITY_EXPONENT = 1.0 / 6.0
"""β = 1/6: V_s = sqrt(G/ρ) with G ∝ P^{1/3} at fixed density (Cha et al. 2014)."""
CHA_INTERCEPT = 0.73
"""β ≈ 0.73 − 0.27 log10(α/(m/s)) across sediments (Cha et al. 2014, abstract)."""
CHA_SLOPE = 0.27
"""See :data:`CHA_INTERCEPT`."""
REFERENCE_STRESS = 1e3
"""σ' = 1 kPa, where α is read [Pa]."""


@dataclass(frozen=True)
class Source:
    """A publication: ``key`` names it in the other records, ``label`` in figures."""

    key: str
    label: str
    citation: str
    doi: str | None
    setup: str


@dataclass(frozen=True)
class Finding:
    """One statement of a source; ``low``/``high`` bound the quantity where the statement gives
    a number (``None``: open on that side, or no number), in ``unit`` ('' dimensionless)."""

    source: str
    quantity: str
    statement: str
    where: str
    low: float | None = None
    high: float | None = None
    unit: str = ""


@dataclass(frozen=True)
class Missing:
    """A quantity the comparison needs that the public text of the source does not give."""

    source: str
    quantity: str
    reason: str


SOURCES: dict[str, Source] = {s.key: s for s in (
    Source("kim_santamarina_2008", "Kim & Santamarina 2008",
           "H.-K. Kim and J. C. Santamarina, Sand–rubber mixtures (large rubber chips), "
           "Can. Geotech. J. 45(10):1457–1466 (2008)",
           None,
           "small rigid sand with large soft rubber chips at several rubber volume fractions; "
           "oedometer cell (zero lateral strain) with bender elements"),
    Source("cha_2014", "Cha et al. 2014",
           "M. Cha, J. C. Santamarina, H.-S. Kim and G.-C. Cho, Small-strain stiffness, "
           "shear-wave velocity, and soil compressibility, J. Geotech. Geoenviron. Eng. "
           "140(10):06014011 (2014)",
           "10.1061/(ASCE)GT.1943-5606.0001157",
           "compilation of shear-wave velocity–stress data of sediments"),
    Source("lee_dodds_santamarina_2007", "Lee, Dodds & Santamarina 2007",
           "J.-S. Lee, J. Dodds and J. C. Santamarina, Behavior of rigid–soft particle "
           "mixtures, J. Mater. Civ. Eng. 19(2):179–184 (2007)",
           "10.1061/(ASCE)0899-1561(2007)19:2(179)",
           "rigid sand with soft fine-grained rubber at several sand volume fractions; wave "
           "propagation, k0 loading and triaxial tests"),
    Source("taghizadeh_2021", "Taghizadeh et al. 2021",
           "K. Taghizadeh, H. Steeb, S. Luding and V. Magnanimo, Elastic waves in particulate "
           "glass–rubber mixtures, Proc. R. Soc. A 477:20200834 (2021)",
           "10.1098/rspa.2020.0834",
           "glass–rubber mixtures under hydrostatic stress in a triaxial cell; ultrasound "
           "time of flight"),
    Source("pnas_2023", "PNAS 2023",
           "X-ray 3D imaging–based microunderstanding of granular mixtures: stiffness "
           "enhancement by adding small fractions of soft particles, Proc. Natl. Acad. Sci. "
           "USA (2023)",
           "10.1073/pnas.2219999120",
           "monodisperse glass and rubber in an oedometric cell; longitudinal ultrasound and "
           "micro-X-ray tomography"),
    Source("thesis_2016", "thesis 2016",
           "The effective elastic stiffness of glass–rubber granular mixtures: numerical study "
           "and experimental comparison, master's thesis, Padova (2016)",
           None,
           "DEM, periodic isotropic packings, linear and Hertz contacts, W = 3"),
)}

FINDINGS: tuple[Finding, ...] = (
    Finding("kim_santamarina_2008", "size_ratio_rubber_to_sand",
            "rubber chips about ten times the sand size, D_r/D_s ≈ 10", "abstract",
            low=10.0, high=10.0),
    Finding("kim_santamarina_2008", "rubber_fraction_sand_controlled",
            "the sand skeleton controls the mixture response for rubber volume fraction ≤ 0.3",
            "abstract", high=0.3),
    Finding("kim_santamarina_2008", "rubber_fraction_rubber_controlled",
            "the rubber skeleton prevails for rubber volume fraction ≥ 0.6", "abstract",
            low=0.6),
    Finding("kim_santamarina_2008", "shear_wave_arrival",
            "mixtures with rubber volume fraction ≤ 0.3 show earlier shear-wave arrivals than "
            "pure sand (large incompressible rubber raises the stress in the sand near the "
            "rubber equator)", "abstract", high=0.3),
    Finding("kim_santamarina_2008", "constrained_modulus",
            "the quasi-static constrained modulus is highest in pure sand", "abstract"),
    Finding("kim_santamarina_2008", "stress_dependence",
            "constrained modulus and shear-wave velocity are power functions of the effective "
            "stress in all mixtures", "abstract"),
    Finding("cha_2014", "velocity_stress_law",
            "V_s = α (σ'_m/1 kPa)^β, σ'_m the mean effective stress in the polarisation plane, "
            "α the velocity at 1 kPa, β the stress sensitivity", "abstract"),
    Finding("cha_2014", "alpha_beta_relation",
            "β ≈ 0.73 − 0.27 log10(α/(m/s)) for all sediments compiled (α falls and β rises "
            "with compressibility); coded as cha_beta", "abstract"),
    Finding("lee_dodds_santamarina_2007", "sand_fraction_threshold",
            "moduli at small, middle and large strain rise sharply once the sand volume "
            "fraction exceeds 0.6–0.8 (a percolating network of stiff particles), i.e. rubber "
            "fraction below 0.2–0.4", "abstract", low=0.6, high=0.8),
    Finding("lee_dodds_santamarina_2007", "force_chains",
            "soft particles are not part of the high-load chains but keep stiff chains from "
            "buckling", "abstract"),
    Finding("taghizadeh_2021", "bulk_stiffness_vs_rubber",
            "bulk stiffness from the wave speed is non-linear and non-monotonic in rubber "
            "content, more so at higher pressure", "abstract"),
    Finding("taghizadeh_2021", "rubber_fraction_enhanced_damping",
            "rubber content below 30 %: enhanced damping with slightly higher stiffness and "
            "lower weight", "abstract", high=0.3),
    Finding("pnas_2023", "rubber_fraction_stiffer_regime",
            "as the soft fraction rises the effective stiffness goes non-monotonically to the "
            "soft limit, through a stiffer regime for rubber fractions of about 0.1–0.2",
            "abstract", low=0.1, high=0.2),
    Finding("thesis_2016", "bulk_modulus_pressure_exponent",
            "frictional Hertz glass: B ∝ P^0.4 (against 1/3 from effective-medium theory)",
            "§5.4.3", low=0.4, high=0.4),
    Finding("thesis_2016", "shear_modulus_pressure_exponent",
            "frictional Hertz glass: G ∝ P^0.35 (against 1/3 from effective-medium theory)",
            "§5.4.3", low=0.35, high=0.35),
)

MISSING: tuple[Missing, ...] = (
    Missing("kim_santamarina_2008", "alpha_beta_per_rubber_fraction",
            "the fitted α, β of V_s = α (σ'/1 kPa)^β for each rubber fraction are in the "
            "paper's tables and figures, which are not in the public text available; the "
            "comparison uses the Cha et al. α–β relation instead"),
    Missing("kim_santamarina_2008", "shear_wave_velocity_values",
            "measured V_s against vertical stress per mixture (the paper's figures) are not "
            "in the public text available"),
    Missing("kim_santamarina_2008", "constrained_modulus_values",
            "measured constrained moduli per mixture are not in the public text available"),
    Missing("cha_2014", "alpha_beta_scatter",
            "the spread of the compiled data about β ≈ 0.73 − 0.27 log10 α, and the α range "
            "compiled, are not in the public text available: the relation is drawn as a line "
            "without a band"),
    Missing("taghizadeh_2021", "wave_speed_values",
            "wave speeds and moduli per rubber fraction and pressure are not in the public "
            "text available"),
    Missing("pnas_2023", "stiffness_values",
            "stiffness values per rubber fraction are not in the public text available"),
)


def findings(source: str | None = None) -> tuple[Finding, ...]:
    """The findings, all or those of one source."""
    _check_source(source)
    return tuple(f for f in FINDINGS if source in (None, f.source))


def missing(source: str | None = None) -> tuple[Missing, ...]:
    """The missing quantities, all or those of one source."""
    _check_source(source)
    return tuple(m for m in MISSING if source in (None, m.source))


def _check_source(source: str | None) -> None:
    if source is not None and source not in SOURCES:
        raise ValueError(f"source: {source!r} is not one of {', '.join(SOURCES)}")


def records() -> pl.DataFrame:
    """Findings and missing quantities in one table: kind ('finding' or 'missing'), source,
    citation, doi, quantity, statement (the reason for missing ones), where, low, high, unit."""
    rows = []
    for f in FINDINGS:
        rows.append({"kind": "finding", **asdict(f)})
    for m in MISSING:
        rows.append({"kind": "missing", "source": m.source, "quantity": m.quantity,
                     "statement": m.reason, "where": None, "low": None, "high": None,
                     "unit": None})
    table = pl.DataFrame(rows, schema={"kind": pl.String, "source": pl.String,
                                       "quantity": pl.String, "statement": pl.String,
                                       "where": pl.String, "low": pl.Float64,
                                       "high": pl.Float64, "unit": pl.String})
    src = pl.DataFrame({"source": list(SOURCES),
                        "citation": [s.citation for s in SOURCES.values()],
                        "doi": [s.doi for s in SOURCES.values()]})
    return table.join(src, on="source", how="left").select(
        "kind", "source", "citation", "doi", "quantity", "statement", "where", "low", "high",
        "unit")


# ---- the conversion ------------------------------------------------------------------------


def bulk_density(volume_fraction, solid_fractions: Mapping[str, float] | Sequence[float],
                 densities: Mapping[str, float] | Sequence[float]) -> np.ndarray:
    """ρ_bulk = ν Σ_s φ_s ρ_s [kg/m³]: ν the solid volume fraction, φ_s the share of species s in
    the solid volume (summing to 1), ρ_s its density [kg/m³]. Mappings are matched by name."""
    if isinstance(solid_fractions, Mapping) != isinstance(densities, Mapping):
        raise ValueError("densities: give both solid_fractions and densities as mappings by "
                         "species name, or both as sequences")
    if isinstance(solid_fractions, Mapping):
        unknown = [s for s in solid_fractions if s not in densities]
        if unknown:
            raise ValueError(f"densities: no density for species {unknown[0]!r}")
        phi = np.array([float(solid_fractions[s]) for s in solid_fractions])
        rho = np.array([float(densities[s]) for s in solid_fractions])
    else:
        phi = np.asarray(solid_fractions, dtype=float)
        rho = np.asarray(densities, dtype=float)
        if phi.shape != rho.shape:
            raise ValueError(f"densities: has {rho.size} values for {phi.size} fractions")
    if np.any(phi < 0) or not math.isclose(float(phi.sum()), 1.0, rel_tol=1e-9):
        raise ValueError(f"solid_fractions: = {phi.tolist()} must be ≥ 0 and sum to 1")
    if np.any(~np.isfinite(rho) | (rho <= 0)):
        raise ValueError(f"densities: = {rho.tolist()} must be finite and > 0")
    nu = np.asarray(volume_fraction, dtype=float)
    if np.any(~np.isfinite(nu) | (nu <= 0) | (nu >= 1)):
        raise ValueError("volume_fraction: must lie in (0, 1)")
    return nu * float(phi @ rho)


def shear_wave_velocity(shear_modulus, density) -> np.ndarray:
    """V_s = sqrt(G / ρ_bulk) [m/s], G [Pa], ρ_bulk [kg/m³]; NaN where G ≤ 0 (no rigidity)."""
    g = np.asarray(shear_modulus, dtype=float)
    rho = np.asarray(density, dtype=float)
    if np.any(~np.isfinite(rho) | (rho <= 0)):
        raise ValueError("density: must be finite and > 0")
    with np.errstate(invalid="ignore"):
        return np.where(g > 0, np.sqrt(np.where(g > 0, g, 0.0) / rho), np.nan)


def cha_beta(alpha) -> np.ndarray:
    """β = 0.73 − 0.27 log10(α/(m/s)) (Cha et al. 2014), α [m/s] > 0."""
    a = np.asarray(alpha, dtype=float)
    if np.any(~np.isfinite(a) | (a <= 0)):
        raise ValueError("alpha: must be finite and > 0 m/s")
    return CHA_INTERCEPT - CHA_SLOPE * np.log10(a)


def with_shear_wave_velocity(table: pl.DataFrame, densities: Mapping[str, float], *,
                             rubber: str = "rubber", glass: str = "glass") -> pl.DataFrame:
    """``table`` with columns ``rho_bulk`` [kg/m³] and ``Vs`` [m/s] added.

    The table needs ``G`` [Pa] and the composition, found in this order: a ``rho_bulk`` column
    (e.g. from :func:`graindem.mixture.mixture_row`); columns ``nu`` and ``phi_<species>`` for
    every species of ``densities``; or ``nu`` and ``rubber_fraction`` (the rubber's share of the
    solid volume, the rest glass; null or absent means pure glass), with ``densities`` giving
    ``rubber`` and ``glass``."""
    if "G" not in table.columns:
        raise ValueError("table: needs a column 'G' (shear modulus, Pa)")
    if "rho_bulk" in table.columns:
        rho = table["rho_bulk"].cast(pl.Float64).to_numpy()
    else:
        if "nu" not in table.columns:
            raise ValueError("table: needs 'rho_bulk', or 'nu' with the composition")
        nu = table["nu"].cast(pl.Float64).to_numpy()
        phi_columns = [f"phi_{s}" for s in densities]
        if all(c in table.columns for c in phi_columns):
            phi = np.column_stack([table[c].cast(pl.Float64).to_numpy() for c in phi_columns])
            rho = np.array([bulk_density(v, p, list(densities.values()))
                            for v, p in zip(nu, phi, strict=True)])
        else:
            for s in (rubber, glass):
                if s not in densities:
                    raise ValueError(f"densities: needs the density of {s!r}")
            f = (table["rubber_fraction"].cast(pl.Float64).fill_null(0.0).to_numpy()
                 if "rubber_fraction" in table.columns else np.zeros(len(table)))
            rho = np.array([bulk_density(v, {glass: 1 - x, rubber: x}, densities)
                            for v, x in zip(nu, f, strict=True)])
    return table.with_columns(pl.Series("rho_bulk", rho, dtype=pl.Float64),
                              pl.Series("Vs", shear_wave_velocity(table["G"].cast(pl.Float64)
                                                                  .to_numpy(), rho)))


def velocity_fits(table: pl.DataFrame, densities: Mapping[str, float], *,
                  by: str | Sequence[str] | None = "rubber_fraction", bootstrap: int = 0,
                  rubber: str = "rubber", glass: str = "glass") -> pl.DataFrame:
    """α [m/s] and β of V_s = α (P/1 kPa)^β per group of ``by``, beside Cha et al. and EMT.

    ``table`` holds DEM rows with ``P`` [Pa], ``G`` [Pa] and the composition of
    :func:`with_shear_wave_velocity`. Columns of the result: the ``by`` columns, ``alpha``,
    ``alpha_err``, ``beta``, ``beta_err``, ``n`` (rows fitted; rows with P ≤ 0 or G ≤ 0 are left
    out), ``beta_cha`` (0.73 − 0.27 log10 α at the fitted α), ``beta_minus_cha``,
    ``beta_emt`` (1/6), ``beta_minus_emt``. P stands for σ'_m: the DEM samples are isotropic."""
    if "P" not in table.columns:
        raise ValueError("table: needs a column 'P' (pressure, Pa)")
    v = with_shear_wave_velocity(table, densities, rubber=rubber, glass=glass)
    fits = fit_groups(v, "P", "Vs", by, x_ref=REFERENCE_STRESS, bootstrap=bootstrap)
    keys = [] if by is None else [by] if isinstance(by, str) else list(by)
    out = fits.select(*keys, pl.col("a").alias("alpha"), pl.col("a_err").alias("alpha_err"),
                      pl.col("b").alias("beta"), pl.col("b_err").alias("beta_err"), "n")
    beta_cha = cha_beta(out["alpha"].to_numpy()) if len(out) else np.array([])
    return out.with_columns(
        pl.Series("beta_cha", beta_cha, dtype=pl.Float64),
        (pl.col("beta") - pl.Series(beta_cha, dtype=pl.Float64)).alias("beta_minus_cha"),
        pl.lit(EMT_VELOCITY_EXPONENT).alias("beta_emt"),
        (pl.col("beta") - EMT_VELOCITY_EXPONENT).alias("beta_minus_emt"),
    )
