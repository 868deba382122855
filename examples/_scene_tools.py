"""What the scene scripts of chapters 2-4 share: recording a run, measuring a contact from the
record, the standard checks of a two-sphere collision and of a two-body spring against
:mod:`graindem.analytic`, the thesis's Appendix A integration loop, the four-panel figure and
the check table.

A check is ``name -> (value, reference, tolerance, passed)`` with
``passed = |value − reference| <= tolerance``; an error measure has reference 0.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import graindem
from graindem import analytic

Check = tuple[float, float, float, bool]
DEFAULT_OUT = Path("out/examples")


# ---- recording -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Record:
    """A run sampled at chosen steps from t = 0: ``position``, ``velocity``, ``force``
    (T, N, 3), ``kinetic`` (translational + rotational) and ``potential`` (contact springs and
    bonds) energies (T,), all in the simulation's SI units."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    force: np.ndarray
    kinetic: np.ndarray
    potential: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.kinetic + self.potential


def sample_steps(steps: int, every: int = 1, dense=()) -> np.ndarray:
    """Step indices 0, every, 2·every, ..., steps, plus every step of each ``(first, last)``
    window of ``dense`` (clipped to [0, steps])."""
    if steps < 0 or every < 1:
        raise ValueError(f"steps: = {steps}, every: = {every} must be >= 0 and >= 1")
    parts = [np.arange(0, steps + 1, every), [steps]]
    parts += [np.arange(max(a, 0), min(b, steps) + 1) for a, b in dense]
    return np.unique(np.concatenate(parts).astype(int))


def record(sim: graindem.Simulation, steps: int, every: int = 1, dense=()) -> Record:
    """Runs ``steps`` steps of ``sim`` and samples its state at the steps of
    :func:`sample_steps` (``dense`` windows are sampled at every step: a contact, say, while
    free flight is sampled every ``every`` steps); t = n Δt counts the steps exactly. The force
    is that of the last evaluation (with velocity Verlet its dashpot part saw the mid-step
    velocity)."""
    t, x, v, f, ek, ep = [], [], [], [], [], []
    first, dt = sim.step, sim.dt
    for n in sample_steps(steps, every, dense):
        sim.run(int(first + n - sim.step))
        e = sim.energies()
        t.append(n * dt)
        x.append(sim.position)
        v.append(sim.velocity)
        f.append(sim.force)
        ek.append(e["kinetic_translational"] + e["kinetic_rotational"])
        ep.append(e["elastic_normal"] + e["elastic_tangential"] + e["bonded"])
    return Record(np.array(t), np.array(x), np.array(v), np.array(f), np.array(ek),
                  np.array(ep))


def steps_for(total_time: float, dt: float) -> int:
    """The thesis's Nt = ceil(t_f/Δt), guarded against t_f/Δt landing a rounding error above an
    integer."""
    return math.ceil(total_time / dt * (1 - 1e-12))


# ---- measuring a record --------------------------------------------------------------------------


def overlap(rec: Record, radius, i: int = 0, j: int = 1) -> np.ndarray:
    """δ = R_i + R_j − |x_i − x_j| (eq. 3.2) along the record."""
    return radius[i] + radius[j] - np.linalg.norm(rec.position[:, i] - rec.position[:, j], axis=1)


def contact_interval(t: np.ndarray, delta: np.ndarray) -> tuple[float, float]:
    """Start and end of the first contact, the zero crossings of δ(t) interpolated linearly
    between samples. Before contact the motion is free flight, so the start crossing is exact;
    at the end the error is |δ̈| Δt²/(8 |δ̇|), negligible next to the integration error."""
    inside = np.flatnonzero(delta > 0)
    if len(inside) == 0:
        raise ValueError("delta: the record has no contact")
    a = inside[0]
    b = a + np.flatnonzero(delta[a:] <= 0)[0]

    def crossing(k: int) -> float:
        return t[k - 1] + (t[k] - t[k - 1]) * delta[k - 1] / (delta[k - 1] - delta[k])

    return crossing(a), crossing(b)


def normal_speed(rec: Record, k: int, i: int = 0, j: int = 1) -> float:
    """−(v_i − v_j)·n at sample k, n = (x_i − x_j)/|x_i − x_j|: the approach speed."""
    d = rec.position[k, i] - rec.position[k, j]
    return float(-(rec.velocity[k, i] - rec.velocity[k, j]) @ d / np.linalg.norm(d))


def crossings(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Times where y changes sign, interpolated linearly between samples."""
    k = np.flatnonzero(np.sign(y[1:]) != np.sign(y[:-1]))
    return t[k] + (t[k + 1] - t[k]) * y[k] / (y[k] - y[k + 1])


def roundoff_floor(rec: Record, dt: float) -> float:
    """Accumulated rounding of x ← x + Δt v over the run, counted as one ulp of the largest |x|
    per step (the rounding is at most half an ulp) [length]."""
    steps = round(rec.t[-1] / dt)
    return steps * np.finfo(float).eps * float(np.max(np.abs(rec.position)))


def relative_position_error(rec: Record, exact) -> np.ndarray:
    """max_t |x − x_exact|/|x_exact| per body and component (T, N, 3) → (N, 3), as the thesis's
    "highest relative error" (§4.2); components that stay at 0 give 0."""
    ref = np.abs(exact.position)
    diff = np.abs(rec.position - exact.position)
    return np.max(np.where(ref > 0, diff / np.where(ref > 0, ref, 1.0), 0.0), axis=0)


# ---- two-sphere collisions (chapters 3, 4) -------------------------------------------------------


@dataclass(frozen=True)
class CollisionRun:
    """A recorded two-sphere linear collision, its closed form and the standard checks."""

    sim: graindem.Simulation
    rec: Record
    exact: analytic.Collision
    checks: dict[str, Check]


def collision_run(
    position, velocity, radius, material: graindem.Material, dt: float, total_time: float, *,
    mass=None, units: graindem.UnitSystem = graindem.THESIS, every: int = 1,
) -> CollisionRun:
    """Two spheres under the linear law (eq. 3.3) of ``material``, run for Nt = ceil(t_f/Δt)
    steps and compared with :func:`graindem.analytic.linear_collision`. The run is sampled
    every ``every`` steps and at every step within two steps of the start and of the end of the
    contact (found from the closed form), where :func:`contact_interval` interpolates."""
    sim = graindem.Simulation(
        radius=radius, position=position, velocity=velocity, materials=[material],
        mass=mass, law="linear", dt=dt, units=units, threads=1)
    masses = sim.mass
    k, gamma = material.stiffness, material.damping
    planned = analytic.linear_collision(position, velocity, masses, radius, k, gamma, [0.0])
    ends = (planned.contact_start / dt, planned.contact_end / dt)
    rec = record(sim, steps_for(total_time, dt), every,
                 [(math.floor(n) - 2, math.ceil(n) + 2) for n in ends])
    exact = analytic.linear_collision(position, velocity, masses, radius, k, gamma, rec.t)
    checks = collision_checks(rec, exact, radius, masses, k, gamma, dt)
    return CollisionRun(sim, rec, exact, checks)


def collision_checks(
    rec: Record, exact: analytic.Collision, radius, mass, stiffness: float, damping: float,
    dt: float,
) -> dict[str, Check]:
    """Contact start, duration (eq. 3.4), restitution (eq. 3.5), positions and energy of a
    recorded linear collision against its closed form, within the leading-order bounds of
    :func:`graindem.analytic.verlet_collision_error` (velocity Verlet: second order undamped,
    first order with the mid-step dashpot)."""
    m1, m2 = (float(m) for m in mass)
    m_ij = analytic.reduced_mass(m1, m2)
    v_n = exact.approach_speed
    bounds = analytic.verlet_collision_error(v_n, stiffness, damping, m_ij, dt)
    delta = overlap(rec, radius)
    start, end = contact_interval(rec.t, delta)
    floor = roundoff_floor(rec, dt)
    delta_max = v_n / math.sqrt(stiffness / m_ij)
    tc = analytic.linear_contact_time(stiffness, damping, m_ij)
    e_rel = 0.5 * m_ij * v_n**2
    err = float(np.max(np.abs(rec.position - exact.position)))
    share = max(m1, m2) / (m1 + m2)
    t_after = rec.t[-1] - exact.contact_end
    energy = (np.abs(rec.total - rec.total[0]) if damping == 0
              else np.abs(rec.total - exact.total))
    return {
        # Free flight is exact up to rounding, so the interpolated start is t0 = gap/v_n up to
        # the rounding of the two positions (2 floors) over the speed, with a factor 2.
        "contact start (exact: gap/v_n)": check(start, exact.contact_start, 4 * floor / v_n),
        "contact duration vs pi/omega (3.4)": check(end - start, tc, bounds.duration),
        "restitution vs exp(-eta0 t_c) (3.5)": check(
            -normal_speed(rec, -1) / normal_speed(rec, 0),
            analytic.linear_restitution(stiffness, damping, m_ij), bounds.restitution),
        "max position error / delta_max": check(
            err / delta_max, 0.0, (share * float(bounds.separation(t_after)) + floor) / delta_max),
        ("max |E - E(0)| / E_rel" if damping == 0 else "max |E - E_exact| / E_rel"): check(
            float(np.max(energy)) / e_rel, 0.0, bounds.energy),
    }


# ---- two bodies on a spring (chapter 2) ----------------------------------------------------------


@dataclass(frozen=True)
class SpringRun:
    """A recorded two-body spring (chapter 2), its closed form and the standard checks."""

    sim: graindem.Simulation
    rec: Record
    exact: analytic.TwoBodyMotion
    checks: dict[str, Check]


def spring_run(
    position, velocity, mass, stiffness: float, rest_length: float, damping: float, dt: float,
    total_time: float,
) -> SpringRun:
    """Two bodies joined by a :class:`graindem.Bond` (no contact law, dimensionless SI), run
    for Nt = ceil(t_f/Δt) steps, recorded at every step and compared with
    :func:`graindem.analytic.spring_pair`."""
    sim = graindem.Simulation(
        radius=[0.5, 0.5], position=position, velocity=velocity, mass=mass, law=None,
        materials=[graindem.Material("point", density=1.0)], units=graindem.SI, dt=dt,
        bonds=[graindem.Bond(0, 1, stiffness, rest_length, damping)], threads=1)
    rec = record(sim, steps_for(total_time, dt))
    exact = analytic.spring_pair(position, velocity, mass, stiffness, rest_length, damping, rec.t)
    checks = spring_checks(rec, exact, mass, stiffness, rest_length, damping, dt)
    return SpringRun(sim, rec, exact, checks)


def spring_checks(
    rec: Record, exact: analytic.TwoBodyMotion, mass, stiffness: float, rest_length: float,
    damping: float, dt: float,
) -> dict[str, Check]:
    """Positions, force, energy and frequency of a recorded spring pair against its closed form,
    within the leading-order error of velocity Verlet
    (:func:`graindem.analytic.verlet_position_error`: second order undamped, first order with
    the mid-step dashpot)."""
    m1, m2 = (float(m) for m in mass)
    mu = analytic.reduced_mass(m1, m2)
    w0, eta = math.sqrt(stiffness / mu), damping / (2.0 * mu)
    w = math.sqrt(w0 * w0 - eta * eta)
    d = rec.position[0, 0] - rec.position[0, 1]
    u0 = float(np.linalg.norm(d)) - rest_length
    du0 = float((rec.velocity[0, 0] - rec.velocity[0, 1]) @ d) / float(np.linalg.norm(d))
    amplitude = math.hypot(u0, (du0 + eta * u0) / w)
    e_osc = 0.5 * mu * du0 * du0 + 0.5 * stiffness * u0 * u0
    ds = analytic.verlet_position_error(amplitude, w0, dt, rec.t[-1], eta)
    share = max(m1, m2) / (m1 + m2)
    floor = roundoff_floor(rec, dt)
    # Force: k Δs from the separation, and with a dashpot γ (ω₀ Δs + ½Δt ω₀² A) from the speed
    # error and the mid-step velocity the dashpot sees.
    f_tol = stiffness * ds + damping * (w0 * ds + 0.5 * dt * w0 * w0 * amplitude)
    energy = (np.abs(rec.total - rec.total[0]) if damping == 0
              else np.abs(rec.total - exact.total))
    # Energy: the shadow-energy fluctuation (ω₀Δt)²/4, and with a dashpot 2Δs/A + 2Δu̇/(ω₀A)
    # from the separation and speed errors (E_osc ≤ ½ k A²).
    e_tol = analytic.verlet_energy_error(w0, dt) * 0.5 * stiffness * amplitude**2 / e_osc
    if damping:
        e_tol += 4.0 * ds / amplitude * 0.5 * stiffness * amplitude**2 / e_osc
    u = np.linalg.norm(rec.position[:, 0] - rec.position[:, 1], axis=1) - rest_length
    zeros = crossings(rec.t, u)
    checks = {
        "max position error / amplitude": check(
            float(np.max(np.abs(rec.position - exact.position))) / amplitude, 0.0,
            (share * ds + floor) / amplitude),
        "max force error / (k amplitude)": check(
            float(np.max(np.abs(rec.force - exact.force))) / (stiffness * amplitude), 0.0,
            f_tol / (stiffness * amplitude)),
        ("max |E - E(0)| / E_osc" if damping == 0 else "max |E - E_exact| / E_osc"): check(
            float(np.max(energy)) / e_osc, 0.0, e_tol),
    }
    if len(zeros) >= 2:
        span = zeros[-1] - zeros[0]
        measured = math.pi * (len(zeros) - 1) / span
        # Verlet's ω(ω₀Δt)²/24 and the dashpot's ηΔt(ω₀² − 2η²)/(2ω), doubled; each
        # interpolated zero of a damped oscillation is off by ηΔt²/4.
        tol = 2.0 * (w * (w0 * dt) ** 2 / 24.0 + eta * dt * abs(w0 * w0 - 2 * eta * eta) / (2 * w))
        tol += measured * 2.0 * (eta * dt * dt / 4.0) / span
        checks["frequency from zero crossings"] = check(measured, w, tol)
    return checks


# ---- the thesis's own integration loop (Appendix A.3, A.4) ---------------------------------------


def thesis_script_collision(
    x0: np.ndarray, v0: np.ndarray, mass: float, radius: tuple[float, float], stiffness: float,
    damping: float, dt: float, steps: int, *, verlet: bool,
) -> np.ndarray:
    """Positions (steps+1, 2) of the thesis's MATLAB loop for a 1D collision, transcribed from
    Appendix A.3.1/A.4.1 (``verlet``: position Verlet x_{n+1} = 2x_n − x_{n−1} + Δt² a_n in
    contact, central-difference velocity) or A.3.3 (the "classical laws of motion" used with a
    dashpot: x_{n+1} = x_n + Δt v_n + ½Δt² a_n, v_{n+1} = v_n + Δt a_n, with a_n from x_n, v_n).
    Free flight outside contact in both. Body 1 is on the left."""
    x = np.zeros((steps + 1, 2))
    x[0] = x0
    v = np.array(v0, dtype=float)
    r = radius[0] + radius[1]
    prev = None
    for n in range(steps + 1):
        over = r - (x[n, 1] - x[n, 0])
        if over <= 0:
            nxt = x[n] + dt * v
        else:
            f = (stiffness * over + damping * (v[0] - v[1])) * np.array([-1.0, 1.0])
            a = f / mass
            if verlet and prev is not None:
                nxt = 2 * x[n] - prev + dt * dt * a
                v = (nxt - prev) / (2 * dt)
            else:
                nxt = x[n] + dt * v + 0.5 * dt * dt * a
                v = v + dt * a
        if n < steps:
            prev = x[n].copy()
            x[n + 1] = nxt
    return x


def thesis_comparison(
    rec: Record, direction, mass: float, radius: tuple[float, float], stiffness: float,
    damping: float, dt: float,
) -> np.ndarray:
    """The thesis's "highest relative error script vs code" of §4.2, per body, rebuilt with
    this engine in place of the MSM code: the Appendix A loop (:func:`thesis_script_collision`,
    Verlet undamped, the "classical laws of motion" with a dashpot as Appendix A.3 prescribes)
    run along the line of motion ``direction`` (a unit vector; in 2D the scripts' coordinate is
    |x|, the distance along the diagonal), compared with the engine's record one step earlier:
    max_n |r_script(t_{n+1}) − r_code(t_n)|/|r_script(t_{n+1})|."""
    if not np.allclose(np.diff(rec.t), dt, rtol=1e-9, atol=0.0):
        raise ValueError("rec: the comparison needs a record of every step")
    u = np.asarray(direction, dtype=float)
    r = rec.position @ u
    v0 = rec.velocity[0] @ u
    script = thesis_script_collision(r[0], v0, mass, radius, stiffness, damping, dt,
                                     len(rec.t) - 1, verlet=damping == 0)
    a, b = script[1:], r[:-1]
    return np.max(np.abs(a - b) / np.abs(a), axis=0)


# ---- reporting -----------------------------------------------------------------------------------


def check(value: float, reference: float, tolerance: float) -> Check:
    """``(value, reference, tolerance, |value − reference| <= tolerance)``."""
    value, reference, tolerance = float(value), float(reference), float(tolerance)
    return value, reference, tolerance, bool(abs(value - reference) <= tolerance)


def print_checks(title: str, checks: dict[str, Check], notes: tuple[str, ...] = ()) -> None:
    """A table of the checks, then free-text notes."""
    width = max(len(k) for k in checks)
    print(f"\n{title}")
    print(f"{'check':<{width}}  {'value':>13}  {'reference':>13}  {'tolerance':>10}  ok")
    for name, (value, ref, tol, ok) in checks.items():
        print(f"{name:<{width}}  {value:13.6e}  {ref:13.6e}  {tol:10.3e}  {'yes' if ok else 'NO'}")
    for note in notes:
        print(f"  - {note}")


@dataclass(frozen=True)
class Curve:
    """One line of the figure: samples of a (T,) quantity against ``t``."""

    t: np.ndarray
    y: np.ndarray
    label: str
    style: str = "-"


def plot_panels(path: Path, title: str, panels: dict[str, list[Curve]],
                xlabel: str = "time") -> Path:
    """Writes a PNG (Agg canvas) with one panel per entry of ``panels`` (position, velocity,
    force, energy against time), stacked and sharing the abscissa."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(8, 2.4 * len(panels)))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    for ax, (ylabel, curves) in zip(axes, panels.items(), strict=True):
        for c in curves:
            ax.plot(c.t, c.y, c.style, label=c.label, lw=1.2)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel(xlabel)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def standard_panels(
    rec: Record, names: tuple[str, ...], components: tuple[int, ...] = (0,), exact=None, *,
    time_unit: float = 1.0, si: bool = False, displacement: bool = False,
) -> dict[str, list[Curve]]:
    """Position (or, with ``displacement``, position minus its initial value), velocity and
    force components of each body, and the energies, from the record and, dashed, from the
    closed form ``exact`` (an object with t, position, velocity, force, total as in
    :mod:`graindem.analytic`; a missing ``force`` is skipped). ``si`` adds units to the
    labels."""
    axis = "xyz"
    ts = rec.t / time_unit
    unit = dict(zip(("position", "velocity", "force", "energy"),
                    (" [m]", " [m/s]", " [N]", " [J]") if si else ("",) * 4, strict=True))
    keys = {"position": ("position − initial" if displacement else "position") + unit["position"],
            "velocity": "velocity" + unit["velocity"], "force": "force" + unit["force"]}
    panels: dict[str, list[Curve]] = {label: [] for label in keys.values()}
    for key, label in keys.items():
        data = getattr(rec, key)
        ref = None if exact is None else getattr(exact, key, None)
        for b, name in enumerate(names):
            for c in components:
                origin = data[0, b, c] if key == "position" and displacement else 0.0
                curve = f"{axis[c]} {name}"
                panels[label].append(Curve(ts, data[:, b, c] - origin, curve))
                if ref is not None:
                    panels[label].append(Curve(exact.t / time_unit, ref[:, b, c] - origin,
                                               f"{curve} exact", "k--"))
    energy = [Curve(ts, rec.kinetic, "kinetic"), Curve(ts, rec.potential, "potential"),
              Curve(ts, rec.total, "total")]
    if exact is not None:
        energy.append(Curve(exact.t / time_unit, exact.total, "total exact", "k--"))
    panels["energy" + unit["energy"]] = energy
    return panels


def cli(main: Callable[[Path], dict[str, Check]]) -> None:
    """``python <script> [--out DIR]``: runs ``main`` and exits 1 if a check failed."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"output directory (default {DEFAULT_OUT})")
    args = parser.parse_args()
    checks = main(args.out)
    sys.exit(0 if all(c[3] for c in checks.values()) else 1)
