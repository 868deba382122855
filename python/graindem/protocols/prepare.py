"""Preparation of isotropic packings, thesis §5.3.1 (Fig. 5.2).

A random gas at ν₀ = 0.3 (:func:`graindem.packing.random_sample`) goes through five phases, each a
fixed number of steps (4000 with the linear law, 20000 with Hertz, §5.3.1 and §5.4.2):

1. randomisation at ν₀ — the gas mixes at fixed volume;
2. isotropic compression to ν = 0.5, below jamming;
3. relaxation at ν = 0.5 — the gas loses its kinetic energy;
4. isotropic compression to ν_max (0.82 in the thesis);
5. isotropic decompression back to ν = 0.5.

Friction during the preparation is the study's μ (the materials' own): the thesis attributes its
main finding, the fall of the moduli with μ at fixed ν, to the different structure that friction
builds here. Compression and decompression run at a constant logarithmic strain rate that lands
exactly on the target (:mod:`graindem.protocols.base`).

The decompression branch carries the packings that are probed later. :func:`prepare` stops on it
at the requested volume fractions and keeps exact snapshots (engine state and SI metadata, see
:func:`graindem.protocols.base.take_snapshot`); the branch also shows the jamming fraction ν_c,
where the contact pressure vanishes (:func:`jamming_fraction`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import polars as pl

from graindem.materials import BACKGROUND_DAMPING, THESIS_TIME_STEP
from graindem.packing import Sample
from graindem.protocols.base import Phase, Recorder, run_phase, scene_of, take_snapshot
from graindem.simulation import Simulation

THESIS_STEPS = {"linear": 4000, "hertz": 20000}
"""Steps per phase: 4000 with the linear law (§5.3.1), 20000 with Hertz (§5.4.2)."""
THESIS_MAX_FRACTION = 0.82
"""ν_max of phase 4 (§5.3.1, stated for the linear law; §5.4.2 keeps the procedure for Hertz)."""
THESIS_PLATEAU_FRACTION = 0.5
"""ν of phases 2–3 and the end of the decompression."""
LINEAR_OVERLAP_LIMIT = 0.8
"""``max_overlap_fraction`` of :func:`prepare` with the linear law unless the caller sets one: a
run stops when an overlap δ = r_a + r_b − |x_a − x_b| [m] exceeds 0.8 min(r_a, r_b).

The compression to ν_max = 0.82 itself presses the smallest spheres about half a radius deep
(W = 3, Table 5.1: 0.32–0.47 at the end of the compression, transients up to 0.506 at N = 256),
whatever the step or the rate, so the engine's 0.5 stopped the thesis's protocol at random. The
linear law has no geometric limit, and a runaway step passes 0.8 within a few steps of passing
0.5 (measurements in ``docs/decisions.md``). Hertz keeps the engine's 0.5: beyond it Hertz's
small-strain law no longer describes the material."""


def thesis_phases(law: str = "linear", *, steps: int | None = None,
                  max_fraction: float = THESIS_MAX_FRACTION,
                  plateau_fraction: float = THESIS_PLATEAU_FRACTION) -> tuple[Phase, ...]:
    """The five phases of §5.3.1; ``steps`` per phase defaults to :data:`THESIS_STEPS`."""
    if law not in THESIS_STEPS:
        raise ValueError(f"law: = {law!r} is not 'linear' or 'hertz'")
    n = THESIS_STEPS[law] if steps is None else steps
    if not plateau_fraction < max_fraction:
        raise ValueError(f"max_fraction: = {max_fraction} must exceed plateau_fraction = "
                         f"{plateau_fraction}")
    return (
        Phase("randomize", n),
        Phase("compress", n, volume_fraction=plateau_fraction),
        Phase("relax", n),
        Phase("compress_max", n, volume_fraction=max_fraction),
        Phase("decompress", n, volume_fraction=plateau_fraction),
    )


@dataclass(frozen=True, eq=False)
class Preparation:
    """What :func:`prepare` returns.

    Attributes:
        series: time series, one row per record (phase, time, step, ν, P, σ, F, C, …).
        snapshots: exact states on the decompression branch, one dict per requested ν
            (keys ``state``, ``scene``, ``measurement``, ``volume_fraction``, ``phase``).
        simulation: the simulation at the end of the last phase.
        scene: the SI keyword arguments that built ``simulation`` (without positions and
            velocities), as stored in each snapshot.
    """

    series: pl.DataFrame
    snapshots: list[dict]
    simulation: Simulation
    scene: dict

    def branch(self) -> pl.DataFrame:
        """The rows of the last (decompression) phase."""
        last = self.series["phase"][-1]
        return self.series.filter(pl.col("phase") == last)

    def jamming_fraction(self, **kwargs) -> float:
        """ν_c of the decompression branch, see :func:`jamming_fraction`."""
        return jamming_fraction(self.branch(), **kwargs)


def _fraction_after(start: float, phases: Sequence[Phase]) -> float:
    """ν after ``phases`` from ``start``: a target fraction, or ν / det(I + ε) for a strain."""
    nu = start
    for p in phases:
        if p.volume_fraction is not None:
            nu = p.volume_fraction
        elif p.strain is not None:
            nu /= float(np.linalg.det(np.eye(3) + np.array(p.strain)))
    return nu


def _fractions_on_branch(fractions: Sequence[float], start: float, end: float) -> list[float]:
    lo, hi = min(start, end), max(start, end)
    out = []
    for k, nu in enumerate(fractions):
        if isinstance(nu, bool) or not isinstance(nu, int | float) or not math.isfinite(nu):
            raise ValueError(f"snapshot_fractions[{k}]: = {nu!r} must be a number")
        if not lo <= nu <= hi:
            raise ValueError(f"snapshot_fractions[{k}]: = {nu} is not on the last phase's branch "
                             f"[{lo:g}, {hi:g}]")
        out.append(float(nu))
    # In the order the branch meets them.
    return sorted(set(out), reverse=end < start)


def _split(phase: Phase, start: float, stops: list[float]) -> list[tuple[Phase, float | None]]:
    """The phase cut at the volume fractions ``stops`` (in branch order): sub-phases sharing the
    steps in proportion to their logarithmic strain, each with the stop it ends on (or None).
    A stop at the start of the branch is a zero-step part."""
    end = phase.volume_fraction
    at_start = [s for s in stops if math.isclose(s, start, rel_tol=1e-9)]
    targets = [s for s in stops if s not in at_start]
    if not targets or targets[-1] != end:
        targets.append(end)
    parts: list[tuple[Phase, float | None]] = []
    if at_start:
        parts.append((Phase(phase.name, 0), at_start[0]))
    done = 0
    for t in targets:
        bound = round(phase.steps * math.log(t / start) / math.log(end / start))
        if bound <= done:
            raise ValueError(f"snapshot_fractions: {t} is less than one step of the phase from "
                             "the previous stop")
        parts.append((Phase(phase.name, bound - done, volume_fraction=t,
                            record_every=phase.record_every), t if t in stops else None))
        done = bound
    return parts


def _with_overlap_limit(law: str, settings: dict) -> dict:
    """``settings`` with ``max_overlap_fraction`` = :data:`LINEAR_OVERLAP_LIMIT` for the linear
    law when the caller gave none; other laws keep the engine's default."""
    if law == "linear" and "max_overlap_fraction" not in settings:
        return {**settings, "max_overlap_fraction": LINEAR_OVERLAP_LIMIT}
    return settings


def prepare(
    sample: Sample,
    *,
    law: str = "linear",
    phases: Sequence[Phase] | None = None,
    snapshot_fractions: Sequence[float] = (),
    record_every: int = 100,
    dt: float = THESIS_TIME_STEP,
    background_damping: float = BACKGROUND_DAMPING,
    **settings,
) -> Preparation:
    """Prepares ``sample`` by the protocol of §5.3.1 and keeps snapshots on the way down.

    Args:
        sample: the gas, e.g. from :func:`graindem.packing.random_sample` at ν₀ = 0.3.
        law: 'linear' or 'hertz' (also picks the default steps per phase).
        phases: the phases; default :func:`thesis_phases` (``law``). Snapshots are taken on
            the last one, which must then be an isotropic decompression.
        snapshot_fractions: ν at which to keep exact snapshots on the last phase.
        record_every: steps between rows of the time series.
        dt: time step [s] (Table 5.1: 1e-8 s).
        background_damping: γ_b [kg/s] (Table 5.1: 0.1 kg/s).
        settings: further :class:`~graindem.Simulation` arguments (tangential, attraction,
            integrator, threads, max_overlap_fraction, ...); with the linear law
            ``max_overlap_fraction`` defaults to :data:`LINEAR_OVERLAP_LIMIT` (0.8 of the smaller
            radius), since the compression to ν_max = 0.82 overlaps the smallest spheres by up to
            about half their radius.
    """
    if not isinstance(sample, Sample):
        raise ValueError(f"sample: = {sample!r} is not a graindem.packing.Sample")
    phases = tuple(thesis_phases(law) if phases is None else phases)
    if not phases:
        raise ValueError("phases: needs at least one phase")
    for k, p in enumerate(phases):
        if not isinstance(p, Phase):
            raise ValueError(f"phases[{k}]: = {p!r} is not a Phase")
    last = phases[-1]
    start = _fraction_after(sample.volume_fraction, phases[:-1])
    if snapshot_fractions:
        if last.volume_fraction is None or not last.volume_fraction < start:
            raise ValueError("phases: snapshots are taken on the last phase, which must "
                             f"decompress (it starts at ν = {start:.4g})")
        stops = _fractions_on_branch(snapshot_fractions, start, last.volume_fraction)
    kwargs = sample.simulation_kwargs(law=law, dt=dt, background_damping=background_damping,
                                      **_with_overlap_limit(law, settings))
    sim = Simulation(**kwargs)
    scene = scene_of(kwargs)
    recorder = Recorder(record_every)
    for k, p in enumerate(phases[:-1]):
        run_phase(sim, p, recorder, record_start=k == 0)
    parts: list[tuple[Phase, float | None]] = [(last, None)]
    if snapshot_fractions:
        parts = _split(last, start, stops)
    snapshots = []
    for part, stop in parts:
        run_phase(sim, part, recorder, record_start=len(phases) == 1 and part is parts[0][0])
        if stop is not None:
            snapshots.append(take_snapshot(sim, scene, volume_fraction=stop, phase=last.name))
    return Preparation(series=recorder.frame(), snapshots=snapshots, simulation=sim, scene=scene)


def jamming_fraction(branch: pl.DataFrame, *, window: tuple[float, float] = (0.02, 0.3)) -> float:
    """ν_c of a decompression branch: the root of a straight line fitted to P(ν).

    Close above jamming the contact pressure of frictionless linear springs grows about
    linearly, P ∝ (ν − ν_c) (Göncü, Durán & Luding 2010, to first order). A decompression at
    finite rate leaves a dynamic tail below ν_c (colliding particles, P far below the jammed
    branch), so the fit uses the part of the branch where P lies within ``window`` × P_max of
    the branch: above the tail, below the curvature at high ν. Two biases remain, of opposite
    sign: the convexity of P(ν) (the coordination number grows with ν) moves the root of a
    straight line up, and the tail left by a fast decompression moves it down. Raises
    ``ValueError`` with fewer than three points in the window.
    """
    lo, hi = window
    if not 0 < lo < hi <= 1:
        raise ValueError(f"window: = {window!r} must satisfy 0 < low < high <= 1")
    nu = branch["volume_fraction"].to_numpy()
    p = branch["pressure"].to_numpy()
    pmax = float(p.max())
    sel = (p >= lo * pmax) & (p <= hi * pmax)
    if sel.sum() < 3:
        raise ValueError(f"branch: only {int(sel.sum())} points with P in {window} × P_max; "
                         "record the branch more densely")
    slope, intercept = np.polyfit(nu[sel], p[sel], 1)
    return float(-intercept / slope)
