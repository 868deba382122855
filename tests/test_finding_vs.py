"""Finding (d) of docs/results.md: the shear-wave velocity V_s = sqrt(G/ρ_bulk) of static
states at a confining pressure P = σ' (thesis ch. 6 against Kim & Santamarina 2008).

The study is the quick version of ``examples/sand_rubber_vs.toml`` (N = 256, seed 0, μ = 0.5,
glass and rubber 1 at rubber fractions 0, 40 and 100 %, 4000-step phases, FIRE to 1e-9 in at
most 40000 iterations a relaxation) with its targets cut to 0.2 and 0.6 MPa, the ends of the
quick run; each state is reached by loading (:mod:`graindem.protocols.target_pressure`) and
probed by linear response. 60 s on 2 idle cores, up to 130 s on shared ones: the
cost is the search through the jamming region to the first target.

Measured (docs/results.md): V_s = 249 → 315 m/s (glass), 64 → 87 (40 %), 56 → 68 (rubber)
from 0.2 to 0.6 MPa here; the same ordering with N = 512 and N = 100 (seeds 0–2).

Margins, and what is asserted:
- V_s rises with P by 21–35 % per fraction here (20–79 % at N = 100, seeds 0–2). Both states
  of a fraction belong to one sample on one loading path, so the preparation-to-preparation
  scatter does not enter; only the sign is asserted.
- Across fractions the states are of different preparations, whose G scatters by about ±30 %
  at N = 256 (docs/results.md, "Sample sizes"), i.e. ±15 % in V_s. Glass lies a factor 3.6–4.7
  above either mixture at both pressures, and 40 % rubber 28 % above pure rubber at 0.6 MPa
  (42–76 % in every other sample measured): asserted. At 0.2 MPa 40 % rubber lies only
  12–26 % above pure rubber in the five preparations measured, within twice that scatter, so
  that ordering is not asserted at 0.2 MPa.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import polars as pl
import pytest

from graindem import experiments
from graindem.plots import thesis_columns
from graindem.studies import Study, Sweep

pytestmark = pytest.mark.slow

STUDY = Path(__file__).resolve().parents[1] / "examples" / "sand_rubber_vs.toml"
DENSITIES = {"glass": 2540.0, "rubber": 1270.0}
"""kg/m³ of glass and rubber (thesis Tables 5.2, 6.2), as in the study file's header."""
LOW, HIGH = 2e5, 6e5


@pytest.fixture(scope="module")
def velocity(tmp_path_factory) -> dict[tuple[float, float], float]:
    """V_s [m/s] by (rubber fraction, target P [Pa]); every state checked to be at its
    target, relaxed, with a converged response."""
    quick = Study.load(STUDY).with_quick()
    study = dataclasses.replace(quick, sweep=dataclasses.replace(quick.sweep,
                                                                 pressure=(LOW, HIGH)))
    assert study.sweep.rubber_fraction == (0.0, 0.4, 1.0) and study.packing.particles == 256
    result = Sweep(study, tmp_path_factory.mktemp("vs")).run(workers=2, progress=False)
    assert not result.failed
    table = thesis_columns(result.table).with_columns(pl.col("rubber_fraction").fill_null(0.0))
    assert table.height == 6
    for row in table.iter_rows(named=True):
        assert row["target_converged"], row["target_reason"]
        assert abs(row["P"] - row["target_pressure"]) <= row["target_tolerance"] * \
            row["target_pressure"]
        assert row["relaxed"] and row["response_converged"], row
    v = experiments.with_shear_wave_velocity(table, DENSITIES)
    return {(r["rubber_fraction"], r["target_pressure"]): r["Vs"]
            for r in v.iter_rows(named=True)}


@pytest.mark.parametrize("fraction", [0.0, 0.4, 1.0])
def test_shear_wave_velocity_rises_with_confining_pressure(velocity, fraction):
    assert velocity[fraction, HIGH] > velocity[fraction, LOW], velocity


def test_shear_wave_velocity_falls_with_rubber_fraction(velocity):
    v = velocity
    assert v[0.0, HIGH] > v[0.4, HIGH] > v[1.0, HIGH], v
    assert v[0.0, LOW] > v[0.4, LOW] and v[0.0, LOW] > v[1.0, LOW], v
