"""A resumable sweep: every sample of a study computed once, stored at once, gathered in a table.

:func:`~graindem.studies.samples.samples` turns the study's axes into samples; a *sample
function* ``f(sample) -> polars.DataFrame`` (one row per probed state, flat columns) computes
one. The sweep runs the samples that have no result yet and writes each result as soon as it
arrives, atomically (temporary file, fsync, rename), as ``samples/<function>/<key>.parquet`` in
the output folder, where ``<key>`` hashes the sample's parameters
(:attr:`~graindem.studies.samples.Sample.key`) and ``<function>`` names the sample function. A
rerun after an interruption — Ctrl-C, a killed job, a lost worker — finds those files and
recomputes none of them; a sample whose parameters change gets a new key and is computed anew.

A result file holds what the sample function returned. The table is the finished samples' rows
with each sample's parameters as columns in front, concatenated in parameter order (friction,
rubber fraction, rubber stiffness, seed; each sample's rows in the order its function gave
them), written to ``table.parquet`` and ``table.csv``, beside the study they come from as
``study.json`` (``Study.from_dict`` reads it back). Since each sample is a
pure function of its parameters and the order is fixed, the table does not depend on the number
of workers, on the order in which samples finish, or on where they ran: local worker processes
(``concurrent.futures.ProcessPoolExecutor``, spawn context) by default, or a Dask cluster given
its scheduler address. Results travel back to this process, which alone stores them, so a
cluster's workers need no shared file system.

While it runs, a progress bar counts stages: each sample's preparation and each of its probed
states, read from the kept work of the samples in progress (:meth:`Sweep.progress`, which
another process may call as well, on a batch job's output folder say). The stages' wall times,
kept beside that work and then as ``samples/<function>/<key>.seconds.json`` beside each result,
give the time the stages left will take at the mean of those timed (:meth:`Sweep.timing`): what
a batch job's time limit needs.

Samples that differ only in their labels — a rubber's stiffness at rubber fraction 0 — have the
same key and are computed once; each still gets its rows in the table. One sweep at a time may
use an output folder (an exclusive lock on ``.lock`` guards it).

An interrupted run (Ctrl-C, or SIGTERM from a batch system's time limit) stores every result
that has arrived, stops its worker processes at once, writes the table of what is stored and
raises :class:`SweepInterrupted`. The samples the workers were computing are not lost either: a
sample keeps its finished steps in ``partial/<function>/<key>/`` until it is stored
(:mod:`graindem.studies.progress`: the built-in function keeps its prepared states and each
probed state's row; on Dask, where the workers share the output folder's file system), and the
rerun goes on from there. Workers ignore Ctrl-C, which the terminal sends to the whole process
group, and end themselves when the process that started them dies.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import multiprocessing
import os
import pickle
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import polars as pl
from tqdm.auto import tqdm

from graindem.io.atomic import remove_stale_temporaries, write_atomic, write_text_atomic
from graindem.limits import check_fits
from graindem.studies import progress
from graindem.studies.config import Study
from graindem.studies.samples import Sample, samples

SampleFunction = Callable[[Sample], pl.DataFrame]

_PARAMETER_SCHEMA: dict[str, pl.DataType] = {
    "study": pl.String(),
    "sample": pl.String(),
    "friction": pl.Float64(),
    "rubber_fraction": pl.Float64(),
    "rubber_stiffness": pl.String(),
    "seed": pl.Int64(),
    "rubber_shear_modulus": pl.Float64(),
    "particles": pl.Int64(),
    "law": pl.String(),
}
"""Columns the sweep puts in front of each sample's rows."""


class SweepError(RuntimeError):
    """Some samples failed; ``result`` holds what finished (already stored and tabulated)."""

    def __init__(self, result: SweepResult) -> None:
        self.result = result
        lines = [f"{k}: {msg}" for k, msg in sorted(result.failed.items())]
        super().__init__(f"{len(result.failed)} sample(s) failed (the others are stored; "
                         "rerun to retry them):\n  " + "\n  ".join(lines))


class SweepInterrupted(KeyboardInterrupt):
    """The run was interrupted; ``result`` holds what is stored (and tabulated): rerunning the
    same sweep computes only the rest."""

    def __init__(self, result: SweepResult, total: int) -> None:
        self.result = result
        stored = result.computed + result.reused
        super().__init__(f"interrupted: {stored} of {total} samples stored "
                         f"({result.computed} in this run); run it again to compute the rest")


@dataclass
class SweepResult:
    """What a run did: the table, how many samples it computed and reused, which failed."""

    table: pl.DataFrame
    computed: int
    reused: int
    failed: dict[str, str] = field(default_factory=dict)
    """key → "(parameters) ErrorType: message" of each failed sample."""
    table_path: Path | None = None
    csv_path: Path | None = None


@dataclass(frozen=True)
class SweepProgress:
    """What :meth:`Sweep.progress` counts."""

    stages_done: int
    stages: int
    samples_stored: int
    samples: int


@dataclass(frozen=True)
class SweepTiming:
    """What :meth:`Sweep.timing` reads: the wall seconds of every timed stage, in this run or
    earlier ones, and the stages still to run (counted as :meth:`Sweep.progress` counts them)."""

    preparations: tuple[float, ...]
    states: tuple[float, ...]
    preparations_left: int
    states_left: int

    def remaining(self) -> float | None:
        """One worker's wall seconds for the stages left, each kind (preparation, probed state)
        at the mean of its timed stages: 0 when nothing is left, None when a kind still to run
        has no timed stage yet. A projection, not a bound: a probed state next to jamming takes
        many times the mean of states far from it (``docs/results.md``), and the times are
        those of the workers and threads that made them."""
        total = 0.0
        for left, timed in ((self.preparations_left, self.preparations),
                            (self.states_left, self.states)):
            if left and not timed:
                return None
            if left:
                total += left * sum(timed) / len(timed)
        return total


def function_name(fn: Callable) -> str:
    """``module.qualname`` of a sample function: the folder its results go to."""
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', type(fn).__name__)}"


def default_sample_function() -> SampleFunction:
    """The package's own sample function: prepare (§5.3.1), then probe each state (§5.3.2)."""
    from graindem.studies.elastic import prepare_and_probe

    return prepare_and_probe


class Sweep:
    """The samples of ``study``, their results under ``out``, and the runs that fill them in.

    >>> sweep = Sweep(study, "results/friction")           # doctest: +SKIP
    >>> result = sweep.run(workers=2)                       # doctest: +SKIP
    >>> result.table.select("friction", "volume_fraction", "bulk_modulus")  # doctest: +SKIP
    """

    def __init__(self, study: Study, out: str | Path,
                 sample_function: SampleFunction | None = None) -> None:
        if not isinstance(study, Study):
            raise ValueError(f"study: = {study!r} must be a Study")
        self.study = study
        self.out = Path(out)
        self.sample_function = sample_function or default_sample_function()
        if not callable(self.sample_function):
            raise ValueError(f"sample_function: = {self.sample_function!r} is not callable")
        self.samples: list[Sample] = samples(study)
        self.results_dir = self.out / "samples" / function_name(self.sample_function)

    # -- storage

    def result_path(self, sample: Sample) -> Path:
        return self.results_dir / f"{sample.key}.parquet"

    def seconds_path(self, sample: Sample) -> Path:
        """Where a stored sample's stage times are kept
        (:func:`graindem.studies.progress.stage_seconds`)."""
        return self.results_dir / f"{sample.key}.{progress.SECONDS}"

    def work_path(self, sample: Sample) -> Path:
        """Where a sample keeps its finished steps until it is stored (an absolute path, the
        same for a worker whose working folder is another)."""
        return self._work_folder() / sample.key

    def _work_folder(self) -> Path:
        return self.out.absolute() / "partial" / function_name(self.sample_function)

    def finished(self) -> list[Sample]:
        """Samples whose result file exists (a file exists only once complete)."""
        return [s for s in self.samples if self.result_path(s).exists()]

    def pending(self) -> list[Sample]:
        """Samples still to compute, one per key: samples that differ only in labels (the
        rubber's stiffness at rubber fraction 0, say) are the same computation."""
        return [s for s in self.unique() if not self.result_path(s).exists()]

    def progress(self) -> SweepProgress:
        """How far the study has got, read from the output folder: a sample has one stage for
        its preparation and one for each probed state; a stored sample has done all of them,
        one in progress those its work folder keeps
        (:func:`graindem.studies.progress.stages_kept`: the built-in function keeps them, where
        the workers share the output folder). Samples that are the same computation count
        once. Another process may ask while a sweep runs: every file is written atomically."""
        count = SweepProgress(0, 0, 0, 0)
        for s in self.unique():
            stages, stored = 1 + len(s.states), self.result_path(s).exists()
            done = stages if stored else min(progress.stages_kept(self.work_path(s)), stages)
            count = SweepProgress(count.stages_done + done, count.stages + stages,
                                  count.samples_stored + stored, count.samples + 1)
        return count

    def timing(self) -> SweepTiming:
        """The wall seconds of the timed stages and the count of those left, read from the
        output folder as :meth:`progress` reads it (another process may ask while a sweep
        runs). A stored sample's times are those kept with its result, a sample in progress's
        those of its work folder; a sample function that keeps no work (or a Dask worker that
        does not share the output folder) times nothing."""
        preparations: list[float] = []
        states: list[float] = []
        preparations_left = states_left = 0
        for s in self.unique():
            work = self.work_path(s)
            stored = self.result_path(s).exists()
            kept = self.seconds_path(s) if stored and self.seconds_path(s).exists() \
                else work / progress.SECONDS
            for stage, seconds in progress.stage_seconds(kept).items():
                if stage == progress.PREPARATION:
                    preparations.append(seconds)
                elif stage.startswith(progress.STATE):
                    states.append(seconds)
            if not stored:
                prepared = progress.preparation_kept(work)
                rows = progress.stages_kept(work) - prepared
                preparations_left += not prepared
                states_left += len(s.states) - min(rows, len(s.states))
        return SweepTiming(tuple(preparations), tuple(states), preparations_left, states_left)

    def unique(self) -> list[Sample]:
        """The samples, one per key (the first of each)."""
        first: dict[str, Sample] = {}
        for s in self.samples:
            first.setdefault(s.key, s)
        return list(first.values())

    def table(self) -> pl.DataFrame:
        """The finished samples' rows with their parameters in front, in parameter order."""
        frames = [with_parameters(self._read(s), s) for s in self.finished()]
        if not frames:
            return pl.DataFrame(schema=_PARAMETER_SCHEMA)
        return pl.concat(frames, how="diagonal_relaxed")

    def _read(self, sample: Sample) -> pl.DataFrame:
        path = self.result_path(sample)
        try:
            return pl.read_parquet(path)
        except (OSError, pl.exceptions.PolarsError) as e:
            # Written atomically, a result is whole or absent; this one was damaged since.
            raise ValueError(f"{path}: cannot be read ({type(e).__name__}: {e}); delete it "
                             "to compute that sample again") from None

    def _store(self, sample: Sample, frame: pl.DataFrame) -> None:
        write_atomic(self.result_path(sample), frame.write_parquet)
        with contextlib.suppress(OSError):  # none kept: the times only inform a projection
            os.replace(self.work_path(sample) / progress.SECONDS, self.seconds_path(sample))
        shutil.rmtree(self.work_path(sample), ignore_errors=True)

    def _tabulate(self, computed: int, reused: int, failed: dict[str, str]) -> SweepResult:
        """The table of the stored samples, written to ``table.parquet`` and ``table.csv``,
        and the study it is the table of, to ``study.json``: written together, so that a run
        of a changed study killed before its end leaves the previous table with its own
        study, not with the new one."""
        for folder in (self._work_folder(), self._work_folder().parent):
            with contextlib.suppress(OSError):  # not empty: samples in progress keep work
                folder.rmdir()
        result = SweepResult(table=self.table(), computed=computed, reused=reused,
                             failed=failed)
        result.table_path = write_atomic(self.out / "table.parquet", result.table.write_parquet)
        result.csv_path = write_atomic(self.out / "table.csv", result.table.write_csv)
        write_text_atomic(self.out / "study.json",
                          json.dumps(self.study.to_dict(), indent=2) + "\n")
        return result

    # -- running

    def run(self, *, workers: int | None = None, scheduler: str | None = None,
            progress: bool = True) -> SweepResult:
        """Computes the pending samples and writes the table.

        Args:
            workers: local worker processes (default: one per core, at most one per pending
                sample); 0 computes in this process. Ignored with ``scheduler``.
            scheduler: address of a Dask scheduler (``'tcp://host:8786'``) to compute on.
            progress: show a progress bar (tqdm, on stderr), counted in stages as
                :meth:`progress` counts them.

        Returns:
            the table and the counts of computations: ``computed`` now, ``reused`` from
            earlier runs (both counted per key).

        Raises:
            SweepError: after every sample has been tried, if some failed.
        """
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                    or workers < 0):
            raise ValueError(f"workers: = {workers!r} must be an integer >= 0")
        if scheduler is not None:
            _require_dask(scheduler)
        else:
            self._check_memory(workers)
        with self._lock():
            remove_stale_temporaries(self.out)
            remove_stale_temporaries(self.results_dir)
            todo = self.pending()
            total = len(self.unique())
            reused = total - len(todo)
            failed: dict[str, str] = {}
            self._work_folder().mkdir(parents=True, exist_ok=True)
            outcomes = (self._dask(todo, scheduler) if scheduler is not None
                        else self._local(todo, workers))
            computed = 0
            try:
                with (_Bar(self, enabled=progress) as bar, _terminate_as_interrupt(),
                      contextlib.closing(outcomes)):
                    for sample, (frame, error) in outcomes:
                        if error is None:
                            self._store(sample, frame)
                            computed += 1
                        else:
                            where = ", ".join(f"{k}={v}" for k, v in
                                              sample.parameters().items() if v is not None)
                            failed[sample.key] = f"({where}) {error}"
                        bar.refresh()
            except KeyboardInterrupt:
                raise SweepInterrupted(self._tabulate(computed, reused, failed),
                                       total) from None
            result = self._tabulate(computed, reused, failed)
        if failed:
            raise SweepError(result)
        return result

    def _check_memory(self, workers: int | None) -> None:
        """Refuses, before any work, samples of the built-in function that the local worker
        processes could not hold at once (:func:`graindem.limits.check_fits`); a sample
        function of one's own decides itself what it builds."""
        todo = self.pending()
        if not todo or self.sample_function is not default_sample_function():
            return
        check_fits(max(s.packing.particles for s in todo),
                   any(m.friction > 0 for s in todo for m in s.materials),
                   field="packing.particles", at_once=worker_count(workers, len(todo)))

    @contextlib.contextmanager
    def _lock(self) -> Iterator[None]:
        self.out.mkdir(parents=True, exist_ok=True)
        with open(self.out / ".lock", "w") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ValueError(f"out: {self.out} is in use by another sweep") from None
            yield

    def _local(self, todo: list[Sample], workers: int | None):
        fn = self.sample_function
        if workers == 0 or not todo:
            for s in todo:
                yield s, compute(fn, s, self.work_path(s))
            return
        try:
            pickle.dumps(fn)
        except Exception as e:
            raise ValueError(f"sample_function: cannot be sent to worker processes ({e}); "
                             "use a module-level function") from None
        n = worker_count(workers, len(todo))
        threads = max(1, (os.cpu_count() or 1) // n)
        ctx = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_init_worker,
                                   initargs=(threads, os.getpid()))
        futures: dict[Future, Sample] = {}
        try:
            futures = {pool.submit(compute, fn, s, self.work_path(s)): s for s in todo}
            pending = set(futures)
            while pending:
                # Woken every _WAKE s: a signal is handled only once this thread runs again.
                done, pending = wait(pending, timeout=_WAKE, return_when=FIRST_COMPLETED)
                for fut in (f for f in futures if f in done):
                    yield futures[fut], _outcome(fut.result)
        finally:
            if not all(f.done() for f in futures):
                _stop_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)

    def _dask(self, todo: list[Sample], scheduler: str):
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed

        if not todo:
            return
        with Client(scheduler, set_as_default=False) as client:
            futures = client.map(compute, [self.sample_function] * len(todo), todo,
                                 [self.work_path(s) for s in todo],
                                 key=[f"graindem-sample-{s.key}" for s in todo])
            by_key = {f.key: s for f, s in zip(futures, todo, strict=True)}
            try:
                for fut in dask_completed(futures, loop=client.loop):
                    yield by_key[fut.key], _outcome(fut.result)
            finally:
                client.cancel(futures)


def worker_count(workers: int | None, tasks: int) -> int:
    """How many samples of ``tasks`` run at once: ``workers`` local processes (one per core by
    default), never more than the samples; one with ``workers`` = 0 (all in this process)."""
    if workers == 0:
        return 1
    return min(workers or os.cpu_count() or 1, tasks)


def _require_dask(scheduler: object) -> None:
    """Checks the ``scheduler`` option before the sweep touches its folder."""
    if not isinstance(scheduler, str):
        raise ValueError(f"scheduler: = {scheduler!r} must be an address string")
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        raise ValueError("scheduler: running on Dask needs `pip install "
                         "'graindem[dask]'`") from None


def _message(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}"


def _outcome(get: Callable[[], tuple]) -> tuple[pl.DataFrame | None, str | None]:
    """The task's (frame, error), or the error of a task that did not return (a worker that
    died, a lost connection)."""
    try:
        return get()
    except Exception as e:
        return None, _message(e)


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """Within the block SIGTERM raises KeyboardInterrupt, as Ctrl-C does, so that a job ended
    by its time limit stores what has arrived (main thread only: signals go there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    before = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Ends the worker processes of ``pool`` now, with the samples they are computing
    (``ProcessPoolExecutor.shutdown`` would let them finish, and their results would have
    nowhere to go)."""
    stop = getattr(pool, "terminate_workers", None)  # Python 3.14
    if stop is not None:
        stop()
        return
    for process in list(getattr(pool, "_processes", {}).values()):
        process.terminate()


class _Bar:
    """The progress bar of a run (tqdm, on stderr), in the stages of :meth:`Sweep.progress`,
    with the samples stored so far after it. A thread reads the output folder every
    :data:`_REFRESH` s, so that the bar moves while a sample runs, in a worker process or in
    this one; :meth:`refresh` reads it at once (after each stored sample)."""

    def __init__(self, sweep: Sweep, enabled: bool) -> None:
        self._sweep = sweep
        now = sweep.progress()
        self._bar = tqdm(total=now.stages, initial=now.stages_done, desc=sweep.study.name,
                         unit="stage", disable=not enabled, dynamic_ncols=True,
                         postfix=f"{now.samples_stored}/{now.samples} samples")
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True) if enabled else None

    def __enter__(self) -> _Bar:
        if self._thread is not None:
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self._bar.close()

    def refresh(self) -> None:
        if self._bar.disable:
            return
        now = self._sweep.progress()
        with self._lock:
            self._bar.set_postfix_str(f"{now.samples_stored}/{now.samples} samples",
                                      refresh=False)
            self._bar.update(now.stages_done - self._bar.n)

    def _poll(self) -> None:
        while not self._stop.wait(_REFRESH):
            self.refresh()


_REFRESH = 1.0
"""Seconds between the progress bar's readings of the output folder."""

_WAKE = 0.1
"""Seconds the sweep waits for results at a time (so that Ctrl-C and SIGTERM are handled at
once: a thread blocked in a wait without timeout may not see the signal until a result comes)."""

_PARENT_POLL = 1.0
"""Seconds between a worker's checks that the process that started it is alive."""


def _init_worker(threads: int, parent: int) -> None:
    # Share the cores between the worker processes (the engine's rayon pool reads this).
    os.environ.setdefault("RAYON_NUM_THREADS", str(threads))
    # Ctrl-C reaches the whole process group; the parent alone decides what stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_with, args=(parent,), daemon=True).start()


def _exit_with(parent: int) -> None:
    """Ends this worker once ``parent`` has died (killed outright, it cannot stop us): a
    worker's result has nowhere to go then, and it would hold a core."""
    while os.getppid() == parent:
        time.sleep(_PARENT_POLL)
    os._exit(1)


def compute(fn: SampleFunction, sample: Sample, work: Path | None = None
            ) -> tuple[pl.DataFrame | None, str | None]:
    """Runs ``fn(sample)``, keeping its finished steps in ``work``
    (:mod:`graindem.studies.progress`), and checks its result: (frame, None), or
    (None, message) when it raised or returned something unusable. Errors travel back as text:
    an exception class of the engine need not be importable where the result is read."""
    try:
        with progress.kept_in(work):
            frame = fn(sample)
    except Exception as e:  # a failed sample must not stop the others
        return None, _message(e)
    name = function_name(fn)
    if not isinstance(frame, pl.DataFrame):
        return None, (f"ValueError: {name}: returned {type(frame).__name__}, expected a polars "
                      "DataFrame")
    for column, dtype in frame.schema.items():
        if column in _PARAMETER_SCHEMA:
            return None, (f"ValueError: {name}: column {column!r} clashes with a parameter "
                          "column")
        if dtype.is_nested():
            return None, (f"ValueError: {name}: column {column!r} is {dtype}; sample "
                          "functions return flat columns")
    return frame, None


def with_parameters(frame: pl.DataFrame, sample: Sample) -> pl.DataFrame:
    """``frame`` with the columns of :data:`_PARAMETER_SCHEMA` in front."""
    values = {
        "study": sample.study,
        "sample": sample.key,
        **sample.parameters(),
        "rubber_shear_modulus": sample.rubber_shear_modulus,
        "particles": sample.packing.particles,
        "law": sample.contact.law,
    }
    own = frame.columns
    return frame.with_columns(
        pl.lit(values[k], dtype=t).alias(k) for k, t in _PARAMETER_SCHEMA.items()
    ).select(*_PARAMETER_SCHEMA, *own)
