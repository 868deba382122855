"""Atomic writes: a writer killed at any instant leaves the previous file or the new one.

The kill test runs a child process that saves checkpoints in a loop and SIGKILLs it at random
instants. Each checkpoint i carries velocities v_i = (1 + i)·v_0 and metadata {"i": i}, so a
file that loads must hold exactly the velocities its own metadata announces: a torn file (old
bytes mixed with new) cannot pass for a good one.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from graindem import THESIS
from graindem import units as U
from graindem.io import (
    CheckpointError,
    atomic_write,
    read_checkpoint,
    remove_stale_temporaries,
    save_checkpoint,
    stale_temporaries,
    write_atomic,
    write_text_atomic,
)
from graindem.io.checkpoint import FORMAT

SIDE = 20  # 8000 particles: a checkpoint of ≈ 1.5 MB, long enough to be killed mid-write


def base_velocity() -> np.ndarray:
    return np.random.default_rng(11).normal(0.0, 1.0, (SIDE**3, 3))


CHILD = textwrap.dedent(f"""
    import io, sys, time
    import numpy as np
    from graindem import LINEAR_GLASS, Simulation
    from graindem.io.checkpoint import save_checkpoint

    path, first, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    g = np.stack(np.meshgrid(*[np.arange({SIDE})] * 3, indexing="ij"), -1).reshape(-1, 3)
    v0 = np.random.default_rng(11).normal(0.0, 1.0, g.shape)
    sim = Simulation(radius=np.full(len(g), 1e-3), position=g * 2.5e-3, materials=[LINEAR_GLASS],
                     dt=1e-8)
    i = first
    while True:
        sim.velocity = (1 + i) * v0
        if mode == "atomic":
            save_checkpoint(sim, path, metadata={{"i": i}})
            print(i, flush=True)
        elif mode == "stall" and i > first:
            # Write half of the archive into the temporary, then wait to be killed.
            savez = np.savez
            def half(f, **arrays):
                buffer = io.BytesIO()
                savez(buffer, **arrays)
                f.write(buffer.getvalue()[: len(buffer.getvalue()) // 2])
                f.flush()
                print("stalled", flush=True)
                time.sleep(120)
            np.savez = half
            save_checkpoint(sim, path, metadata={{"i": i}})
        elif mode == "stall":
            save_checkpoint(sim, path, metadata={{"i": i}})
        else:  # in place: the same bytes written over the file, for contrast
            tmp = path + ".staging.npz"
            save_checkpoint(sim, tmp, metadata={{"i": i}})
            data = open(tmp, "rb").read()
            with open(path, "wb") as f:
                for k in range(0, len(data), 65536):
                    f.write(data[k:k + 65536])
                    f.flush()
        i += 1
""")


def run_child(path: Path, first: int, mode: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", CHILD, str(path), str(first), mode],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(path: Path, child: subprocess.Popen, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        if child.poll() is not None:
            raise AssertionError(f"writer died: {child.stderr.read()}")
        if time.monotonic() > end:
            raise AssertionError("writer produced no file")
        time.sleep(0.01)


def index_of(path: Path, v0_si: np.ndarray) -> int:
    """Reads a checkpoint and returns its index i, after checking that it holds the velocities
    (1 + i)·v0 that index announces (CheckpointError if the file is damaged)."""
    ck = read_checkpoint(path)
    i = ck.metadata["i"]
    expected = THESIS.to_engine((1 + i) * v0_si, U.VELOCITY)
    assert np.array_equal(ck.state()["velocity"], expected), path
    return i


def test_killed_writers_never_leave_a_torn_checkpoint(tmp_path):
    rng = np.random.default_rng(5)
    path = tmp_path / "run.npz"
    v0 = base_velocity()
    last = -1
    first = 0
    kills = 0
    for _ in range(6):
        child = run_child(path, first, "atomic")
        assert int(child.stdout.readline()) == first  # running, one checkpoint written
        before = index_of(path, v0)
        time.sleep(float(rng.uniform(0.0, 0.4)))
        child.send_signal(signal.SIGKILL)
        child.wait()
        assert child.returncode == -signal.SIGKILL
        kills += 1
        # The target is a complete checkpoint, never older than the one seen before the kill.
        i = index_of(path, v0)
        assert i >= before >= first > last
        last = i
        for stray in stale_temporaries(path):
            try:
                index_of(stray, v0)
            except CheckpointError:
                pass  # an unfinished temporary: reported, and it never replaced the target
        remove_stale_temporaries(tmp_path)
        first = i + 1
    assert kills == 6


def test_a_writer_killed_in_the_middle_of_a_write_leaves_the_previous_file(tmp_path):
    """Deterministic instant: the writer has put half of checkpoint 1 into its temporary."""
    path = tmp_path / "run.npz"
    v0 = base_velocity()
    child = run_child(path, 0, "stall")
    assert child.stdout.readline().strip() == "stalled"
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert index_of(path, v0) == 0
    (stray,) = stale_temporaries(path)
    with pytest.raises(CheckpointError) as info:
        read_checkpoint(stray)
    assert info.value.kind == "truncated"


def test_killed_in_place_writers_leave_files_that_load_or_are_refused(tmp_path):
    """The contrast: writing over the file in place (no rename) leaves a cut file when killed
    mid-write. Whatever is left either loads with the content its metadata announces or is
    refused; it never loads wrong (index_of checks it)."""
    rng = np.random.default_rng(6)
    path = tmp_path / "run.npz"
    v0 = base_velocity()
    for k in range(4):
        child = run_child(path, 100 * k, "in_place")
        wait_for(path, child)
        time.sleep(float(rng.uniform(0.0, 0.4)))
        child.send_signal(signal.SIGKILL)
        child.wait()
        try:
            assert index_of(path, v0) >= 100 * k
        except CheckpointError as err:
            assert err.kind == "truncated", err
        path.unlink()


def same(a, b) -> bool:
    return a.header == b.header and a.arrays.keys() == b.arrays.keys() and all(
        np.array_equal(a.arrays[k], b.arrays[k]) for k in a.arrays)


def test_every_torn_mixture_of_two_checkpoints_is_refused_or_one_of_them(tmp_path):
    """A file whose first bytes come from a new checkpoint and the rest from the old one (what
    an in-place overwrite leaves when cut at byte k) is refused, for every cut point tried,
    unless the bytes it mixes are ones no reader uses (the CRC copy in a local zip header, which
    the central directory repeats): then it decodes to exactly the old or the new checkpoint."""
    from graindem import LINEAR_GLASS, Simulation

    sim = Simulation(radius=[1e-3] * 8, position=np.arange(8)[:, None] * [3e-3, 0, 0],
                     materials=[LINEAR_GLASS], dt=1e-8)
    save_checkpoint(sim, tmp_path / "old.npz", metadata={"i": 0})
    sim.velocity = np.ones((8, 3))
    save_checkpoint(sim, tmp_path / "new.npz", metadata={"i": 1})
    old_ck, new_ck = read_checkpoint(tmp_path / "old.npz"), read_checkpoint(tmp_path / "new.npz")
    old = (tmp_path / "old.npz").read_bytes()
    new = (tmp_path / "new.npz").read_bytes()
    assert len(old) == len(new) and old != new
    differ = [k for k in range(len(old)) if old[k] != new[k]]
    refused = 0
    for cut in range(differ[0] + 1, differ[-1] + 1, 11):
        torn = tmp_path / "torn.npz"
        torn.write_bytes(new[:cut] + old[cut:])
        try:
            got = read_checkpoint(torn)
        except CheckpointError:
            refused += 1
            continue
        assert same(got, old_ck) or same(got, new_ck), cut
    # Most of the span between the first and last differing byte mixes real content.
    assert refused > 0.8 * len(range(differ[0] + 1, differ[-1] + 1, 11))


# ---- the primitives ---------------------------------------------------------------------------


def test_atomic_write_replaces_and_a_failure_keeps_the_old_file(tmp_path):
    target = tmp_path / "a.txt"
    write_text_atomic(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_write(target, "w") as f:
            f.write("half of the new")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert stale_temporaries(target) == []
    with atomic_write(target, "wb") as f:
        f.write(b"new")
    assert target.read_bytes() == b"new"
    write_atomic(target, lambda tmp: tmp.write_text("by path"))
    assert target.read_text() == "by path"


@pytest.mark.parametrize("writer", ["text", "by path"])
def test_an_error_names_the_target_not_its_temporary(tmp_path, monkeypatch, writer):
    """The caller asked for ``target``; the temporary next to it is gone when the message is
    read. A folder in the target's place fails the rename; so does a relative path."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "table.csv").mkdir()
    for target in (tmp_path / "table.csv", Path("table.csv")):
        with pytest.raises(IsADirectoryError) as e:
            if writer == "text":
                write_text_atomic(target, "x")
            else:
                write_atomic(target, lambda tmp: tmp.write_text("x"))
        assert e.value.filename == str(target) and e.value.filename2 is None
        assert ".tmp" not in str(e.value)
        assert stale_temporaries(target) == []


def test_an_error_about_another_file_passes_through(tmp_path):
    other = tmp_path / "missing" / "input.csv"
    with pytest.raises(FileNotFoundError) as e:
        write_atomic(tmp_path / "out.csv", lambda tmp: tmp.write_text(other.read_text()))
    assert e.value.filename == str(other)


def test_new_files_get_the_usual_permissions(tmp_path):
    mask = os.umask(0o027)
    try:
        write_text_atomic(tmp_path / "p.txt", "x")
    finally:
        os.umask(mask)
    assert (tmp_path / "p.txt").stat().st_mode & 0o777 == 0o640


def test_the_mode_is_checked(tmp_path):
    with pytest.raises(ValueError, match="mode"):
        with atomic_write(tmp_path / "x", "a"):
            pass


def test_the_format_name_is_in_every_file(tmp_path):
    from graindem import LINEAR_GLASS, Simulation

    sim = Simulation(radius=[1e-3], position=[[0, 0, 0]], materials=[LINEAR_GLASS], dt=1e-8)
    ck = read_checkpoint(save_checkpoint(sim, tmp_path / "one.npz"))
    assert ck.header["format"] == FORMAT
