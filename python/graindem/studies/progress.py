"""A sample's finished steps, kept on disk while it runs, so that an interrupted sample resumes
where it stopped instead of from its start.

A sample of a large study takes hours (N = 9261 and nine probed states: about an hour on two
cores), and the sweep stores a sample only once it is whole. While a sample runs, the built-in
sample function keeps in the sample's work folder
(``<out>/partial/<function>/<key>/``):

- ``state<k>.npz``: each state to probe, an exact checkpoint (:mod:`graindem.io.checkpoint`),
  with its target and the columns it adds to the row in the metadata, and ``states.json``
  (their count) once all are written: the preparation is done;
- ``row<k>.parquet``: each probed state's row.

A rerun after Ctrl-C, a killed job or a lost worker finds them and runs only the rest; since
the checkpoints are exact and every step deterministic, the sample's table is the one an
uninterrupted run gives, bit for bit. The sweep deletes the folder once the sample is stored.
Every file is written atomically, so a file under its final name is whole; one damaged later is
computed again, and one that cannot be written warns and is not kept. A sample keeps its work
only where the folder holding the work folder (``<out>/partial/<function>/``, which the sweep
makes before it hands out samples) exists: on a Dask cluster whose workers share the sweep's
file system, as a cluster on one machine or an HPC cluster's shared disk do, the samples keep
their work there as local ones do, and a worker that does not see that folder keeps nothing
rather than write one of the same name on its own disk.

A sample function of one's own may keep its work the same way, with :func:`states` and
:func:`row`.

The same files tell the sweep's progress bar how far each running sample has got
(:func:`stages_kept`): a sample has one stage for its preparation and one for each probed state.

Each stage computed is timed, and its wall seconds kept in ``seconds.json`` beside it
(``{"preparation": 412.3, "state0": 95.1, ...}``; :func:`stage_seconds`), which the sweep keeps
with the sample's result once it is stored. A stage read back from an earlier run keeps the time
it took then; one interrupted counts nothing. From these the sweep projects the time the stages
left will take (:meth:`graindem.studies.Sweep.timing`).
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from contextvars import ContextVar
from pathlib import Path
from typing import TypeVar

import polars as pl

from graindem.io.atomic import write_atomic, write_text_atomic
from graindem.io.checkpoint import read_checkpoint, save_checkpoint
from graindem.protocols.base import restore

_FOLDER: ContextVar[Path | None] = ContextVar("graindem_sample_work_folder", default=None)

T = TypeVar("T")

State = tuple[float, dict, dict]
"""(target, the state as a snapshot or Simulation, the columns it adds to the row)."""


@contextmanager
def kept_in(folder: Path | None) -> Iterator[None]:
    """Within the block, the running sample keeps its finished steps in ``folder``: nowhere
    when it is None or when the folder that would hold it does not exist here."""
    usable = folder is not None and folder.parent.is_dir()
    token = _FOLDER.set(folder if usable else None)
    try:
        yield
    finally:
        _FOLDER.reset(token)


def states(make: Callable[[], list[State]]) -> list[State]:
    """The states to probe: read back from the work folder if the preparation finished there
    before, else ``make()``, then kept."""
    folder = _FOLDER.get()
    if folder is None:
        return make()
    kept = _kept_states(folder)
    if kept is not None:
        return kept
    made, seconds = _timed(make)
    with _best_effort(folder):
        for k, (target, state, extra) in enumerate(made):
            sim = restore(state) if isinstance(state, dict) else state
            save_checkpoint(sim, folder / f"state{k}.npz",
                            metadata={"target": target, "extra": extra})
        write_text_atomic(folder / "states.json", json.dumps({"states": len(made)}) + "\n")
    _keep_seconds(folder, PREPARATION, seconds)
    return made


def row(k: int, probe: Callable[[], dict]) -> dict:
    """The row of state ``k``: read back from the work folder if it was probed there before,
    else ``probe()``, then kept."""
    folder = _FOLDER.get()
    if folder is None:
        return probe()
    path = folder / f"row{k}.parquet"
    if path.exists():
        try:
            return pl.read_parquet(path).row(0, named=True)
        except (OSError, pl.exceptions.PolarsError):
            pass  # damaged since it was written whole: probed again
    made, seconds = _timed(probe)
    with _best_effort(folder):
        write_atomic(path, pl.DataFrame([made]).write_parquet)
    _keep_seconds(folder, f"{STATE}{k}", seconds)
    return made


@contextmanager
def _best_effort(folder: Path) -> Iterator[None]:
    """Keeping work must never make a sample fail: a write that fails (a full disk, a folder
    the worker may see but not write, as a read-only mount of the output on a cluster's
    compute nodes) warns, naming the folder, and the sample goes on keeping less."""
    try:
        yield
    except OSError as e:
        warnings.warn(f"{folder}: the sample's finished steps cannot be kept there ({e}); "
                      "it goes on without them", RuntimeWarning, stacklevel=3)


PREPARATION = "preparation"
"""The key of the preparation's seconds in ``seconds.json``."""
STATE = "state"
"""The prefix of the probed states' keys in ``seconds.json``: ``state0``, ``state1``, ..."""
SECONDS = "seconds.json"
"""The name of a work folder's stage times."""


def _timed(make: Callable[[], T]) -> tuple[T, float]:
    """``make()`` and the wall seconds it took."""
    start = time.perf_counter()
    made = make()
    return made, time.perf_counter() - start


def _keep_seconds(folder: Path, stage: str, seconds: float) -> None:
    """Adds ``stage``'s wall seconds to the folder's ``seconds.json`` (rewritten whole, atomically:
    one sample's stages run one after another), after the stage's own files: a time that cannot
    be written costs only the projection (a folder that cannot take the stage has warned)."""
    kept = {**stage_seconds(folder / SECONDS), stage: seconds}
    with suppress(OSError):
        write_text_atomic(folder / SECONDS, json.dumps(kept) + "\n")


def stage_seconds(path: Path) -> dict[str, float]:
    """The wall seconds of each timed stage in the file at ``path`` (a work folder's
    ``seconds.json``, or the copy the sweep keeps with a stored result): ``preparation`` and
    ``state<k>``. A missing or damaged file, or an entry that is not a finite time ≥ 0, counts
    nothing: the times only inform a projection, and must never make a sample or a status
    query fail."""
    try:
        kept = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(kept, dict):
        return {}
    return {k: float(v) for k, v in kept.items()
            if isinstance(k, str) and isinstance(v, int | float) and not isinstance(v, bool)
            and math.isfinite(v) and v >= 0}


def stages_kept(folder: Path) -> int:
    """How many stages of its sample ``folder`` keeps: 1 for the preparation once
    ``states.json`` is written, plus 1 for each probed state's row. A temporary file of a write
    in progress has a name of its own (``.row0.parquet.<pid>.<random>.tmp``) and counts for
    nothing; a missing folder keeps none."""
    try:
        names = os.listdir(folder)
    except OSError:
        return 0
    rows = sum(n.startswith("row") and n.endswith(".parquet") for n in names)
    return rows + ("states.json" in names)


def preparation_kept(folder: Path) -> bool:
    """Whether ``folder`` keeps its sample's finished preparation (``states.json`` is written
    last)."""
    return (folder / "states.json").is_file()


def _kept_states(folder: Path) -> list[State] | None:
    """The states a finished preparation left in ``folder``, or None: none finished, or a file
    damaged since it was written whole (then the preparation runs again; keeping work must
    never make a sample fail)."""
    try:
        count = json.loads((folder / "states.json").read_text())["states"]
        return [_read_state(folder / f"state{k}.npz") for k in range(count)]
    except (OSError, ValueError, KeyError, TypeError):  # CheckpointError is a ValueError
        return None


def _read_state(path: Path) -> State:
    checkpoint = read_checkpoint(path)
    metadata = checkpoint.metadata
    return metadata["target"], checkpoint.simulation(), metadata["extra"]
