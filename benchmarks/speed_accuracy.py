"""Speed against accuracy of the three integrators, Δt = t_c/10 … t_c/200.

For each integrator and Δt/t_c in :data:`FRACTIONS`, four errors against an exact answer, each
with the wall time of the run that produced it (one thread):

- **linear collision**: two spheres of Table 5.1 glass (r = 1 mm, k = 1e8 N/m, γ = 1 kg/s,
  e = 0.928) head-on at 1 m/s: restitution and contact time against eqs. 3.4–3.5
  (:mod:`graindem.analytic`). e is the separation speed after the contact over the approach
  speed; the contact time is read off the free flight after it, extrapolated back to touching,
  t_end = t − (s − 2r)/ṡ (exact in free flight), minus the exact start t₀ = gap/v. Where the
  contact starts within a step matters (the dashpot force jumps at first touch), so each point
  is run with the start at φ = (j + ½)/8 of a step, j = 0…7; the table gives the mean error
  over φ (the bias a packing of many collisions sees) and the largest |error| of the eight (the
  spread, which bounds every collision); the chart and its Pareto fronts use the spread, since
  the mean can cancel by luck at a coarse Δt;
- **Hertz collision**: Table 5.2 glass without dashpot, head-on at 1 m/s: the contact time
  against eq. 3.9 with C = 3.2181 (``graindem.analytic.HERTZ_DURATION_CONSTANT``) and the
  restitution against 1, the same way;
- **energy drift**: a frictionless undamped linear packing (N spheres, W = 3, ν = 0.70,
  relaxed) given random velocities of kinetic energy E_k0 = :data:`AGITATION` × its elastic
  energy, so that weak contacts open and close: max |E(t) − E(0)| / E_k0 over
  :data:`DRIFT_CONTACTS` t_c, E sampled every t_c. E is conserved exactly by the equations of
  motion;
- **bulk modulus**: B of the same packing (Table 5.1 glass, its dashpot) by the dynamic probe
  (:func:`graindem.protocols.probe.probe`, isotropic, amplitude 1e-6, its default relaxation
  criteria) against the linear-response B (:func:`~graindem.protocols.linear_response.
  elastic_tensor`), the Δt → 0 limit of the probe: the relaxed state does not depend on Δt, so
  the error measures what the relaxation leaves and the cost is what Δt sets.

t_c is the contact time of the scene: eqs. 3.4 and 3.9 for the collisions, the engine's
shortest contact time (lightest pair) for the packing. Wall time, on a machine shared with other
work: for the collisions the fastest of the 3 × 8 runs per t_c simulated (a two-sphere run costs
the engine's per-step overhead, so this is proportional to steps per t_c); for the drift, the
fastest run of one t_c, the three integrators advancing in turn; for the probe, the whole probe
(its simulated time is set by the relaxation, not by Δt), the least robust of the three.

Usage::

    python benchmarks/speed_accuracy.py [--n 256] [--seed 1]

Writes the ``speed-accuracy`` section of BENCHMARKS.md and ``docs/figures/speed_accuracy.png``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graindem import GLASS, LINEAR_GLASS, Material, Simulation
from graindem.analytic import (
    hertz_contact_time,
    hertz_stiffness,
    linear_contact_time,
    linear_restitution,
    reduced_mass,
)
from graindem.materials import effective_modulus
from graindem.protocols.fire import minimize
from graindem.protocols.linear_response import elastic_tensor
from graindem.protocols.probe import probe, stiffness_scale

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
from _packings import packing  # noqa: E402

INTEGRATORS = ("velocity_verlet", "velocity_verlet_predicted", "symplectic_euler")
FRACTIONS = (10, 20, 50, 100, 200)
"""Δt = t_c / f for these f."""
RADIUS = 1e-3
SPEED = 1.0
PHASES = 8
REPEATS = 3
"""Each collision run is repeated; its wall time is the fastest (the machine is shared)."""
AGITATION = 0.1
DRIFT_CONTACTS = 100
AMPLITUDE = 1e-6
FIGURE = HERE.parent / "docs" / "figures" / "speed_accuracy.png"
HERTZ_GLASS = GLASS.replace(name="glass (Table 5.2), undamped", hertz_viscosity=0.0)


@dataclass(frozen=True)
class Collision:
    """Mean (bias) and largest |relative error| over the start phases, wall seconds per t_c."""

    restitution: float
    restitution_spread: float
    duration: float
    duration_spread: float
    wall_per_contact: float


def collision(law: str, integrator: str, fraction: int) -> Collision:
    """Head-on collision of two equal spheres at :data:`SPEED`, Δt = t_c/``fraction``, the
    contact starting at φ = (j + ½)/:data:`PHASES` of the third step; wall time: the fastest
    of the :data:`REPEATS` × :data:`PHASES` runs."""
    mat = LINEAR_GLASS if law == "linear" else HERTZ_GLASS
    m_ij = reduced_mass(*[mat.density * 4.0 / 3.0 * math.pi * RADIUS**3] * 2)
    if law == "linear":
        t_c = linear_contact_time(mat.stiffness, mat.damping, m_ij)
        e = linear_restitution(mat.stiffness, mat.damping, m_ij)
    else:
        k_h = hertz_stiffness(effective_modulus(mat, mat), RADIUS, RADIUS)
        t_c, e = hertz_contact_time(k_h, m_ij, SPEED), 1.0
    dt = t_c / fraction
    steps = 2 + math.ceil(1.5 * fraction) + 2  # contact within [2Δt, 3Δt + t_c]; then flight
    err_e, err_t, wall = [], [], math.inf
    for j in range(PHASES):
        t0 = (2.0 + (j + 0.5) / PHASES) * dt
        for _ in range(REPEATS):
            sim = Simulation(radius=[RADIUS] * 2,
                             position=[[0.0, 0.0, 0.0], [2.0 * RADIUS + SPEED * t0, 0.0, 0.0]],
                             velocity=[[0.5 * SPEED, 0.0, 0.0], [-0.5 * SPEED, 0.0, 0.0]],
                             materials=[mat], law=law, dt=dt, integrator=integrator, threads=1)
            start = time.perf_counter()
            sim.run(steps)
            wall = min(wall, time.perf_counter() - start)
        d = sim.position[1] - sim.position[0]
        s = float(np.linalg.norm(d))
        rate = float((sim.velocity[1] - sim.velocity[0]) @ d) / s
        err_e.append(rate / SPEED / e - 1.0)
        err_t.append((steps * dt - (s - 2.0 * RADIUS) / rate - t0) / t_c - 1.0)
    return Collision(float(np.mean(err_e)), float(np.max(np.abs(err_e))),
                     float(np.mean(err_t)), float(np.max(np.abs(err_t))),
                     wall / (steps * dt / t_c))


def relaxed_packing(n: int, seed: int) -> Simulation:
    """Table 5.1 glass, frictionless, ν = 0.70, FIRE-relaxed to 1e-9 of the mean contact force
    (``tests/_packings.py``)."""
    sim = packing(n, seed, fraction_max=0.70)
    minimize(sim, ftol=1e-9)
    return sim


def _copy(relaxed: Simulation, material: Material, integrator: str, fraction: int,
          velocity=None) -> tuple[Simulation, float]:
    """The relaxed packing with ``material``, stepped at t_c/``fraction``; and t_c."""
    kw = dict(radius=relaxed.radius, position=relaxed.position, box=relaxed.box,
              materials=[material], law="linear", integrator=integrator, threads=1,
              velocity=velocity)
    t_c = Simulation(dt=1e-12, **kw).stability_limit()["contact_time"]
    return Simulation(dt=t_c / fraction, **kw), t_c


def energy_drift(relaxed: Simulation, fraction: int,
                 seed: int = 0) -> dict[str, tuple[float, float]]:
    """Per integrator: (max |E(t) − E(0)| / E_k0 over :data:`DRIFT_CONTACTS` t_c, wall seconds
    per t_c). The three simulations advance in turn, one t_c each, so that a change of the
    machine's load falls on all of them; the wall time is the fastest of their runs of one
    t_c."""
    undamped = LINEAR_GLASS.replace(name="glass (Table 5.1), undamped", damping=0.0)
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(relaxed.n, 3))
    m = relaxed.mass
    v -= (m[:, None] * v).sum(0) / m.sum()
    elastic = relaxed.energies()["elastic_normal"]
    v *= math.sqrt(2.0 * AGITATION * elastic / float(m @ np.sum(v * v, axis=1)))
    sims = {name: _copy(relaxed, undamped, name, fraction, velocity=v)[0] for name in INTEGRATORS}
    e0 = {name: sim.energies() for name, sim in sims.items()}
    worst = dict.fromkeys(INTEGRATORS, 0.0)
    wall = dict.fromkeys(INTEGRATORS, math.inf)
    for _ in range(DRIFT_CONTACTS):
        for name, sim in sims.items():
            start = time.perf_counter()
            sim.run(fraction)
            wall[name] = min(wall[name], time.perf_counter() - start)
            change = abs(sim.energies()["total"] - e0[name]["total"])
            worst[name] = max(worst[name], change / e0[name]["kinetic_translational"])
    return {name: (worst[name], wall[name]) for name in INTEGRATORS}


def bulk_modulus(relaxed: Simulation, integrator: str, fraction: int,
                 reference: float) -> tuple[float, float, float, int]:
    """(B/B_ref − 1, wall seconds of the probe, B*, its steps) of the dynamic probe at
    t_c/``fraction``."""
    sim, _ = _copy(relaxed, LINEAR_GLASS, integrator, fraction)
    start = time.perf_counter()
    res = probe(sim, AMPLITUDE, modes=("isotropic",))
    wall = time.perf_counter() - start
    if not res.relaxed:
        raise RuntimeError(f"probe at t_c/{fraction} ({integrator}) did not relax")
    return (res.bulk_modulus / reference - 1.0, wall, float(res.bulk_modulus_star),
            res.relaxation_steps)


@dataclass(frozen=True)
class Point:
    integrator: str
    fraction: int
    linear: Collision
    hertz: Collision
    drift: float
    drift_wall: float
    bulk: float
    bulk_wall: float
    bulk_star: float
    bulk_steps: int


PANELS = (
    ("linear collision: restitution", lambda p: p.linear.restitution_spread,
     lambda p: p.linear.wall_per_contact, "wall s per t_c (two spheres)"),
    ("linear collision: contact time", lambda p: p.linear.duration_spread,
     lambda p: p.linear.wall_per_contact, "wall s per t_c (two spheres)"),
    ("Hertz collision: contact time", lambda p: p.hertz.duration_spread,
     lambda p: p.hertz.wall_per_contact, "wall s per t_c (two spheres)"),
    ("Hertz collision: restitution", lambda p: p.hertz.restitution_spread,
     lambda p: p.hertz.wall_per_contact, "wall s per t_c (two spheres)"),
    ("packing: energy drift / E_k0", lambda p: p.drift, lambda p: p.drift_wall,
     "wall s per t_c (packing)"),
    ("packing: bulk modulus (probe vs linear response)", lambda p: p.bulk,
     lambda p: p.bulk_wall, "wall s of the probe"),
)
"""The charted measures: (title, error, cost, cost label). A collision's error is its largest
|error| over the start phases (its mean can cancel by luck at a coarse Δt)."""


def pareto(costs: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in both cost and |error|, cheapest first; a
    costlier point must be more accurate by more than round-off (1e-9 relative), so that the
    identical collisions of velocity Verlet and symplectic Euler do not both count."""
    order = np.lexsort((errors, costs))
    front, best = [], math.inf
    for k in order:
        if errors[k] < best * (1.0 - 1e-9):
            front.append(k)
            best = errors[k]
    return np.array(front, dtype=int)


def figure(points: list[Point], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    marks = {"velocity_verlet": ("o", "C0", 8), "velocity_verlet_predicted": ("s", "C1", 6),
             "symplectic_euler": ("^", "C2", 4)}
    fig, axes = plt.subplots(2, 3, figsize=(14, 8.5))
    for panel, (ax, (title, err, cost, xlabel)) in enumerate(zip(axes.ravel(), PANELS,
                                                                 strict=True)):
        e = np.array([max(abs(err(p)), 1e-16) for p in points])
        c = np.array([cost(p) for p in points])
        front = pareto(c, e)
        ax.plot(c[front], e[front], "-", color="k", lw=1, zorder=1, label="Pareto front")
        ax.scatter(c[front], e[front], s=160, facecolors="none", edgecolors="k", zorder=2)
        for name, (marker, color, size) in marks.items():
            sel = [k for k, p in enumerate(points) if p.integrator == name]
            ax.plot(c[sel], e[sel], marker, color=color, ms=size, ls="", label=name, zorder=3)
            for k in sel:
                ax.annotate(f"1/{points[k].fraction}", (c[k], e[k]), fontsize=6,
                            xytext=(4, 3), textcoords="offset points", color=color)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel("largest |relative error| over start phases" if panel < 4 else
                      "|relative error|", fontsize=8)
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Speed against accuracy, Δt = t_c/10 … t_c/200 (labels: Δt/t_c)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table(points: list[Point]) -> str:
    out = ["| integrator | Δt/t_c | linear e: bias (spread) | linear t_c: bias (spread) "
           "| Hertz t_c: bias (spread) | Hertz e: bias (spread) | energy drift / E_k0 "
           "| B/B_LR − 1 | B* | two spheres µs/t_c | packing ms/t_c | probe s (steps) |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in points:
        out.append(
            f"| `{p.integrator}` | 1/{p.fraction} "
            f"| {p.linear.restitution:+.2e} ({p.linear.restitution_spread:.1e}) "
            f"| {p.linear.duration:+.2e} ({p.linear.duration_spread:.1e}) "
            f"| {p.hertz.duration:+.2e} ({p.hertz.duration_spread:.1e}) "
            f"| {p.hertz.restitution:+.2e} ({p.hertz.restitution_spread:.1e}) "
            f"| {p.drift:.2e} | {p.bulk:+.2e} | {p.bulk_star:.5f} "
            f"| {1e6 * p.linear.wall_per_contact:.0f} | {1e3 * p.drift_wall:.2f} "
            f"| {p.bulk_wall:.2f} ({p.bulk_steps}) |")
    return "\n".join(out)


def fronts(points: list[Point]) -> str:
    """One line per panel: the points on its Pareto front."""
    lines = []
    for title, err, cost, _ in PANELS:
        e = np.array([abs(err(p)) for p in points])
        c = np.array([cost(p) for p in points])
        names = [f"`{points[k].integrator}` 1/{points[k].fraction}" for k in pareto(c, e)]
        lines.append(f"- {title}: {', '.join(names)}")
    return "\n".join(lines)


def advice(points: list[Point]) -> str:
    def at(integrator: str, fraction: int) -> Point:
        return next(p for p in points if p.integrator == integrator and p.fraction == fraction)

    vv, pr, se = (at(name, 50) for name in INTEGRATORS)
    vv2, pr2 = at("velocity_verlet", 200), at("velocity_verlet_predicted", 200)
    cost = np.median([at("velocity_verlet_predicted", f).drift_wall
                      / at("velocity_verlet", f).drift_wall for f in FRACTIONS])
    # Velocity Verlet's restitution error is first order: the Δt at which it would match the
    # predicted variant's error at t_c/200.
    needed = 200 * vv2.linear.restitution_spread / pr2.linear.restitution_spread
    bulk = [abs(p.bulk) for p in points]
    return (
        "**What to pick.** Velocity Verlet at the suggested Δt = t_c/50: every linear "
        f"collision's restitution is then within {vv.linear.restitution_spread:.1e} and its "
        f"duration within {vv.linear.duration_spread:.1e}, a Hertz collision's duration within "
        f"{vv.hertz.duration_spread:.1e}, and an agitated packing keeps its energy to "
        f"{vv.drift:.1e} of the kinetic energy it was given. Its dashpots see the mid-step "
        "velocity, so damped contacts are first order: from t_c/50 to t_c/200 its restitution "
        f"error falls from {vv.linear.restitution_spread:.1e} to "
        f"{vv2.linear.restitution_spread:.1e}, where `velocity_verlet_predicted` falls from "
        f"{pr.linear.restitution_spread:.1e} to {pr2.linear.restitution_spread:.1e} (second "
        f"order); velocity Verlet would need about t_c/{needed:.0f} to match that. The "
        f"prediction costs {cost - 1:+.0%} per step on the packing (median over Δt of the "
        "fastest runs) and lowers the stability limit where dashpots are strong (stability "
        "section): pick it when damped collision statistics "
        "must be converged below ~1e-4, and velocity Verlet otherwise — without dashpots the "
        "two move the spheres identically. `symplectic_euler` moves the spheres exactly as "
        "velocity Verlet does (its collisions give the same numbers, so where it sits on a "
        "collision front is timing noise) but reports the velocity half a step late: its "
        f"energy is off by {se.drift:.1e} at t_c/50 against {vv.drift:.1e}, first order; it has "
        "no use beyond comparison. For static moduli Δt only sets the cost: the probe's B "
        f"stays within {min(bulk):.0e}–{max(bulk):.0e} of the linear-response value at every "
        "Δt and integrator — the residue of the relaxation criterion, not of the integration "
        "— while its wall time grows as 1/Δt; there the largest Δt well inside the stability "
        "limit is the best choice, and linear response cheaper still "
        "(`benchmarks/speed_accuracy_probe.py`)."
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=256, help="spheres in the packing")
    ap.add_argument("--seed", type=int, default=1, help="seed of the packing")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    import report

    machine = report.machine()
    start = time.perf_counter()
    relaxed = relaxed_packing(args.n, args.seed)
    reference = elastic_tensor(relaxed)
    k_star = stiffness_scale(relaxed)
    points = []
    for f in FRACTIONS:  # integrators side by side at each Δt: load changes fall on all three
        drifts = energy_drift(relaxed, f)
        for integrator in INTEGRATORS:
            bulk = bulk_modulus(relaxed, integrator, f, reference.bulk)
            p = Point(integrator, f, collision("linear", integrator, f),
                      collision("hertz", integrator, f), *drifts[integrator], *bulk)
            points.append(p)
            print(f"{integrator:26s} 1/{f:<4d} e {p.linear.restitution:+.2e} "
                  f"t_c {p.linear.duration:+.2e} Hertz t_c {p.hertz.duration:+.2e} "
                  f"drift {p.drift:.2e} B {p.bulk:+.2e} ({p.bulk_wall:.1f} s)", flush=True)
    points.sort(key=lambda p: (INTEGRATORS.index(p.integrator), p.fraction))
    wall = time.perf_counter() - start
    figure(points, FIGURE)
    e = linear_restitution(LINEAR_GLASS.stiffness, LINEAR_GLASS.damping,
                           reduced_mass(*[LINEAR_GLASS.density * 4 / 3 * math.pi * RADIUS**3] * 2))
    body = "\n\n".join([
        "## Speed against accuracy of the integrators (`benchmarks/speed_accuracy.py`)",
        f"Machine: {machine}. One thread; wall time of the whole script {wall:.0f} s. "
        f"Collisions: two r = 1 mm spheres head-on at {SPEED:g} m/s, Table 5.1 linear glass "
        f"(e = {e:.4f}) and undamped Table 5.2 Hertz glass, each the mean (bias) and the largest "
        f"|error| (spread) over {PHASES} start phases within a step, against eqs. 3.4, 3.5, 3.9. "
        f"Packing: N = {relaxed.n}, ν = {relaxed.volume_fraction():.3f}, frictionless "
        f"Table 5.1 glass; drift: undamped, E_k0 = {AGITATION:g} E_el, over {DRIFT_CONTACTS} "
        f"t_c; B: dynamic probe (isotropic, amplitude {AMPLITUDE:g}) against linear response "
        f"B = {reference.bulk:.6e} Pa (B* = {reference.bulk / k_star:.5f}). The module "
        "docstring defines every measure.",
        table(points),
        f"![speed against accuracy](docs/figures/{FIGURE.name})",
        "Pareto fronts (cheapest first):\n\n" + fronts(points),
        advice(points),
    ])
    print(body)
    if not args.no_write:
        report.write_section("speed-accuracy", body)


if __name__ == "__main__":
    main()
