"""The study files of the thesis shipped in ``examples/`` load, describe the thesis's studies
(Tables 5.1, 5.2, 6.1, 6.2), and the quick versions of three of them run as documented."""

from __future__ import annotations

from pathlib import Path

import polars as pl
import pytest

from graindem.plots import valid_measurements
from graindem.studies import Study, Sweep, samples

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FILES = ("friction_sweep", "hertz_glass", "glass_rubber", "sand_rubber_vs")


@pytest.mark.parametrize("name", FILES)
def test_study_file_loads_and_has_a_quick_version(name):
    study = Study.load(EXAMPLES / f"{name}.toml")
    assert study.name == name
    q = study.with_quick()
    assert q.packing.particles <= 256
    assert 1 <= len(samples(q)) <= len(samples(study))
    assert Study.from_dict(study.to_dict()) == study


def test_friction_sweep_is_table_5_1():
    s = Study.load(EXAMPLES / "friction_sweep.toml")
    assert s.contact.law == "linear" and s.packing.particles == 9261
    assert s.materials[0].stiffness == 1e8 and s.materials[0].tangential_stiffness == 2e7
    assert min(s.sweep.friction) == 0.0 and max(s.sweep.friction) == 1.0
    assert s.prepare.branch == (0.5, 0.82)
    assert [p.steps for p in s.prepare.phases] == [4000] * 5


def test_hertz_glass_is_table_5_2():
    s = Study.load(EXAMPLES / "hertz_glass.toml")
    assert s.contact.law == "hertz" and s.packing.particles == 4096
    assert s.packing.mean_radius == 2e-3
    assert abs(s.materials[0].effective_modulus - 2.4167e10) < 1e6
    assert [p.steps for p in s.prepare.phases] == [20000] * 5


def test_glass_rubber_is_tables_6_1_and_6_2():
    s = Study.load(EXAMPLES / "glass_rubber.toml")
    table_6_1 = (0, 5, 10, 15, 18, 20, 25, 28, 30, 32, 35, 38, 40, 45, 50, 55, 60, 70, 80, 90, 100)
    assert [round(100 * f) for f in s.sweep.rubber_fraction] == list(table_6_1)
    assert s.sweep.rubber_stiffness == ("rubber_1", "rubber_2", "rubber_3")
    shear = {x.rubber_shear_modulus for x in samples(s) if x.rubber_fraction > 0}
    assert shear == {5e7, 1e8, 1.5e8}


def test_sand_rubber_probes_states_by_pressure():
    s = Study.load(EXAMPLES / "sand_rubber_vs.toml")
    assert s.sweep.state_variable == "pressure"
    assert min(s.sweep.rubber_fraction) == 0.0 and max(s.sweep.rubber_fraction) == 1.0


def test_friction_sweep_quick_runs(tmp_path):
    """The quick friction sweep as `graindem study --quick` runs it (N = 256, 400-step phases,
    μ ∈ {0, 1}, ν ∈ {0.80, 0.72, 0.64}), every modulus finite, and every state a valid
    measurement but the frictionless one at 0.64, below this packing's jamming point (C* = 0:
    no load-bearing network; P* ~ 1e-11 from rattlers still touching when the probe stops
    after its first relaxation); about 10 s on 2 cores. The frictional
    states relax within the quick cap of 20000 steps a relaxation (spins damped with the
    translations, :func:`graindem.protocols.relax.spin_damping`)."""
    q = Study.load(EXAMPLES / "friction_sweep.toml").with_quick()
    result = Sweep(q, tmp_path).run(workers=2, progress=False)
    assert result.computed == 2 and not result.failed
    t = result.table
    assert t.height == 6
    assert t["bulk_modulus_star"].is_finite().all()
    invalid = t.filter(~valid_measurements(t))
    assert invalid.select("friction", "target_volume_fraction").rows() == [(0.0, 0.64)]
    assert invalid["coordination_nonrattler"][0] == 0 and invalid["pressure_star"][0] < 1e-9
    assert t.filter(pl.col("friction") > 0)["relaxed"].all()


def test_glass_rubber_quick_runs_every_sample_to_valid_measurements(tmp_path):
    """The quick mixtures (N = 256, the full 20000-step phases, rubber 0/35/100 % × three
    rubbers, ν ∈ {0.70, 0.66, 0.64}): every sample stored, every state relaxed and solved, and
    at fixed ν the pressure falls with the rubber fraction (thesis Fig. 6.1a); about 20 s on
    2 cores."""
    q = Study.load(EXAMPLES / "glass_rubber.toml").with_quick()
    result = Sweep(q, tmp_path).run(workers=2, progress=False)
    assert result.computed == 7 and not result.failed  # glass alone is one sample, not three
    t = result.table
    assert t.height == 9 * 3 and valid_measurements(t).all()
    for (stiffness, nu), rows in t.group_by("rubber_stiffness", "target_volume_fraction"):
        by_fraction = rows.sort("rubber_fraction")
        assert by_fraction["rubber_fraction"].to_list() == [0.0, 0.35, 1.0]
        assert by_fraction["pressure"].diff().drop_nulls().lt(0).all(), (stiffness, nu)


def test_hertz_glass_quick_runs_both_frictions_to_valid_measurements(tmp_path):
    """The quick Hertz glass (N = 256, 4000-step phases, μ ∈ {0, 0.5}, five states on the
    decompression from ν = 0.82): with the study's guard at 0.8 of a radius both samples are
    stored, every state is relaxed and solved, and B and G rise with P along the branch
    (thesis Figs. 5.6–5.7); about 6 s on 2 cores."""
    q = Study.load(EXAMPLES / "hertz_glass.toml").with_quick()
    assert q.contact.max_overlap_fraction == 0.8
    result = Sweep(q, tmp_path).run(workers=2, progress=False)
    assert result.computed == 2 and not result.failed
    t = result.table
    assert t.height == 2 * 5 and valid_measurements(t).all()
    for (mu,), rows in t.group_by("friction"):
        branch = rows.sort("pressure")
        for modulus in ("bulk_modulus", "shear_modulus"):
            assert branch[modulus].diff().drop_nulls().gt(0).all(), (mu, modulus)
