"""Phases of deformation, the recorder of their time series, and snapshots of exact states.

A :class:`Phase` is a step plan for the periodic box: ``steps`` steps under a constant velocity
gradient L chosen so that the box lands exactly on its target — an isotropic volume fraction or a
symmetric strain increment — or, with neither, steps at a fixed box (a relaxation). The engine
maps the box and every centre by (I + L Δt) each step, so n steps multiply h by (I + L Δt)ⁿ; the
target map M (M = (ν/ν_target)^{1/3} I for a volume fraction, M = I + ε for a strain ε, so that
h → M h) is reached exactly by L Δt = M^{1/n} − I, the matrix root taken in the eigenbasis of the
symmetric positive-definite M. The strain rate is then constant in the logarithmic (true) sense.

A :class:`Recorder` takes a :class:`~graindem.measure.Measurement` every ``every`` steps and
gives the time series as a polars DataFrame, one row per record, tagged with the phase's name.

A snapshot (:func:`take_snapshot`) is a plain dict: the engine's exact state
(``Engine.export_state``, engine units), the SI keyword arguments that built the simulation
(materials as dicts; the unit system, if one was given, as a dict; the thesis's by default) and
the measurement at that instant; :func:`restore` builds an identical simulation from it, which
continues bit for bit as the original would have.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import polars as pl

from graindem import units as U
from graindem.materials import Material
from graindem.measure import Measurement, measure
from graindem.portable import symmetric_eigen
from graindem.simulation import Simulation
from graindem.units import THESIS, UnitSystem


def _steps(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ValueError(f"{name}: = {value!r} must be an integer >= 0")
    return int(value)


def _strain(value) -> np.ndarray:
    e = np.array(value, dtype=float)
    if e.shape == (3,):
        e = np.diag(e)
    if e.shape != (3, 3) or not np.all(np.isfinite(e)):
        raise ValueError("strain: must be three finite principal strains or a finite (3, 3) array")
    if not np.allclose(e, e.T, rtol=0.0, atol=1e-15 * max(1.0, float(np.abs(e).max()))):
        raise ValueError("strain: must be symmetric (rotations are not strains)")
    if np.linalg.eigvalsh(np.eye(3) + e).min() <= 0:
        raise ValueError("strain: I + strain must be positive definite")
    return 0.5 * (e + e.T)


@dataclass(frozen=True)
class Phase:
    """``steps`` steps driving the box to a target.

    Attributes:
        name: label of the phase in the time series.
        steps: number of time steps.
        volume_fraction: isotropic target ν at the end of the phase.
        strain: symmetric strain increment ε (3 principal values or a 3×3 array, extension
            positive): the box goes from h to (I + ε) h.
        record_every: steps between records (default: the recorder's own).
    """

    name: str
    steps: int
    volume_fraction: float | None = None
    strain: tuple | None = None
    record_every: int | None = None

    def __post_init__(self) -> None:
        _steps(f"Phase({self.name!r}).steps", self.steps)
        if self.volume_fraction is not None and self.strain is not None:
            raise ValueError(f"Phase({self.name!r}).strain: give a volume fraction or a strain, "
                             "not both")
        if self.volume_fraction is not None:
            v = self.volume_fraction
            if not isinstance(v, int | float) or not 0 < v < 1:
                raise ValueError(
                    f"Phase({self.name!r}).volume_fraction: = {v!r} must lie in (0, 1)")
        if self.strain is not None:
            object.__setattr__(self, "strain", tuple(map(tuple, _strain(self.strain))))
        if self.record_every is not None and _steps(
                f"Phase({self.name!r}).record_every", self.record_every) == 0:
            raise ValueError(f"Phase({self.name!r}).record_every: must be > 0")
        if self.steps == 0 and (self.volume_fraction is not None or self.strain is not None):
            raise ValueError(f"Phase({self.name!r}).steps: a deforming phase needs steps > 0")

    def box_map(self, sim: Simulation) -> np.ndarray:
        """The map M with h_end = M h_now for ``sim``'s current box."""
        if self.volume_fraction is not None:
            return np.eye(3) * (sim.volume_fraction() / self.volume_fraction) ** (1.0 / 3.0)
        if self.strain is not None:
            return np.eye(3) + np.array(self.strain)
        return np.eye(3)


def velocity_gradient_for(box_map: np.ndarray, steps: int, dt: float) -> np.ndarray:
    """L [1/s] such that (I + L Δt)^steps = ``box_map`` (symmetric positive definite).

    The root of a diagonal map (every isotropic or axial phase) is taken axis by axis with the
    C library's ``pow``; another map is diagonalised by Jacobi rotations in Python floats
    (:func:`graindem.portable.symmetric_eigen`): the same bits on every processor."""
    m = 0.5 * (box_map + box_map.T)
    if np.count_nonzero(m - np.diag(np.diag(m))) == 0:
        w, q = np.diag(m), None
    else:
        w, q = symmetric_eigen(m)
    if w.min() <= 0:
        raise ValueError("box_map: must be positive definite")
    roots = np.array([math.pow(float(x), 1.0 / steps) for x in w])
    root = np.diag(roots) if q is None else np.einsum("ik,k,jk->ij", q, roots, q)
    return (root - np.eye(3)) / dt


class Recorder:
    """Collects a :class:`~graindem.measure.Measurement` every ``every`` steps.

    >>> rec = Recorder(every=500)   # doctest: +SKIP
    >>> run_phase(sim, Phase("relax", 2000), rec); rec.frame()   # doctest: +SKIP
    """

    def __init__(self, every: int = 100) -> None:
        if _steps("every", every) == 0:
            raise ValueError("every: must be > 0")
        self.every = int(every)
        self._rows: list[dict] = []

    def record(self, sim: Simulation, phase: str) -> Measurement:
        m = measure(sim)
        self._rows.append({"phase": phase, **m.as_row()})
        return m

    def frame(self) -> pl.DataFrame:
        """The time series so far, one row per record."""
        return pl.DataFrame(self._rows)


def run_phase(sim: Simulation, phase: Phase, recorder: Recorder | None = None, *,
              record_start: bool = True) -> None:
    """Runs ``phase`` on ``sim``: sets L, steps in chunks of the record interval (recording
    after each chunk, and at the start with ``record_start``), and leaves L = 0 at the end."""
    if sim.box is None:
        raise ValueError("sim: phases need a periodic box")
    every = phase.record_every or (recorder.every if recorder else phase.steps or 1)
    if phase.steps and (phase.volume_fraction is not None or phase.strain is not None):
        sim.velocity_gradient = velocity_gradient_for(phase.box_map(sim), phase.steps, sim.dt)
    else:
        sim.velocity_gradient = np.zeros((3, 3))
    if recorder is not None and record_start:
        recorder.record(sim, phase.name)
    done = 0
    try:
        while done < phase.steps:
            n = min(every, phase.steps - done)
            sim.run(n)
            done += n
            if recorder is not None:
                recorder.record(sim, phase.name)
    finally:
        sim.velocity_gradient = np.zeros((3, 3))


# ---- snapshots -------------------------------------------------------------------------------


def scene_of(kwargs: dict) -> dict:
    """A plain copy of Simulation keyword arguments: materials as dicts, units as a dict,
    arrays copied; positions and velocities dropped (the engine state holds them)."""
    scene = {}
    for k, v in kwargs.items():
        if k in ("position", "velocity", "angular_velocity"):
            continue
        if k == "materials":
            scene[k] = [asdict(m) for m in v]
        elif k == "units":
            scene[k] = asdict(v)
        elif isinstance(v, np.ndarray):
            scene[k] = v.copy()
        else:
            scene[k] = v
    return scene


def take_snapshot(sim: Simulation, scene: dict, **labels) -> dict:
    """An exact, self-contained record of ``sim``'s state.

    Keys: ``state`` (the engine's export, engine units), ``scene`` (the SI keyword arguments of
    :class:`~graindem.Simulation` without positions/velocities, see :func:`scene_of`),
    ``measurement`` (:meth:`Measurement.as_row`), and any ``labels`` given."""
    return {
        "state": sim._engine.export_state(),
        "scene": scene,
        "measurement": measure(sim).as_row(),
        **labels,
    }


def restore(snapshot: dict) -> Simulation:
    """A :class:`~graindem.Simulation` in exactly the state of ``snapshot``."""
    for key in ("state", "scene"):
        if key not in snapshot:
            raise ValueError(f"snapshot: has no {key!r} entry")
    kw = dict(snapshot["scene"])
    kw["materials"] = [m if isinstance(m, Material) else Material(**m) for m in kw["materials"]]
    if isinstance(kw.get("units"), dict):
        kw["units"] = UnitSystem(**kw["units"])
    u = kw.get("units", THESIS)
    state = snapshot["state"]
    if state.get("box") is not None:
        kw["box"] = u.to_si(np.asarray(state["box"]), U.LENGTH)
    kw["position"] = u.to_si(np.asarray(state["position"]), U.LENGTH)
    sim = Simulation(**kw)
    sim._engine.import_state(state)
    return sim
