"""Checkpoints: the exact state of a :class:`~graindem.Simulation` in a documented,
non-executable file, from which a run continues bit for bit.

A checkpoint is an uncompressed ``.npz`` archive of plain arrays (written and read with
``allow_pickle=False``) with a JSON header inside it; ``docs/checkpoint-format.md`` specifies it.
It holds

- everything ``Engine.export_state()`` returns, in engine units (positions, velocities, angular
  velocities, box and velocity gradient, tangential springs, the forces of the last evaluation,
  step, time, the neighbour-list reference): the engine's own restart record;
- the validated SI inputs the :class:`~graindem.Simulation` was built from (radii, masses,
  material ids, fixed flags, the materials as SI records, law, tangential law, attraction,
  time step, integrator, background damping, gravity, box, skin, bonds, unit system, threads,
  overlap limit), plus the current engine time step and background damping, which setters may
  have changed since;
- optionally the state of a numpy random generator (``bit_generator.state``) and a small JSON
  ``metadata`` dict, for protocols that draw random numbers or need to know where they stopped.

A SHA-256 checksum over the header and every array's name, dtype, shape and bytes makes any
damage visible: a truncated, corrupted or foreign file raises :class:`CheckpointError` (a
``ValueError``) saying which. Files are written with :func:`graindem.io.atomic.atomic_write`,
so a process killed while saving leaves the previous checkpoint in place.

>>> import tempfile, pathlib
>>> from graindem import Simulation, LINEAR_GLASS
>>> sim = Simulation(radius=[1e-3, 1e-3], position=[[0, 0, 0], [2.1e-3, 0, 0]],
...                  velocity=[[1, 0, 0], [-1, 0, 0]], materials=[LINEAR_GLASS], dt=1e-8)
>>> sim.run(1000)
>>> path = pathlib.Path(tempfile.mkdtemp()) / "state.npz"
>>> _ = save_checkpoint(sim, path)
>>> again = load_checkpoint(path)
>>> sim.run(1000); again.run(1000)
>>> bool((sim.velocity == again.velocity).all())
True
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graindem import units as U
from graindem.io.atomic import atomic_write
from graindem.materials import Material
from graindem.simulation import Bond, Simulation
from graindem.units import UnitSystem

FORMAT = "graindem-checkpoint"
"""The ``format`` field of every checkpoint header."""
VERSION = 1
"""The format version this module writes; it reads versions up to this one."""

_ZIP_MAGIC = b"PK\x03\x04"
_HEADER = "header"
_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


class CheckpointError(ValueError):
    """A file that is not a usable graindem checkpoint. ``kind`` says why: 'foreign' (not a
    graindem checkpoint at all), 'truncated' (incomplete archive), 'corrupt' (damaged bytes,
    checksum mismatch) or 'version' (written by a newer format)."""

    def __init__(self, path: str | os.PathLike, kind: str, detail: str) -> None:
        self.path = Path(path)
        self.kind = kind
        super().__init__(f"{path}: {kind} checkpoint: {detail}")


# ---- encoding ---------------------------------------------------------------------------------


def _canonical(obj) -> bytes:
    """The one JSON serialisation used for the header (sorted keys, no spaces, no NaN)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False).encode("ascii")


def _digest(header: dict, arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 of the canonical header (without its ``sha256`` field), then, for each array in
    name order: name, NUL, dtype string, NUL, shape as comma-separated decimals, NUL, the
    C-order bytes."""
    h = hashlib.sha256(_canonical({k: v for k, v in header.items() if k != "sha256"}))
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode("utf-8") + b"\0" + a.dtype.str.encode("ascii") + b"\0"
                 + ",".join(str(s) for s in a.shape).encode("ascii") + b"\0")
        h.update(a.tobytes())
    return h.hexdigest()


def _json_value(value):
    """Numpy scalars become Python numbers; ndarrays (inside generator states) become tagged
    lists."""
    if isinstance(value, np.ndarray):
        return {"ndarray": value.tolist(), "dtype": value.dtype.str}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _json_value(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_value(v) for v in value]
    return value


def _from_json_value(value):
    if isinstance(value, dict):
        if set(value) == {"ndarray", "dtype"}:
            return np.array(value["ndarray"], dtype=np.dtype(value["dtype"]))
        return {k: _from_json_value(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_from_json_value(v) for v in value]
    return value


def _encode_spec(spec: dict, arrays: dict[str, np.ndarray]) -> dict:
    """The construction inputs: arrays go to ``spec/<name>`` members, the rest to JSON records
    tagged with their type."""
    out = {}
    for key, value in spec.items():
        if isinstance(value, np.ndarray):
            arrays[f"spec/{key}"] = np.ascontiguousarray(value)
            out[key] = {"type": "array"}
        elif isinstance(value, UnitSystem):
            out[key] = {"type": "units", **dataclasses.asdict(value)}
        elif isinstance(value, tuple | list) and all(isinstance(m, Material) for m in value) \
                and value:
            out[key] = {"type": "materials", "items": [dataclasses.asdict(m) for m in value]}
        elif isinstance(value, tuple | list) and all(isinstance(b, Bond) for b in value):
            out[key] = {"type": "bonds",
                        "items": [_json_value(dataclasses.asdict(b)) for b in value]}
        elif value is None or isinstance(value, bool | int | float | str | np.generic):
            out[key] = {"type": "value", "value": _json_value(value)}
        else:
            raise ValueError(f"sim: construction input {key!r} of type {type(value).__name__} "
                             "has no checkpoint encoding")
    return out


def _decode_spec(records: dict, arrays: dict[str, np.ndarray]) -> dict:
    spec = {}
    for key, rec in records.items():
        kind = rec["type"]
        if kind == "array":
            spec[key] = arrays[f"spec/{key}"]
        elif kind == "units":
            spec[key] = UnitSystem(mass=rec["mass"], length=rec["length"], time=rec["time"])
        elif kind == "materials":
            spec[key] = tuple(Material(**m) for m in rec["items"])
        elif kind == "bonds":
            spec[key] = tuple(Bond(**b) for b in rec["items"])
        elif kind == "value":
            spec[key] = rec["value"]
        else:
            raise KeyError(f"unknown spec record type {kind!r} for {key!r}")
    return spec


def _rng_state(rng) -> dict | None:
    if rng is None:
        return None
    if isinstance(rng, np.random.Generator):
        state = rng.bit_generator.state
    elif isinstance(rng, np.random.BitGenerator):
        state = rng.state
    elif isinstance(rng, dict):
        state = rng
    else:
        raise ValueError(f"rng: = {rng!r} is not a numpy Generator, BitGenerator or state dict")
    if state.get("bit_generator") not in _BIT_GENERATORS:
        raise ValueError(f"rng: bit generator {state.get('bit_generator')!r} is not one of "
                         f"{', '.join(_BIT_GENERATORS)}")
    return _json_value(state)


# ---- writing ----------------------------------------------------------------------------------


def save_checkpoint(sim: Simulation, path: str | os.PathLike, *, rng=None,
                    metadata: dict | None = None) -> Path:
    """Writes the exact state of ``sim`` to ``path`` atomically and returns the path.

    Args:
        sim: the simulation.
        path: target file (by convention ``*.npz``).
        rng: a numpy ``Generator``, ``BitGenerator`` or ``bit_generator.state`` dict to store
            with the state (restore it with :meth:`Checkpoint.rng`).
        metadata: a JSON-serialisable dict kept in the header (e.g. the phase of a protocol).
    """
    spec = getattr(sim, "_spec", None)
    if not isinstance(sim, Simulation) or spec is None:
        raise ValueError(f"sim: = {sim!r} is not a graindem Simulation")
    if metadata is not None:
        if not isinstance(metadata, dict):
            raise ValueError(f"metadata: = {metadata!r} must be a dict")
        try:
            _canonical(metadata)
        except (TypeError, ValueError) as e:
            raise ValueError(f"metadata: is not JSON-serialisable ({e})") from None
    arrays: dict[str, np.ndarray] = {}
    kinds = {}
    for key, value in sim._engine.export_state().items():
        if value is None:
            kinds[key] = "none"
        else:
            arrays[f"state/{key}"] = np.ascontiguousarray(value)
            kinds[key] = "array" if isinstance(value, np.ndarray) else "scalar"
    header = {
        "format": FORMAT,
        "version": VERSION,
        "step": int(sim.step),
        "time": float(sim.time),
        "state": kinds,
        "spec": _encode_spec(spec, arrays),
        "engine": {"dt": float(sim._engine.dt),
                   "background_damping": float(sim._engine.background_damping),
                   "rotational_damping": float(sim._engine.rotational_damping)},
        "rng": _rng_state(rng),
        "metadata": metadata,
        "arrays": {k: {"dtype": a.dtype.str, "shape": list(a.shape)} for k, a in arrays.items()},
    }
    header["sha256"] = _digest(header, arrays)
    blob = np.frombuffer(_canonical(header), dtype=np.uint8)
    with atomic_write(path, "wb") as f:
        np.savez(f, **{_HEADER: blob}, **arrays)
    return Path(path)


# ---- reading ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Checkpoint:
    """A verified checkpoint: its header and arrays, checked against the checksum."""

    path: Path
    header: dict
    arrays: dict[str, np.ndarray]

    @property
    def step(self) -> int:
        """Steps taken when it was written."""
        return self.header["step"]

    @property
    def time(self) -> float:
        """Simulated time when it was written [s]."""
        return self.header["time"]

    @property
    def metadata(self) -> dict | None:
        return self.header["metadata"]

    def state(self) -> dict:
        """The ``Engine.import_state`` dict (engine units)."""
        out = {}
        for key, kind in self.header["state"].items():
            if kind == "none":
                out[key] = None
            elif kind == "scalar":
                out[key] = self.arrays[f"state/{key}"].item()
            else:
                out[key] = self.arrays[f"state/{key}"]
        return out

    def simulation(self, *, threads: int | None = None) -> Simulation:
        """Rebuilds the simulation and restores its state. ``threads`` may differ from the
        original's: the engine's sums do not depend on it."""
        try:
            spec = _decode_spec(self.header["spec"], self.arrays)
            state = self.state()
            if threads is not None:
                spec["threads"] = threads
            position = spec["units"].to_si(state["position"], U.LENGTH)
            sim = Simulation(position=position, **spec)
            sim._engine.dt = self.header["engine"]["dt"]
            sim._engine.background_damping = self.header["engine"]["background_damping"]
            # Written since the rotational damping could be set; zero before.
            sim._engine.rotational_damping = self.header["engine"].get("rotational_damping", 0.0)
            sim._engine.import_state(state)
        except (KeyError, TypeError) as e:
            raise CheckpointError(self.path, "corrupt",
                                  f"its records do not rebuild a Simulation ({e!r})") from None
        return sim

    def rng(self) -> np.random.Generator | None:
        """A numpy Generator in the stored state, or None if none was stored."""
        state = self.header["rng"]
        if state is None:
            return None
        name = state.get("bit_generator")
        if name not in _BIT_GENERATORS:
            raise CheckpointError(self.path, "corrupt", f"unknown bit generator {name!r}")
        bit_generator = getattr(np.random, name)()
        bit_generator.state = _from_json_value(state)
        return np.random.Generator(bit_generator)


def _has_end_record(path: Path) -> bool:
    """Whether the file ends with a complete zip end-of-central-directory record (signature
    PK\\5\\6, 22 bytes, then a comment whose length is in its last two): without it the file
    was cut short."""
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        start = max(0, size - 22 - 65535)
        f.seek(start)
        tail = f.read()
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or at + 22 > len(tail):
        return False
    comment = int.from_bytes(tail[at + 20:at + 22], "little")
    return at + 22 + comment == len(tail)


def _open_members(path: Path) -> tuple[bytes, dict[str, np.ndarray]]:
    """The header bytes and every other member of the archive, or a CheckpointError (a file
    that cannot be opened raises its OSError, FileNotFoundError for one that is not there)."""
    with open(path, "rb") as f:
        magic = f.read(len(_ZIP_MAGIC))
    if len(magic) < len(_ZIP_MAGIC):
        raise CheckpointError(path, "truncated", f"has only {len(magic)} bytes")
    if magic != _ZIP_MAGIC:
        raise CheckpointError(path, "foreign", "is not an .npz (zip) archive")
    try:
        archive = np.load(path, allow_pickle=False)
    except Exception as e:  # zipfile and numpy raise many types on a damaged archive
        kind = "corrupt" if _has_end_record(path) else "truncated"
        raise CheckpointError(path, kind,
                              f"is not a readable zip archive ({type(e).__name__}: {e})") from None
    with archive:
        if _HEADER not in archive.files:
            raise CheckpointError(path, "foreign", "is an .npz archive without a graindem header")
        try:
            members = {name: archive[name] for name in archive.files}
        except Exception as e:  # CRC mismatch, bad .npy header, short member, ...
            raise CheckpointError(path, "corrupt",
                                  f"a member cannot be read ({type(e).__name__}: {e})") from None
    blob = members.pop(_HEADER)
    if blob.dtype != np.uint8 or blob.ndim != 1:
        raise CheckpointError(path, "corrupt", "its header is not a byte array")
    return blob.tobytes(), members


def _parse_header(path: Path, blob: bytes) -> dict:
    try:
        header = json.loads(blob.decode("ascii"))
    except (UnicodeDecodeError, ValueError) as e:
        raise CheckpointError(path, "corrupt", f"its header is not JSON ({e})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        fmt = header.get("format") if isinstance(header, dict) else None
        raise CheckpointError(path, "foreign", f"its header names format {fmt!r}, not {FORMAT!r}")
    version = header.get("version")
    if not isinstance(version, int) or version < 1:
        raise CheckpointError(path, "corrupt", f"its header has version {version!r}")
    if version > VERSION:
        raise CheckpointError(path, "version",
                              f"format version {version} is newer than this graindem reads "
                              f"({VERSION})")
    if _canonical(header) != blob:
        raise CheckpointError(path, "corrupt", "its header bytes are not in canonical form")
    return header


def read_checkpoint(path: str | os.PathLike) -> Checkpoint:
    """Reads and verifies a checkpoint (format, version, members, checksum) without building
    the simulation. Raises :class:`CheckpointError` for a foreign, truncated or corrupt file."""
    path = Path(path)
    blob, arrays = _open_members(path)
    header = _parse_header(path, blob)
    manifest = header.get("arrays")
    if not isinstance(manifest, dict) or set(manifest) != set(arrays):
        missing = sorted(set(manifest or ()) - set(arrays))
        extra = sorted(set(arrays) - set(manifest or ()))
        raise CheckpointError(path, "corrupt",
                              f"its members do not match the header (missing {missing}, "
                              f"unexpected {extra})")
    for name, a in arrays.items():
        if manifest[name] != {"dtype": a.dtype.str, "shape": list(a.shape)}:
            raise CheckpointError(path, "corrupt",
                                  f"member {name!r} is {a.dtype.str} {list(a.shape)}, the header "
                                  f"says {manifest[name]}")
    if _digest(header, arrays) != header.get("sha256"):
        raise CheckpointError(path, "corrupt", "checksum mismatch (SHA-256 of header and arrays)")
    return Checkpoint(path=path, header=header, arrays=arrays)


def load_checkpoint(path: str | os.PathLike, *, threads: int | None = None) -> Simulation:
    """Rebuilds the :class:`~graindem.Simulation` saved at ``path``; running it continues the
    saved run bit for bit. Raises :class:`CheckpointError` for a foreign, truncated or corrupt
    file, and the ``OSError`` of a file that cannot be opened (``FileNotFoundError``)."""
    return read_checkpoint(path).simulation(threads=threads)
