"""The resumable sweep: one stored result per sample, nothing recomputed on a rerun, nothing lost
when the run is killed, and a table that depends only on the parameters.

The sample function here is a cheap stand-in for preparation and probing: an oblique collision of
two spheres of the sample's material, one row per "state" (read as the impact speed), so that
every sweep parameter (friction through the tangential force, seed through the impact angle)
changes the result. It logs each call to the file named by ``GRAINDEM_TEST_CALL_LOG`` and sleeps
``GRAINDEM_TEST_DELAY`` seconds, so that a test can count calls and kill a run halfway.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from graindem import Simulation
from graindem.studies import Study, Sweep, SweepError, SweepProgress, SweepTiming
from graindem.studies.elastic import whole_counts
from graindem.studies.samples import Sample

CALL_LOG = "GRAINDEM_TEST_CALL_LOG"
DELAY = "GRAINDEM_TEST_DELAY"


def _log_call(sample: Sample) -> None:
    log = os.environ.get(CALL_LOG)
    if log:
        with open(log, "a") as f:
            f.write(sample.key + "\n")
    time.sleep(float(os.environ.get(DELAY, "0")))


def collision(sample: Sample) -> pl.DataFrame:
    """Sphere 1 (the sample's first material) hits sphere 2 (its last material: the rubber of
    a mixture), at rest, touching, contact normal at angle θ(seed) to the velocity, at each
    state's value in m/s; rows: normal restitution and the ratio of the tangential relative
    velocity after/before."""
    _log_call(sample)
    r = sample.packing.mean_radius
    theta = np.random.default_rng(sample.seed).uniform(0.2, 0.6)
    n = np.array([np.cos(theta), np.sin(theta), 0.0])
    rows = []
    for v in sample.states:
        sim = Simulation(radius=[r, r], position=[[0, 0, 0], 2 * r * n],
                         velocity=[[v, 0, 0], [0, 0, 0]], materials=list(sample.materials),
                         material=[0, len(sample.materials) - 1], law=sample.contact.law,
                         tangential=sample.contact.tangential, dt=sample.contact.time_step,
                         threads=1)
        before = np.array([-v, 0.0, 0.0])  # v_2 - v_1
        sim.run(1500)  # > t_c = π sqrt(m_ij/k) of every pair used here (≤ 6.4 µs)
        after = sim.velocity[1] - sim.velocity[0]
        t_before = before - (before @ n) * n
        t_after = after - (after @ n) * n
        rows.append({"speed": v, "angle": theta,
                     "normal_restitution": -(after @ n) / (before @ n),
                     "tangential_ratio": float(np.linalg.norm(t_after) / np.linalg.norm(t_before))})
    return pl.DataFrame(rows)


def failing_at_friction_half(sample: Sample) -> pl.DataFrame:
    if sample.friction == 0.5:
        _log_call(sample)
        raise RuntimeError("this sample cannot be computed")
    return collision(sample)


def not_a_frame(sample: Sample):
    return {"speed": 1.0}


def small_study(**sweep) -> Study:
    axes = {"friction": [0.0, 0.5, 1.0], "volume_fraction": [0.6, 0.7], "seeds": [1, 2]}
    axes.update(sweep)
    return Study(name="collisions", materials={"glass": "linear_glass"}, sweep=axes)


def calls(log: Path) -> list[str]:
    return log.read_text().split() if log.exists() else []


def stored(sweep: Sweep) -> dict[str, int]:
    """Result files by name → mtime in ns."""
    return {p.name: p.stat().st_mtime_ns for p in sweep.results_dir.glob("*.parquet")}


@pytest.fixture
def call_log(tmp_path, monkeypatch) -> Path:
    log = tmp_path / "calls.log"
    monkeypatch.setenv(CALL_LOG, str(log))
    return log


def test_table_holds_one_row_per_state_with_its_parameters(tmp_path, call_log):
    study = small_study()
    result = Sweep(study, tmp_path / "out", collision).run(workers=0, progress=False)
    t = result.table
    assert (result.computed, result.reused) == (6, 0)
    assert t.height == 6 * 2
    assert t.columns[:9] == ["study", "sample", "friction", "rubber_fraction",
                             "rubber_stiffness", "seed", "rubber_shear_modulus", "particles",
                             "law"]
    assert t.select("friction", "seed").unique(maintain_order=True).rows() == [
        (0.0, 1), (0.0, 2), (0.5, 1), (0.5, 2), (1.0, 1), (1.0, 2)]
    # friction changes the result through the tangential force, the seed through the angle
    by_mu = t.filter(pl.col("seed") == 1).group_by("friction").agg(
        pl.col("tangential_ratio").first())
    assert by_mu["tangential_ratio"].n_unique() == 3
    # Frictionless: only the rotation of the normal during the contact, by about
    # v_t t_c / 2r ≈ 0.3 m/s · 0.64 µs / 2 mm ≈ 1e-4 rad, mixes normal into tangential velocity.
    ratio = dict(by_mu.iter_rows())
    assert ratio[0.0] == pytest.approx(1.0, abs=1e-3)
    assert ratio[1.0] < ratio[0.0] - 0.1
    assert pl.read_parquet(result.table_path).equals(t)
    csv = pl.read_csv(result.csv_path)
    assert csv.height == t.height and csv.columns == t.columns
    assert len(calls(call_log)) == 6


def test_rerun_recomputes_nothing(tmp_path, call_log):
    sweep = Sweep(small_study(), tmp_path / "out", collision)
    first = sweep.run(workers=0, progress=False)
    files = stored(sweep)
    again = Sweep(small_study(), tmp_path / "out", collision).run(workers=0, progress=False)
    assert (again.computed, again.reused) == (0, 6)
    assert len(calls(call_log)) == 6
    assert stored(sweep) == files
    assert again.table.equals(first.table)


def test_new_axis_values_compute_only_the_new_samples(tmp_path, call_log):
    out = tmp_path / "out"
    Sweep(small_study(), out, collision).run(workers=0, progress=False)
    wider = small_study(friction=[0.0, 0.25, 0.5, 1.0])
    result = Sweep(wider, out, collision).run(workers=0, progress=False)
    assert (result.computed, result.reused) == (2, 6)
    assert result.table.height == 8 * 2
    assert result.table["friction"].unique().sort().to_list() == [0.0, 0.25, 0.5, 1.0]


def test_samples_that_differ_only_in_labels_are_computed_once(tmp_path, call_log):
    """At rubber fraction 0 the rubber's stiffness changes nothing: one computation, rows for
    both stiffness labels."""
    study = Study(name="mix", materials={"glass": "linear_glass",
                                         "soft": {"preset": "linear_glass", "stiffness": 1e6},
                                         "stiff": {"preset": "linear_glass", "stiffness": 1e7}},
                  composition={"fractions": {"glass": 1.0}, "rubber": "soft"},
                  sweep={"rubber_fraction": [0.0, 0.5], "rubber_stiffness": ["soft", "stiff"],
                         "volume_fraction": [0.6]})
    result = Sweep(study, tmp_path / "out", collision).run(workers=0, progress=False)
    assert (result.computed, len(calls(call_log))) == (3, 3)
    t = result.table
    assert t.select("rubber_fraction", "rubber_stiffness").rows() == [
        (0.0, "soft"), (0.0, "stiff"), (0.5, "soft"), (0.5, "stiff")]
    e = t["normal_restitution"].to_list()
    assert e[0] == e[1] and len({e[0], e[2], e[3]}) == 3


def test_table_does_not_depend_on_worker_count(tmp_path):
    serial = Sweep(small_study(), tmp_path / "serial", collision).run(workers=0, progress=False)
    pool = Sweep(small_study(), tmp_path / "pool", collision).run(workers=2, progress=False)
    assert pool.table.equals(serial.table)


def test_failed_sample_is_reported_and_the_others_are_kept(tmp_path, call_log):
    out = tmp_path / "out"
    with pytest.raises(SweepError, match="2 sample\\(s\\) failed") as info:
        Sweep(small_study(), out, failing_at_friction_half).run(workers=0, progress=False)
    result = info.value.result
    assert result.computed == 4 and len(result.failed) == 2
    assert all("RuntimeError: this sample cannot be computed" in m
               for m in result.failed.values())
    assert result.table["friction"].unique().sort().to_list() == [0.0, 1.0]
    assert pl.read_parquet(out / "table.parquet").equals(result.table)
    log_before = len(calls(call_log))
    with pytest.raises(SweepError):
        Sweep(small_study(), out, failing_at_friction_half).run(workers=0, progress=False)
    assert len(calls(call_log)) == log_before + 2  # only the failed ones are retried


def test_sample_function_must_return_a_frame(tmp_path):
    with pytest.raises(SweepError, match="returned dict, expected a polars DataFrame"):
        Sweep(small_study(), tmp_path / "out", not_a_frame).run(workers=0, progress=False)


def test_one_sweep_at_a_time_per_folder(tmp_path):
    import fcntl

    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        with pytest.raises(ValueError, match="out: .* is in use by another sweep"):
            Sweep(small_study(), out, collision).run(workers=0, progress=False)


def test_a_damaged_result_is_named_with_what_to_do(tmp_path):
    sweep = Sweep(small_study(), tmp_path / "out", collision)
    sweep.run(workers=0, progress=False)
    damaged = sweep.result_path(sweep.samples[0])
    damaged.write_bytes(damaged.read_bytes()[:40])
    with pytest.raises(ValueError, match="cannot be read") as info:
        sweep.table()
    assert str(damaged) in str(info.value) and "delete it" in str(info.value)


def test_bad_run_options_name_the_option(tmp_path):
    sweep = Sweep(small_study(), tmp_path / "out", collision)
    with pytest.raises(ValueError, match="workers: = -1 must be an integer >= 0"):
        sweep.run(workers=-1)
    with pytest.raises(ValueError, match="sample_function: cannot be sent"):
        Sweep(small_study(), tmp_path / "out", lambda s: collision(s)).run(workers=2)


def test_a_scheduler_option_that_cannot_work_leaves_no_files(tmp_path, monkeypatch):
    """Checked before the sweep makes its folder, lock or study.json."""
    out = tmp_path / "out"
    sweep = Sweep(small_study(), out, collision)
    with pytest.raises(ValueError, match="scheduler: = 8786 must be an address string"):
        sweep.run(scheduler=8786)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if dask were absent
    with pytest.raises(ValueError, match=r"scheduler: running on Dask needs `pip install"):
        sweep.run(scheduler="tcp://127.0.0.1:8786")
    assert not out.exists()


_KILLED_RUN = """
import sys
sys.path[:0] = {paths!r}
from {module} import collision, small_study
from graindem.studies import Sweep
Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), {out!r}, collision).run(
    workers=2, progress=False)
"""


def _kill_once_stored(out: Path, env: dict, at_least: int) -> int:
    """Runs ``_KILLED_RUN`` into ``out`` in a process group of its own, SIGKILLs the group once
    ``at_least`` results are stored, and returns the group leader's exit status."""
    script = _KILLED_RUN.format(paths=[str(Path(__file__).parent), *sys.path],
                                module=collision.__module__, out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    sweep = Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), out, collision)
    deadline = time.monotonic() + 120
    try:
        while len(stored(sweep)) < at_least:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no sample finished in time"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    return proc.returncode


def test_killed_sweep_resumes_without_recomputing_or_losing_samples(tmp_path, monkeypatch):
    """SIGKILL the whole process group (the sweep and its workers) after a few samples are
    stored; the rerun computes exactly the others, and its table equals an uninterrupted run's."""
    total = 5 * 2
    out = tmp_path / "killed"
    killed_log = tmp_path / "killed.log"
    env = dict(os.environ, **{CALL_LOG: str(killed_log), DELAY: "0.4"})
    assert _kill_once_stored(out, env, at_least=3) == -signal.SIGKILL
    sweep = Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), out, collision)
    survivors = stored(sweep)
    assert 3 <= len(survivors) < total

    resumed_log = tmp_path / "resumed.log"
    monkeypatch.setenv(CALL_LOG, str(resumed_log))
    resumed = sweep.run(workers=2, progress=False)
    recomputed = calls(resumed_log)
    assert (resumed.computed, resumed.reused) == (total - len(survivors), len(survivors))
    assert len(recomputed) == total - len(survivors)
    assert not {f"{k}.parquet" for k in recomputed} & set(survivors)
    after = stored(sweep)
    assert {k: after[k] for k in survivors} == survivors  # untouched
    assert len(after) == total
    assert not list(sweep.results_dir.glob(".*"))  # no temporaries left

    monkeypatch.delenv(CALL_LOG)
    reference = Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), tmp_path / "ref",
                      collision).run(workers=0, progress=False)
    assert resumed.table.equals(reference.table)


def test_a_study_its_workers_cannot_hold_is_refused_before_any_work(tmp_path, monkeypatch):
    """Samples of the built-in function are checked against the memory (the estimate of
    graindem.limits, for as many samples as run at once) before the folder is made; a sample
    function of one's own builds what it likes and is not checked."""
    from graindem import limits

    n = 10**6
    monkeypatch.setattr(limits, "available_memory", lambda: limits.estimate_memory(n, True))
    big = Study(name="big", materials={"glass": "linear_glass"}, packing={"particles": n},
                sweep={"friction": [0.0, 0.5], "volume_fraction": [0.7]})
    out = tmp_path / "out"
    t = time.perf_counter()
    with pytest.raises(ValueError, match=r"^packing.particles: 2 scenes at once of 1,000,000 "
                                         r"frictional spheres need .* fit in each$"):
        Sweep(big, out).run(workers=2, progress=False)
    assert time.perf_counter() - t < 1.0
    assert not out.exists()
    own = Sweep(big, out, collision).run(workers=0, progress=False)
    assert own.computed == 2


def test_a_changed_study_killed_midway_leaves_the_table_with_its_own_study(tmp_path):
    """study.json describes the study of table.parquet: a rerun with more axis values, killed
    (SIGKILL, no chance to tabulate) after storing new samples, leaves both as they were."""
    out = tmp_path / "out"
    first = small_study(friction=[0.0, 0.25])
    before = Sweep(first, out, collision).run(workers=0, progress=False)
    # the first study's 4 samples, then at least one of the bigger one's
    assert _kill_once_stored(out, dict(os.environ, **{DELAY: "0.4"}), at_least=5) == \
        -signal.SIGKILL
    bigger = Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), out, collision)
    assert Study.from_dict(json.loads((out / "study.json").read_text())) == first
    assert pl.read_parquet(out / "table.parquet").equals(before.table)
    bigger.run(workers=0, progress=False)
    assert Study.from_dict(json.loads((out / "study.json").read_text())) == bigger.study


def _every_file_loads_or_is_refused(folder: Path, results: Path) -> int:
    """Reads every file the killed sweep left, temporaries included: a file under its final
    name must load; a temporary may be torn, and then reading it must raise. Returns the number
    of finished samples (final files in ``results``)."""
    final = 0
    for path in folder.rglob("*"):
        if not path.is_file() or path.suffix == ".lock":
            continue
        if path.name.startswith("."):
            try:
                pl.read_parquet(path)
            except Exception:  # a torn temporary is refused by the reader: that is the contract
                pass
            continue
        if path.suffix == ".parquet":
            assert pl.read_parquet(path).height > 0, path
            final += path.parent == results
    return final


def test_sweep_killed_at_random_moments_keeps_every_file_sound(tmp_path, monkeypatch):
    """SIGKILL the sweep (with its workers) three times at random moments (seeded), whether or
    not a sample has finished: after each kill every file left behind either loads or is refused
    by the reader, no finished result is lost between kills, and a final rerun completes the
    sweep with the table of an uninterrupted run."""
    total = 5 * 2
    out = tmp_path / "killed"
    here = str(Path(__file__).parent)
    script = _KILLED_RUN.format(paths=[here, *sys.path], module=collision.__module__,
                                out=str(out))
    env = dict(os.environ, **{DELAY: "0.3"})
    env.pop(CALL_LOG, None)
    rng = np.random.default_rng(2026)
    results = Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), out, collision).results_dir
    kept = 0
    for _ in range(3):
        proc = subprocess.Popen([sys.executable, "-c", script], env=env, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(float(rng.uniform(1.0, 4.0)))
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        finished = _every_file_loads_or_is_refused(out, results)
        assert finished >= kept  # nothing finished before is lost
        kept = finished
    lock = list(out.rglob("*.lock"))
    for stale in lock:  # a killed run cannot release its lock; the next run takes it over
        stale.unlink()
    monkeypatch.delenv(CALL_LOG, raising=False)
    sweep = Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), out, collision)
    resumed = sweep.run(workers=2, progress=False)
    assert resumed.reused == kept and resumed.computed == total - kept
    reference = Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), tmp_path / "ref",
                      collision).run(workers=0, progress=False)
    assert resumed.table.equals(reference.table)


_SMALL_TOML = """
name = "collisions"
[materials]
glass = "linear_glass"
[sweep]
friction = [0.0, 0.25, 0.5, 0.75, 1.0]
volume_fraction = [0.6, 0.7]
seeds = [1, 2]
"""


def _group_gone(pgid: int, within: float) -> bool:
    """Whether every process of group ``pgid`` has ended within ``within`` seconds."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def _start_and_wait_for_results(cmd: list[str], env: dict, sweep: Sweep, count: int
                                ) -> subprocess.Popen:
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while len(stored(sweep)) < count:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "no sample finished in time"
        time.sleep(0.02)
    return proc


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_interrupted_study_stores_what_arrived_and_stops_its_workers(tmp_path, how):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) or SIGTERM to the
    ``graindem study`` process alone (a batch system's time limit), while two workers compute
    samples of 3 s: the command ends within 1.5 s (0.2 s measured) with status 130 and a
    one-line message,
    the stored samples are in ``table.parquet``, no worker is left running, and no sample
    that finished is lost (a rerun reuses them)."""
    (tmp_path / "small.toml").write_text(_SMALL_TOML)
    out = tmp_path / "out"
    sweep = Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), out, collision)
    env = dict(os.environ, **{DELAY: "3"})
    env.pop(CALL_LOG, None)
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).parent), *sys.path])
    cmd = [sys.executable, "-m", "graindem.cli", "study", str(tmp_path / "small.toml"),
           "--out", str(out), "--sample", f"{collision.__module__}:collision", "--workers",
           "2", "--no-progress"]
    proc = _start_and_wait_for_results(cmd, env, sweep, 2)
    sent = time.monotonic()
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.kill(proc.pid, signal.SIGTERM)
    rc = proc.wait(timeout=30)
    took = time.monotonic() - sent
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert rc == 130, err
    assert took < 1.5, took
    assert "interrupted:" in err and "Traceback" not in err, err
    assert _group_gone(proc.pid, 5.0), "a worker outlived the interrupted study"
    kept = stored(sweep)
    assert 2 <= len(kept) < 10
    assert pl.read_parquet(out / "table.parquet").height == 2 * len(kept)
    resumed = sweep.run(workers=0, progress=False)
    assert resumed.reused == len(kept) and resumed.computed == 10 - len(kept)


def test_workers_end_when_the_study_is_killed(tmp_path):
    """SIGKILL to the sweep's process alone, which can do nothing about it: its workers notice
    that their parent is gone and end within their poll interval, instead of computing
    samples whose results have nowhere to go."""
    out = tmp_path / "killed"
    sweep = Sweep(small_study(friction=[0.0, 0.25, 0.5, 0.75, 1.0]), out, collision)
    env = dict(os.environ, **{DELAY: "1.5"})
    env.pop(CALL_LOG, None)
    script = _KILLED_RUN.format(paths=[str(Path(__file__).parent), *sys.path],
                                module=collision.__module__, out=str(out))
    proc = _start_and_wait_for_results([sys.executable, "-c", script], env, sweep, 1)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    assert _group_gone(proc.pid, 5.0), "a worker outlived the killed study"


# ---- the package's own sample function: prepare (§5.3.1) and probe (§5.3.2) ----------------

TINY = """
name = "tiny"
[materials]
glass = "linear_glass"
[packing]
particles = 40
[[prepare.phases]]
name = "compress"
steps = 300
volume_fraction = 0.5
[[prepare.phases]]
name = "compress"
steps = 600
volume_fraction = 0.75
[[prepare.phases]]
name = "decompress"
steps = 300
volume_fraction = 0.7
[probe.relaxation]
max_steps = 3000
check_every = 250
[sweep]
friction = [0.0, 0.5]
volume_fraction = [0.72, 0.71]
"""


def _interrupted_at_probe(tmp_path, monkeypatch, k: int) -> tuple[Sweep, pl.DataFrame]:
    """The TINY sweep (two samples of two states) run in this process and interrupted, as by
    Ctrl-C, when the built-in function starts its ``k``-th probe; returns the sweep and the
    table of an uninterrupted run. ``probe_state`` is the real one again afterwards."""
    from graindem.studies import SweepInterrupted, elastic

    study = Study.from_toml(TINY)
    reference = Sweep(study, tmp_path / "reference").run(workers=0, progress=False).table
    probe = elastic.probe_state
    probes: list[int] = []

    def probe_until_interrupted(settings, state):
        probes.append(1)
        if len(probes) == k:
            raise KeyboardInterrupt
        return probe(settings, state)

    monkeypatch.setattr(elastic, "probe_state", probe_until_interrupted)
    sweep = Sweep(study, tmp_path / "out")
    with pytest.raises(SweepInterrupted):
        sweep.run(workers=0, progress=False)
    monkeypatch.setattr(elastic, "probe_state", probe)
    return sweep, reference


def test_an_interrupted_sample_resumes_from_its_finished_states(tmp_path, monkeypatch):
    """Ctrl-C while the first sample probes its second state: the rerun neither prepares that
    sample again nor probes its first state again, and the table is an uninterrupted run's,
    bit for bit (the kept states are exact checkpoints)."""
    from graindem.studies import elastic

    sweep, reference = _interrupted_at_probe(tmp_path, monkeypatch, 2)
    work = sweep.work_path(sweep.samples[0])
    assert sorted(p.name for p in work.iterdir()) == ["row0.parquet", "seconds.json",
                                                      "state0.npz", "state1.npz",
                                                      "states.json"]

    def counted(calls, fn):
        return lambda *a, **k: (calls.append(1), fn(*a, **k))[1]

    probes: list[int] = []
    preparations: list[int] = []
    monkeypatch.setattr(elastic, "probe_state", counted(probes, elastic.probe_state))
    monkeypatch.setattr(elastic, "run_preparation",
                        counted(preparations, elastic.run_preparation))
    resumed = sweep.run(workers=0, progress=False)
    assert (len(preparations), len(probes)) == (1, 3)  # the second sample's, and the 3 left
    assert resumed.table.equals(reference)
    assert not (sweep.out / "partial").exists()  # each stored sample's work is gone


def test_damaged_kept_work_is_computed_again_not_a_failure(tmp_path, monkeypatch):
    """A kept state or row damaged after it was written (a disk error, a hand edit) costs its
    recomputation, never the sample: the table is still the uninterrupted one."""
    sweep, reference = _interrupted_at_probe(tmp_path, monkeypatch, 3)
    work = sweep.work_path(sweep.samples[1])
    (work / "row0.parquet").write_bytes(b"not parquet")
    (work / "state1.npz").write_bytes(b"not a checkpoint")
    assert sweep.run(workers=0, progress=False).table.equals(reference)


def _one_kept_row(sample: Sample) -> pl.DataFrame:
    """A sample function of one's own that keeps its single row as the built-in one does."""
    from graindem.studies import progress

    return pl.DataFrame([progress.row(0, lambda: {"state": 1.0})])


def test_a_sample_keeps_nothing_where_its_work_folder_has_no_home(tmp_path):
    """As on a Dask worker that does not share the sweep's file system: the folder that would
    hold the work folder does not exist there, so nothing is written, and the sample runs."""
    from graindem.studies.sweep import compute

    work = tmp_path / "not here" / "partial" / "key"
    frame, error = compute(_one_kept_row, Sweep(small_study(), tmp_path / "out").samples[0], work)
    assert error is None and frame["state"].to_list() == [1.0]
    assert not (tmp_path / "not here").exists()


def test_work_that_cannot_be_kept_warns_and_the_sample_goes_on(tmp_path):
    """A work folder that cannot be made (here a file stands where it would go; a read-only
    mount does the same) costs the keeping, never the sample."""
    from graindem.studies.sweep import compute

    work = tmp_path / "partial" / "key"
    work.parent.mkdir(parents=True)
    work.write_text("a file, not a folder")
    sample = Sweep(small_study(), tmp_path / "out").samples[0]
    with pytest.warns(RuntimeWarning, match="cannot be kept there"):
        frame, error = compute(_one_kept_row, sample, work)
    assert error is None and frame["state"].to_list() == [1.0]


def test_progress_counts_each_preparation_and_probed_state_kept_or_stored(tmp_path,
                                                                            monkeypatch):
    """TINY has two samples of two states: 2 × (1 + 2) stages. Interrupted at its third probe
    (the second sample's first), the first sample is stored and the second has its preparation
    kept; a temporary file of a write in progress counts for nothing."""
    sweep, _ = _interrupted_at_probe(tmp_path, monkeypatch, 3)
    assert sweep.progress() == SweepProgress(stages_done=4, stages=6, samples_stored=1,
                                             samples=2)
    work = sweep.work_path(sweep.samples[1])
    (work / ".row0.parquet.123.0a1b2c3d.tmp").write_bytes(b"")
    assert sweep.progress().stages_done == 4
    sweep.run(workers=0, progress=False)
    assert sweep.progress() == SweepProgress(6, 6, 2, 2)


def _slowed(monkeypatch, preparation: float, probe: float) -> None:
    """The built-in function's preparation and probe each made longer by a sleep."""
    from graindem.studies import elastic

    def slower(fn, seconds):
        return lambda *a, **k: (time.sleep(seconds), fn(*a, **k))[1]

    monkeypatch.setattr(elastic, "run_preparation", slower(elastic.run_preparation, preparation))
    monkeypatch.setattr(elastic, "probe_state", slower(elastic.probe_state, probe))


def test_stage_times_are_kept_with_each_result_and_project_the_stages_left(tmp_path,
                                                                           monkeypatch):
    """Interrupted at its third probe, TINY has one sample stored (its three stage times kept
    beside its result) and one with its preparation kept: the two probed states left are
    projected at the mean of the two timed. Each time covers its stage, sleep included; a
    finished sweep keeps all six and has nothing left."""
    _slowed(monkeypatch, preparation=0.3, probe=0.2)
    sweep, _ = _interrupted_at_probe(tmp_path, monkeypatch, 3)
    first, second = sweep.samples
    assert sorted(json.loads(sweep.seconds_path(first).read_text())) == [
        "preparation", "state0", "state1"]
    assert sorted(json.loads((sweep.work_path(second) / "seconds.json").read_text())) == [
        "preparation"]
    timing = sweep.timing()
    assert (len(timing.preparations), len(timing.states)) == (2, 2)
    assert (timing.preparations_left, timing.states_left) == (0, 2)
    assert min(timing.preparations) >= 0.3 and min(timing.states) >= 0.2
    assert timing.remaining() == 2 * sum(timing.states) / 2
    sweep.run(workers=0, progress=False)
    timing = sweep.timing()
    assert (len(timing.preparations), len(timing.states)) == (2, 4)
    assert (timing.preparations_left, timing.states_left, timing.remaining()) == (0, 0, 0.0)
    assert not (sweep.out / "partial").exists()


def test_damaged_stage_times_count_nothing_and_fail_nothing(tmp_path):
    """The times only inform a projection: a file that is not JSON, or entries that are not
    finite times ≥ 0, are left out, and the status still answers."""
    from graindem.studies.progress import stage_seconds

    path = tmp_path / "seconds.json"
    path.write_text('{"preparation": 2.5, "state0": -1, "state1": "x", "state2": NaN, '
                    '"state3": true, "state4": 3, "state5": Infinity}')
    assert stage_seconds(path) == {"preparation": 2.5, "state4": 3.0}
    path.write_text("[1, 2]")
    assert stage_seconds(path) == {}
    path.write_text("not json")
    assert stage_seconds(path) == {}
    assert stage_seconds(tmp_path / "missing.json") == {}
    sweep = Sweep(small_study(), tmp_path / "out")  # 6 samples of 2 states
    work = sweep.work_path(sweep.samples[0])
    work.mkdir(parents=True)
    (work / "seconds.json").write_text("not json")
    assert sweep.timing() == SweepTiming((), (), 6, 12)


def test_the_projection_takes_each_kind_of_stage_at_its_own_mean():
    assert SweepTiming((10.0, 20.0), (1.0, 2.0, 3.0), 1, 4).remaining() == 15 + 4 * 2
    assert SweepTiming((10.0,), (), 0, 0).remaining() == 0.0
    assert SweepTiming((10.0,), (), 0, 3).remaining() is None  # no probed state timed yet
    assert SweepTiming((), (2.0,), 1, 3).remaining() is None


def test_progress_bar_moves_within_a_sample_and_ends_full(tmp_path, monkeypatch, capsys):
    """The bar reads the work folder while the sample runs in this process: it shows the
    first preparation done (1/6) before any sample is stored, and ends at 6/6."""
    from graindem.studies import elastic
    from graindem.studies import sweep as sweep_module

    monkeypatch.setattr(sweep_module, "_REFRESH", 0.01)
    probe = elastic.probe_state

    def slow_probe(settings, state):
        time.sleep(0.3)  # longer than tqdm's shortest interval between two drawings (0.1 s)
        return probe(settings, state)

    monkeypatch.setattr(elastic, "probe_state", slow_probe)
    Sweep(Study.from_toml(TINY), tmp_path / "out").run(workers=0, progress=True)
    bars = capsys.readouterr().err
    assert "1/6 [" in bars and "0/2 samples" in bars
    assert "6/6 [" in bars.split("\r")[-1] and "2/2 samples" in bars.split("\r")[-1]


def test_builtin_sweep_probes_each_state_and_ignores_worker_count(tmp_path):
    study = Study.from_toml(TINY)
    serial = Sweep(study, tmp_path / "serial").run(workers=0, progress=False)
    t = serial.table
    assert t.height == 2 * 2
    assert t["target_volume_fraction"].to_list() == [0.72, 0.71, 0.72, 0.71]
    # the box lands on the target up to the rounding of (I + L Δt)^n over a few hundred steps
    assert (t["volume_fraction"] - t["target_volume_fraction"]).abs().max() < 1e-12
    assert t["method"].unique().to_list() == ["dynamic"]
    for col in ("bulk_modulus", "shear_modulus", "bulk_modulus_star", "shear_modulus_star"):
        assert t[col].is_finite().all() and (t[col] > 0).all(), col
    pool = Sweep(study, tmp_path / "pool").run(workers=2, progress=False)
    assert pool.table.equals(t)  # deterministic engine: the same bits in any worker


def test_states_by_pressure_are_static_states_at_the_target(tmp_path):
    study = Study.from_toml(TINY.replace("friction = [0.0, 0.5]", "friction = [0.5]")
                            .replace("volume_fraction = [0.72, 0.71]",
                                     "pressure = [3e9, 1e15]")
                            .replace("max_steps = 3000", "max_steps = 20000"))
    t = Sweep(study, tmp_path / "p").run(workers=0, progress=False).table
    ok, beyond = t.row(0, named=True), t.row(1, named=True)
    assert ok["target_pressure"] == 3e9 and ok["target_converged"]
    # the search leaves a static state within its 1 % of the target; the dynamic probe's own
    # relaxation at fixed box moves P by far less than that
    assert ok["target_reached_pressure"] == pytest.approx(3e9, rel=1e-2)
    assert ok["pressure"] == pytest.approx(ok["target_reached_pressure"], rel=1e-3)
    assert 0.7 < ok["volume_fraction"] < 0.75
    assert ok["bulk_modulus"] > 0
    # no compression beyond the preparation's ν_max: reported, not returned as met
    assert beyond["target_pressure"] == 1e15 and not beyond["target_converged"]
    assert "max_volume_fraction = 0.75" in beyond["target_reason"]
    assert beyond["target_reached_pressure"] < 1e15


def test_count_fractions_round_to_whole_particles():
    assert whole_counts((0.5, 0.5), 5) == [3, 2]
    assert whole_counts((0.25, 0.75), 4738) == [1185, 3553]
    assert sum(whole_counts((0.1, 0.3, 0.6), 101)) == 101
