"""Stress control: hold a target pressure or target principal stresses by servoing the strain
rate of the periodic box (what users of Yade's PeriTriaxController expect, design §2).

Between chunks of steps the controller measures the stress and chooses the box strain of the
next chunk by a Newton step on the packing's own affine stiffness. For a diagonal strain
increment Δε_b (box frame, extension positive) the contact stress changes, with every contact
following the affine field and its stiffness k_c = df_n/dδ, by

    Δσ_aa = −Σ_b K_ab Δε_b,   K_ab = (1/V) Σ_c k_c |l_c|² n_a² n_b²

(eq. 5.4 differentiated; the terms of the pre-existing forces, of relative order δ/d, are left
out), and for isotropic control by ΔP = −B_aff Δε_v with B_aff = (1/9) Σ_ab K_ab =
(1/(9V)) Σ_c k_c |l_c|². So the increment that removes the error e = σ − σ_target is
Δε = K⁻¹ e. The affine stiffness is an upper bound of the relaxed one (the non-affine
relaxation can only lower the elastic energy at a given strain), so the step under-corrects:
the error shrinks by the factor 1 − K_relaxed/K_aff ∈ [0, 1) per chunk and never overshoots,
as long as each chunk lasts long enough for the stress to follow the strain. The loop gain
K_relaxed/K_aff is a property of the packing, not a number to tune.

The chunk length is also the packing's own: the time a shear wave takes to cross the box,
t_w = L sqrt(ρ_b / G_aff) with ρ_b the bulk density and G_aff = (K_xx − K_xy)/2 the affine shear
stiffness (at least one step; a packing without contacts uses the rate cap below). The strain
rate of a chunk is capped at ``max_strain_rate``, by default the rate at which the box strains
by 1e-3 per contact duration t_c (:meth:`Simulation.min_contact_time`), which keeps the
approach quasi-static and lets a loose gas be compressed towards contact.

The result is a :class:`ServoReport` with the history as a polars DataFrame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import polars as pl

from graindem.measure import Measurement, contact_stiffness, measure
from graindem.portable import outer_sum, solve
from graindem.simulation import Simulation

STRAIN_PER_CONTACT_TIME = 1e-3
"""Default cap: box strain per contact duration."""


@dataclass(frozen=True, eq=False)
class ServoReport:
    """The outcome of :func:`servo_stress` / :func:`servo_pressure`.

    Attributes:
        converged: the relative error stayed below ``tolerance`` for ``settle`` chunks in a row.
        error: the last relative error max_a |σ_aa − σ*_aa| / max_a |σ*_aa| over controlled axes.
        steps: steps taken.
        measurement: the final state.
        history: one row per chunk (step, ν, P, σ_xx, σ_yy, σ_zz, error, strain rates).
    """

    converged: bool
    error: float
    steps: int
    measurement: Measurement
    history: pl.DataFrame


def affine_stiffness(sim: Simulation) -> np.ndarray:
    """K_ab = (1/V) Σ_c k_c |l_c|² n_a² n_b² [Pa]: the affine change of σ_aa per unit
    compressive strain along b."""
    c = sim.contacts()
    if len(c["i"]) == 0:
        return np.zeros((3, 3))
    k = contact_stiffness(sim)
    l2 = np.einsum("ka,ka->k", c["branch"], c["branch"])
    n2 = c["branch"] * c["branch"] / l2[:, None]
    return outer_sum(n2 * (k * l2)[:, None], n2) / sim.volume


def _targets(stress) -> np.ndarray:
    t = np.array([np.nan if s is None else s for s in stress], dtype=float)
    if t.shape != (3,):
        raise ValueError(f"stress: = {stress!r} must give three principal stresses (None = "
                         "axis held at fixed strain)")
    ok = np.isnan(t) | (np.isfinite(t) & (t > 0))
    if not ok.all() or np.isnan(t).all():
        raise ValueError(f"stress: = {stress!r} needs at least one controlled axis, each a "
                         "finite compressive stress > 0 [Pa]")
    return t


def _rate_cap(sim: Simulation, max_strain_rate: float | None) -> float:
    if max_strain_rate is not None:
        if not (isinstance(max_strain_rate, int | float) and np.isfinite(max_strain_rate)
                and max_strain_rate > 0):
            raise ValueError(f"max_strain_rate: = {max_strain_rate!r} must be a rate > 0 [1/s]")
        return float(max_strain_rate)
    tc = sim.min_contact_time()
    if tc is None:
        raise ValueError("max_strain_rate: needed, the scene has no contact law")
    return STRAIN_PER_CONTACT_TIME / tc


def servo_stress(
    sim: Simulation,
    stress: Sequence[float | None],
    *,
    tolerance: float = 1e-3,
    settle: int = 3,
    max_steps: int = 200_000,
    max_strain_rate: float | None = None,
) -> ServoReport:
    """Drives the principal stresses (σ_xx, σ_yy, σ_zz) [Pa] to ``stress`` (compression
    positive; None leaves that axis at fixed strain) by servoing a diagonal strain rate.

    Stops when the relative error max_a |σ_aa − σ*_aa| / max_a σ*_aa stays below ``tolerance``
    for ``settle`` chunks in a row, or after ``max_steps``. The box is left at rest (L = 0)."""
    return _servo(sim, _targets(stress), isotropic=False, tolerance=tolerance, settle=settle,
                  max_steps=max_steps, max_strain_rate=max_strain_rate)


def servo_pressure(sim: Simulation, pressure: float, *, tolerance: float = 1e-3,
                   settle: int = 3, max_steps: int = 200_000,
                   max_strain_rate: float | None = None) -> ServoReport:
    """Drives the pressure to ``pressure`` [Pa] by the same strain rate on the three axes: the
    isotropic Newton step Δε_v = (P − P*)/B_aff with B_aff = (1/9) Σ_ab K_ab. The error is
    |P − P*|/P*; other settings as for :func:`servo_stress`."""
    if not (isinstance(pressure, int | float) and np.isfinite(pressure) and pressure > 0):
        raise ValueError(f"pressure: = {pressure!r} must be a finite pressure > 0 [Pa]")
    return _servo(sim, np.full(3, float(pressure)), isotropic=True, tolerance=tolerance,
                  settle=settle, max_steps=max_steps, max_strain_rate=max_strain_rate)


def _servo(sim: Simulation, target: np.ndarray, *, isotropic: bool, tolerance: float,
           settle: int, max_steps: int, max_strain_rate: float | None) -> ServoReport:
    if not (isinstance(tolerance, int | float) and 0 < tolerance < 1):
        raise ValueError(f"tolerance: = {tolerance!r} must lie in (0, 1)")
    for name, v in (("settle", settle), ("max_steps", max_steps)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name}: = {v!r} must be an integer >= 1")
    if sim.box is None:
        raise ValueError("sim: stress control needs a periodic box")
    cap = _rate_cap(sim, max_strain_rate)
    controlled = ~np.isnan(target)
    scale = float(np.max(target[controlled]))
    rows = []
    steps = 0
    passes = 0
    try:
        while True:
            m = measure(sim)
            sigma = np.diag(np.array(m.stress))
            if isotropic:
                excess = np.full(3, m.pressure - target[0])
            else:
                excess = np.where(controlled, sigma - target, 0.0)
            error = float(np.max(np.abs(excess[controlled])) / scale)
            passes = passes + 1 if error < tolerance else 0
            if passes >= settle or steps >= max_steps:
                sim.velocity_gradient = np.zeros((3, 3))
                return ServoReport(passes >= settle, error, steps, m, pl.DataFrame(rows))
            strain, chunk = _newton_step(sim, excess, controlled, isotropic, cap)
            chunk = min(chunk, max_steps - steps)
            rate = strain / (chunk * sim.dt)
            peak = float(np.max(np.abs(rate)))
            if peak > cap:
                rate *= cap / peak
            rows.append({"step": sim.step, "volume_fraction": m.volume_fraction,
                         "pressure": m.pressure, "stress_xx": sigma[0], "stress_yy": sigma[1],
                         "stress_zz": sigma[2], "error": error, "rate_xx": rate[0],
                         "rate_yy": rate[1], "rate_zz": rate[2], "chunk": chunk})
            sim.velocity_gradient = np.diag(rate)
            sim.run(chunk)
            steps += chunk
    finally:
        sim.velocity_gradient = np.zeros((3, 3))


def _newton_step(sim: Simulation, excess: np.ndarray, controlled: np.ndarray,
                 isotropic: bool, cap: float) -> tuple[np.ndarray, int]:
    """Box strain (extension positive) that removes ``excess`` = σ − σ* under the affine
    stiffness, and the steps to apply it in (a shear-wave crossing of the box)."""
    k = affine_stiffness(sim)
    shear = 0.5 * (k[0, 0] - k[0, 1])
    strain = np.zeros(3)
    if shear <= 0:
        # No contact network: move at the capped rate, 100 steps at a time.
        strain[controlled] = np.sign(excess[controlled]) * cap * sim.dt * 100
        return strain, 100
    if isotropic:
        strain[:] = 3.0 * excess[0] / float(np.sum(k))
    else:
        sub = np.ix_(controlled, controlled)
        strain[controlled] = solve(k[sub], excess[controlled])
    density = float(np.sum(sim.mass)) / sim.volume
    crossing = sim.volume ** (1.0 / 3.0) * np.sqrt(density / shear)
    return strain, max(1, int(round(crossing / sim.dt)))
