"""The README's quickstart (``examples/quickstart.py``) on a setting small enough for seconds:
it must write the table (Parquet and CSV) and the figure, and every modulus must be finite and
positive (all three probed states, ν ≥ 0.68, lie above jamming of a W = 3 packing, ν_c ≈ 0.64
frictional to 0.66 frictionless)."""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path

import polars as pl

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _quickstart():
    sys.path.insert(0, str(EXAMPLES))
    try:
        return importlib.import_module("quickstart")
    finally:
        sys.path.remove(str(EXAMPLES))


def test_quickstart_writes_table_and_figure(tmp_path):
    qs = _quickstart()
    # N = 64 and short phases: a few seconds, yet still 3 states × 2 frictions of jammed packings
    study = qs.quickstart_study(particles=64, phase_steps=600, relaxation_steps=5000)
    r = qs.run_quickstart(tmp_path / "quickstart", study=study, workers=0, progress=False)
    for path in (r.table_path, r.csv_path, r.figure_path):
        assert path.exists() and path.stat().st_size > 0, path
    assert r.figure_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert r.table.height == 6
    assert sorted(set(r.table["friction"])) == [0.0, 0.5]
    assert pl.read_parquet(r.table_path).equals(r.table)
    for column in ("bulk_modulus_star", "shear_modulus_star"):
        for value in r.table[column]:
            assert math.isfinite(value) and value > 0, (column, value)


def test_quickstart_default_study_matches_its_docstring():
    s = _quickstart().quickstart_study()
    assert s.packing.particles == 256
    assert s.contact.law == "linear"
    assert s.sweep.friction == (0.0, 0.5)
    assert s.sweep.volume_fraction == (0.80, 0.74, 0.68)
    assert s.prepare.branch == (0.6, 0.82)


def test_an_interrupted_quickstart_says_what_is_kept_and_exits_130(monkeypatch, capsys):
    from graindem.studies import SweepInterrupted, SweepResult

    qs = _quickstart()
    stored = SweepResult(table=pl.DataFrame(), computed=1, reused=0,
                         table_path=Path("out/table.parquet"))

    def interrupted(*args, **kwargs):
        raise SweepInterrupted(stored, total=2)

    monkeypatch.setattr(qs, "run_quickstart", interrupted)
    assert qs.main(["--out", "out"]) == 130
    err = capsys.readouterr().err
    assert "interrupted: 1 of 2 samples stored" in err and "Traceback" not in err
