"""Atomic file replacement: whatever instant a writer is killed at, the target path holds either
the old file or the complete new one, never a torn mixture.

The protocol (POSIX):

1. create a temporary file ``.<name>.<pid>.<random>.tmp`` in the target's own folder (same file
   system, so that the rename below is atomic), with ``O_EXCL`` and mode 0o666 less the umask;
2. write it, flush Python's buffer, ``fsync`` it: its bytes are on disk before any name points
   to them;
3. ``os.replace`` it onto the target: rename(2) swaps the name in one step;
4. ``fsync`` the folder, so that the rename itself survives a power cut.

A failure before step 3 deletes the temporary file. A writer killed before step 3 leaves at most a
stray temporary next to the target; it never shadows the target and
:func:`remove_stale_temporaries` clears it.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = write_text_atomic(d / "a.txt", "old")
>>> with atomic_write(d / "a.txt", "w") as f:
...     _ = f.write("new")
>>> (d / "a.txt").read_text()
'new'
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

TEMP_SUFFIX = ".tmp"


def _temporary_for(path: Path) -> Path:
    """A fresh temporary path next to ``path``, created empty (``O_EXCL``, umask applies)."""
    while True:
        tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{TEMP_SUFFIX}"
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            return tmp
        except FileExistsError:
            continue


def _fsync_folder(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def _named_as(path: Path) -> Iterator[None]:
    """An ``OSError`` about the temporary of ``path`` (creating, writing or renaming it) names
    ``path`` instead: the temporary is an implementation detail, gone by the time the caller
    reads the message. Errors about other files pass through unchanged."""
    try:
        yield
    except OSError as e:
        names = [Path(os.fsdecode(n)) for n in (e.filename, e.filename2) if n is not None]
        if not any(n.parent == path.parent and n.name.startswith(f".{path.name}.")
                   for n in names):
            raise
        raise type(e)(e.errno, e.strerror, str(path)) from None


def _commit(tmp: Path, path: Path) -> None:
    """Steps 3 and 4: rename the synced temporary onto ``path``, sync the folder."""
    os.replace(tmp, path)
    _fsync_folder(path.parent)


@contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb", *,
                 encoding: str | None = None) -> Iterator[IO]:
    """A file object whose content replaces ``path`` atomically when the block ends normally;
    an exception in the block leaves ``path`` untouched. ``mode`` is 'wb' or 'w' (text, with
    ``encoding``, UTF-8 by default)."""
    if mode not in ("wb", "w"):
        raise ValueError(f"mode: = {mode!r} is not 'wb' or 'w'")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _named_as(path):
        tmp = _temporary_for(path)
        try:
            kwargs = {} if mode == "wb" else {"encoding": encoding or "utf-8"}
            with open(tmp, mode, **kwargs) as f:
                yield f
                f.flush()
                os.fsync(f.fileno())
            _commit(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise


def write_atomic(path: str | os.PathLike, write: Callable[[Path], object]) -> Path:
    """Calls ``write(tmp)`` to fill a temporary file by its path (for writers that take a path,
    such as ``DataFrame.write_parquet``), then puts it at ``path`` atomically; returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _named_as(path):
        tmp = _temporary_for(path)
        try:
            write(tmp)
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            _commit(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    return path


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Atomically replaces ``path`` by ``data``."""
    with atomic_write(path, "wb") as f:
        f.write(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Atomically replaces ``path`` by ``text``."""
    with atomic_write(path, "w", encoding=encoding) as f:
        f.write(text)
    return Path(path)


def stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """The temporaries that interrupted writes of ``path`` left next to it."""
    path = Path(path)
    return sorted(path.parent.glob(f".{path.name}.*{TEMP_SUFFIX}"))


def remove_stale_temporaries(folder: str | os.PathLike) -> int:
    """Deletes every temporary an interrupted atomic write left in ``folder``; returns how many.
    Only call it when no writer is running in that folder."""
    n = 0
    for p in Path(folder).glob(f".*{TEMP_SUFFIX}"):
        p.unlink(missing_ok=True)
        n += 1
    return n
