"""The command line: ``study`` runs and resumes a sweep, ``plot`` draws a table, ``info``
describes the installation, and bad input exits with status 2 and a message naming the key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import polars as pl
import pytest

from graindem.cli import duration, main, timing_line
from graindem.studies import Study, Sweep, SweepTiming

STUDY = """
name = "collisions"
[materials]
glass = "linear_glass"
[sweep]
friction = [0.0, 0.25, 0.5, 1.0]
volume_fraction = [0.6, 0.65, 0.7, 0.8]
seeds = [1, 2]
[quick]
points = 2
states = 2
"""
STAND_IN = "test_sweep:collision"


@pytest.fixture
def study_file(tmp_path) -> Path:
    path = tmp_path / "collisions.toml"
    path.write_text(STUDY)
    return path


def test_study_runs_then_resumes(study_file, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["study", str(study_file), "--out", str(out), "--workers", "0", "--sample",
            STAND_IN, "--no-progress"]
    assert main(argv) == 0
    assert "computed 8, reused 0; 32 rows" in capsys.readouterr().out
    table = pl.read_parquet(out / "table.parquet")
    assert table.height == 4 * 2 * 4
    assert pl.read_csv(out / "table.csv").height == table.height
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "computed 0, reused 8" in captured.out
    assert "8 already stored" in captured.err


def test_status_runs_nothing_and_counts_the_stages(study_file, tmp_path, capsys):
    """8 samples of 4 states: 8 × (1 + 4) stages. The stand-in function keeps no work, so a
    sample counts only once stored."""
    out = tmp_path / "out"
    argv = ["study", str(study_file), "--out", str(out), "--sample", STAND_IN]
    assert main([*argv, "--status"]) == 0
    assert capsys.readouterr().out.strip() == (
        f"collisions: 0 of 40 stages done, 0 of 8 samples stored in {out}")
    assert not out.exists()
    assert main([*argv, "--quick", "--workers", "0", "--no-progress"]) == 0
    capsys.readouterr()
    assert main([*argv, "--quick", "--status"]) == 0  # the quick study's 2 × (1 + 2)
    assert capsys.readouterr().out.strip() == (
        f"collisions: 6 of 6 stages done, 2 of 2 samples stored in {out}")


def test_status_projects_the_stages_left_from_those_timed(tmp_path, capsys):
    """The built-in function times its stages: after a run of TINY (two samples of two states)
    with one sample's result then deleted, ``--status`` projects its three stages at the mean
    of the other sample's, and says that nothing is left once it is computed again."""
    from test_sweep import TINY

    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    out = tmp_path / "out"
    argv = ["study", str(path), "--out", str(out), "--workers", "0", "--no-progress"]
    assert main(argv) == 0
    sweep = Sweep(Study.from_toml(TINY), out)
    lost = sweep.samples[1]
    sweep.result_path(lost).unlink()
    sweep.seconds_path(lost).unlink()
    capsys.readouterr()
    assert main([*argv, "--status"]) == 0
    counts, time_line = capsys.readouterr().out.strip().splitlines()
    assert counts == f"tiny: 3 of 6 stages done, 1 of 2 samples stored in {out}"
    timing = sweep.timing()
    assert (len(timing.preparations), len(timing.states)) == (1, 2)
    assert time_line == timing_line(timing)
    assert time_line.startswith("time: 1 preparation timed, ")
    assert f"the 3 stages left ≈ {duration(timing.remaining())} of one worker" in time_line
    assert main(argv) == 0
    assert "time: 1 preparation timed" in capsys.readouterr().err  # at the start of the run
    assert main([*argv, "--status"]) == 0
    time_line = capsys.readouterr().out.strip().splitlines()[1]
    assert time_line.startswith("time: 2 preparations timed, ")
    assert time_line.endswith("4 probed states timed, "
                              f"{duration(sum(sweep.timing().states) / 4)} each on average; "
                              "nothing left")


def test_the_time_line_reads_the_projection():
    assert timing_line(SweepTiming((600.0, 840.0), (40.0, 60.0), 1, 6), workers=2) == (
        "time: 2 preparations timed, 12 min each on average; 2 probed states timed, 50 s each "
        "on average; the 7 stages left ≈ 17 min of one worker (8.5 min on 2)")
    assert timing_line(SweepTiming((600.0,), (), 0, 2)) == (
        "time: 1 preparation timed, 10 min each on average; the 2 stages left: no probed "
        "state timed yet")
    assert timing_line(SweepTiming((), (30.0,), 1, 0)) == (
        "time: 1 probed state timed, 30 s each on average; the 1 stage left: no preparation "
        "timed yet")
    assert timing_line(SweepTiming((), (30.0,), 0, 0)) == (
        "time: 1 probed state timed, 30 s each on average; nothing left")
    assert [duration(s) for s in (0.5, 59.0, 90.0, 5400.0, 9e5)] == [
        "0.5 s", "59 s", "1.5 min", "1.5 h", "250 h"]


def test_quick_runs_the_small_version(study_file, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["study", str(study_file), "--quick", "--workers", "0", "--sample", STAND_IN,
                 "--no-progress"]) == 0
    table = pl.read_parquet(tmp_path / "results" / "collisions-quick" / "table.parquet")
    assert table["friction"].unique().sort().to_list() == [0.0, 1.0]
    assert table["speed"].unique().sort().to_list() == [0.6, 0.8]
    assert table["seed"].unique().to_list() == [1]


def test_bad_study_exits_2_naming_the_key(study_file, tmp_path, capsys):
    study_file.write_text(STUDY.replace("seeds = [1, 2]", "seeds = [1, -2]"))
    assert main(["study", str(study_file), "--out", str(tmp_path / "o")]) == 2
    assert "graindem study: error: study.sweep.seeds[1]: = -2 must be >= 0" in \
        capsys.readouterr().err
    study_file.write_text(STUDY)
    assert main(["study", str(study_file), "--sample", "nowhere"]) == 2
    assert "--sample: = 'nowhere' must read MODULE:FUNCTION" in capsys.readouterr().err


def test_a_checkpoint_that_cannot_be_read_exits_2_naming_it(tmp_path, capsys):
    """Input that is not there is bad input (status 2), as for the study file and the table;
    a file of the wrong kind is named by the checkpoint reader."""
    missing = tmp_path / "nothing.npz"
    assert main(["probe", str(missing)]) == 2
    assert (f"graindem probe: error: CHECKPOINT: {missing} cannot be read (No such file or "
            "directory)") in capsys.readouterr().err
    junk = tmp_path / "junk.npz"
    junk.write_text("junk")
    assert main(["probe", str(junk)]) == 2
    assert f"{junk}: foreign checkpoint" in capsys.readouterr().err


def test_an_output_path_that_cannot_be_written_exits_1_naming_it(study_file, tmp_path, capsys):
    taken = tmp_path / "a_file"
    taken.write_text("")
    assert main(["study", str(study_file), "--out", str(taken / "sub"), "--workers", "0",
                 "--sample", STAND_IN, "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("graindem study: error: ") and str(taken) in err[-1]


def test_failed_samples_exit_1(study_file, tmp_path, capsys):
    code = main(["study", str(study_file), "--out", str(tmp_path / "o"), "--workers", "0",
                 "--sample", "test_sweep:failing_at_friction_half", "--no-progress"])
    assert code == 1
    assert "2 sample(s) failed" in capsys.readouterr().err


def test_plot_writes_a_png(study_file, tmp_path, capsys):
    out = tmp_path / "out"
    main(["study", str(study_file), "--out", str(out), "--workers", "0", "--sample", STAND_IN,
          "--no-progress"])
    png = tmp_path / "e.png"
    assert main(["plot", str(out / "table.csv"), "--x", "speed", "--y", "normal_restitution",
                 "--hue", "friction", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    assert main(["plot", str(out / "table.parquet"), "--x", "speed", "--y", "B"]) == 2
    assert "--y: column 'B' is not in the table" in capsys.readouterr().err


def test_info_runs_as_a_program():
    done = subprocess.run([sys.executable, "-m", "graindem.cli", "info"], capture_output=True,
                          text=True, timeout=60, check=True)
    import graindem

    assert done.stdout.startswith(f"graindem {graindem.__version__}\n")
    for word in ("engine threads:", "cores:", "memory:", "linear_glass", "rubber_3",
                 "2.4167e+10", "6.6667e+07"):   # E* of glass and rubber 1 (Tables 5.2, 6.2)
        assert word in done.stdout


def test_prepare_then_probe_reproduces_the_sweep_row(tmp_path, capsys):
    from test_sweep import TINY

    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    out = tmp_path / "out"
    assert main(["study", str(study), "--out", str(out), "--workers", "0", "--no-progress"]) == 0
    row = pl.read_parquet(out / "table.parquet").filter(
        (pl.col("friction") == 0.5) & (pl.col("target_volume_fraction") == 0.71)).row(0, named=True)
    assert main(["prepare", str(study), "--out", str(out), "--friction", "0.5"]) == 0
    folder = out / "prepare" / row["sample"]
    assert pl.read_parquet(folder / "series.parquet")["phase"].unique().sort().to_list() == \
        ["compress", "decompress"]
    probed = tmp_path / "probe.csv"
    assert main(["probe", str(folder / "state1.npz"), "--study", str(study),
                 "--out", str(probed)]) == 0
    again = pl.read_csv(probed).row(0, named=True)
    # the checkpoint is the exact state, and the probe is deterministic: the same numbers
    for col in ("volume_fraction", "pressure", "bulk_modulus", "shear_modulus"):
        assert again[col] == pytest.approx(row[col], rel=1e-12), col
    capsys.readouterr()
    assert main(["prepare", str(study), "--out", str(out), "--friction", "0.3"]) == 2
    assert "--friction: = 0.3 is not on the study's axis (0.0, 0.5)" in capsys.readouterr().err


def test_prepare_then_probe_quick_reproduces_the_quick_sweep_row(tmp_path, capsys):
    """The quick study caps the probe's relaxations at a tenth of the steps: ``probe --quick``
    takes those settings, as does a probe without ``--study`` (``prepare --quick`` recorded
    them in the checkpoint), so both give the quick table's numbers; the full ones do not."""
    from test_sweep import TINY

    # TINY's phases, ten times longer, so that the quick version prepares what TINY does
    study = tmp_path / "tiny.toml"
    study.write_text(TINY.replace("steps = 300", "steps = 3000")
                     .replace("steps = 600", "steps = 6000")
                     .replace("max_steps = 3000", "max_steps = 5000"))
    out = tmp_path / "out"
    assert main(["study", str(study), "--quick", "--out", str(out), "--workers", "0",
                 "--no-progress"]) == 0
    row = pl.read_parquet(out / "table.parquet").filter(
        (pl.col("friction") == 0.5) & (pl.col("target_volume_fraction") == 0.71)).row(0, named=True)
    assert main(["prepare", str(study), "--quick", "--out", str(out), "--friction", "0.5"]) == 0
    state = out / "prepare" / row["sample"] / "state1.npz"
    columns = ("relaxation_steps", "bulk_modulus", "shear_modulus")
    probed = {}
    for name, options in (("quick", ["--study", str(study), "--quick"]), ("recorded", []),
                          ("full", ["--study", str(study)])):
        table = tmp_path / f"probe_{name}.csv"
        assert main(["probe", str(state), *options, "--out", str(table)]) == 0
        probed[name] = pl.read_csv(table).row(0, named=True)
    for name in ("quick", "recorded"):
        for col in columns:
            assert probed[name][col] == pytest.approx(row[col], rel=1e-12), (name, col)
    assert any(probed["full"][col] != pytest.approx(row[col], rel=1e-12) for col in columns)
    capsys.readouterr()
    assert main(["probe", str(state), "--quick"]) == 2
    assert "--quick: takes the [quick] settings of a study; give --study too" in \
        capsys.readouterr().err
    # settings another version recorded are refused by name, not with a traceback
    from graindem.io.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint

    metadata = read_checkpoint(state).metadata
    foreign = tmp_path / "foreign.npz"
    save_checkpoint(load_checkpoint(state), foreign,
                    metadata={**metadata, "probe": {**metadata["probe"], "bogus": 1}})
    assert main(["probe", str(foreign)]) == 2
    assert f"CHECKPOINT: the probe settings recorded in {foreign} are not this version's" in \
        capsys.readouterr().err


def test_plot_draws_a_thesis_figure_from_a_sweep_table(tmp_path):
    from test_sweep import TINY

    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    out = tmp_path / "out"
    assert main(["study", str(study), "--out", str(out), "--workers", "0", "--no-progress"]) == 0
    assert main(["plot", str(out / "table.parquet"), "--figure", "5.4"]) == 0
    assert (out / "fig_5_4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


LINEAR_RESPONSE = """
name = "lr"
[materials]
glass = "linear_glass"
[probe]
method = "linear_response"
[sweep]
friction = [0.0]
volume_fraction = [0.7]
"""


def test_probe_measures_a_lammps_data_file_as_the_python_api_does(tmp_path, capsys):
    """``probe FILE.data --material linear_glass``: the data file's scene, of that preset with
    the study defaults' contact settings, probed with the settings of ``--study``; the same
    numbers as the scene read and probed in Python. So for a dump's last frame, or the one
    ``--frame`` names. Bad options name themselves."""
    from _packings import packing

    from graindem import LINEAR_GLASS, SI
    from graindem.io.lammps_data import from_dump, read_data
    from graindem.io.lammps_deck import data_file
    from graindem.io.lammps_dump import read_dump, write_dump
    from graindem.studies.config import ContactLaw
    from graindem.studies.elastic import probe_state

    base = packing(80, 4, fraction_max=0.72)
    path = tmp_path / "packing.data"
    path.write_text(data_file(base))
    study = tmp_path / "lr.toml"
    study.write_text(LINEAR_RESPONSE)
    table = tmp_path / "row.csv"
    assert main(["probe", str(path), "--material", "linear_glass", "--study", str(study),
                 "--out", str(table)]) == 0
    row = pl.read_csv(table).row(0, named=True)
    assert row["data_file"] == str(path) and row["relaxed"]
    c = ContactLaw()
    options = {"law": "linear", "tangential": "none", "dt": c.time_step,
               "background_damping": c.background_damping,
               "max_overlap_fraction": c.max_overlap_fraction, "units": SI}
    sim = read_data(path).simulation([LINEAR_GLASS], **options)
    expected = probe_state(Study.from_toml(LINEAR_RESPONSE).probe, sim)
    for col in ("pressure", "bulk_modulus", "shear_modulus", "coordination"):
        assert row[col] == pytest.approx(expected[col], rel=1e-12), col
    assert row["bulk_modulus"] > 0  # G of 80 frictionless spheres at fixed box may be < 0
    dump = tmp_path / "packing.dump"
    write_dump(base, dump)
    base.run(10)
    write_dump(base, dump, append=True)
    for frame, index in ((None, -1), ("0", 0)):
        table = tmp_path / f"dump{index}.csv"
        assert main(["probe", str(dump), "--material", "linear_glass", "--study", str(study),
                     "--out", str(table), *(["--frame", frame] if frame else [])]) == 0
        row = pl.read_csv(table).row(0, named=True)
        scene = from_dump(read_dump(dump)[index]).simulation([LINEAR_GLASS], **options)
        expected = probe_state(Study.from_toml(LINEAR_RESPONSE).probe, scene)
        for col in ("pressure", "bulk_modulus", "shear_modulus"):
            assert row[col] == pytest.approx(expected[col], rel=1e-12), (index, col)
    capsys.readouterr()
    for options, message in (
            ([], f"--material: {path} is not a checkpoint (.npz)"),
            (["--friction", "0.5"], "--friction: sets up the scene of a LAMMPS data file"),
            (["--material", "steel"], "--material: 'steel' is not a preset"),
            (["--material", "glass", "--material", "glass"],
             "--material: 2 given for the 1 atom types"),
            (["--material", "glass", "--frame", "0"], f"frame: {path} is a data file"),
            (["--frame", "0"], "--frame: sets up the scene of a LAMMPS data file")):
        assert main(["probe", str(path), *options]) == 2
        assert message in capsys.readouterr().err, options
    assert main(["probe", str(dump), "--material", "glass", "--frame", "5"]) == 2
    assert f"frame: = 5 is not one of the 2 frames of {dump}" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse's own refusal, status 2
        main(["probe", str(path), "--material", "glass", "--units", "lj"])
    assert "--units: invalid choice: 'lj'" in capsys.readouterr().err
