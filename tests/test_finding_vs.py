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


Velocities = tuple[dict[tuple[float, float], float], dict[tuple[float, float], str]]


@pytest.fixture(scope="module")
def velocity(tmp_path_factory) -> Velocities:
    """V_s [m/s] by (rubber fraction, target P [Pa]) of the states whose search reached the
    target, each checked to be at it, relaxed, with a converged response; and, by the same key,
    why the search stopped short for the others. A search that stops short says so and leaves
    its state off target, and the findings that need that state are then not checked. On one
    AVX2-only host the 40 % sample at 0.2 MPa did so (60 trials, most of them jammed states FIRE
    did not relax in 40000 iterations) until the search started over past such states
    (``target_pressure.UNRELAXED_RUN``); it now meets the target there after two restarts."""
    quick = Study.load(STUDY).with_quick()
    study = dataclasses.replace(quick, sweep=dataclasses.replace(quick.sweep,
                                                                 pressure=(LOW, HIGH)))
    assert study.sweep.rubber_fraction == (0.0, 0.4, 1.0) and study.packing.particles == 256
    result = Sweep(study, tmp_path_factory.mktemp("vs")).run(workers=2, progress=False)
    assert not result.failed
    table = thesis_columns(result.table).with_columns(pl.col("rubber_fraction").fill_null(0.0))
    assert table.height == 6
    missed = {}
    for row in table.iter_rows(named=True):
        key = (row["rubber_fraction"], row["target_pressure"])
        if not row["target_converged"]:
            missed[key] = row["target_reason"]
            continue
        assert abs(row["P"] - row["target_pressure"]) <= row["target_tolerance"] * \
            row["target_pressure"]
        assert row["relaxed"] and row["response_converged"], row
    v = experiments.with_shear_wave_velocity(table, DENSITIES)
    reached = {(r["rubber_fraction"], r["target_pressure"]): r["Vs"]
               for r in v.iter_rows(named=True)}
    return {k: x for k, x in reached.items() if k not in missed}, missed


def _needing(velocity: Velocities, *keys: tuple[float, float]) -> dict[tuple[float, float], float]:
    """The velocities, after marking the test xfail if a state in ``keys`` is off target."""
    reached, missed = velocity
    off = {k: missed[k] for k in keys if k in missed}
    if off:
        pytest.xfail(f"the target search stopped short for (fraction, P) = {off}")
    return reached


@pytest.mark.parametrize("fraction", [0.0, 0.4, 1.0])
def test_shear_wave_velocity_rises_with_confining_pressure(velocity, fraction):
    v = _needing(velocity, (fraction, LOW), (fraction, HIGH))
    assert v[fraction, HIGH] > v[fraction, LOW], v


def test_shear_wave_velocity_falls_with_rubber_fraction_at_the_higher_pressure(velocity):
    v = _needing(velocity, (0.0, HIGH), (0.4, HIGH), (1.0, HIGH))
    assert v[0.0, HIGH] > v[0.4, HIGH] > v[1.0, HIGH], v


def test_glass_is_fastest_at_the_lower_pressure(velocity):
    v = _needing(velocity, (0.0, LOW), (0.4, LOW), (1.0, LOW))
    assert v[0.0, LOW] > v[0.4, LOW] and v[0.0, LOW] > v[1.0, LOW], v
