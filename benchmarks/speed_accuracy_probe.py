"""Speed and accuracy of the two routes to the elastic moduli of a packing, measured in one run.

Route 1, the dynamic probe of thesis §5.3.2: strain the relaxed box by ±δε (``deform_box_to``),
relax, read the stress change; B from isotropic compression (eq. 5.11), G_xy from pure shear
(eq. 5.12). Its answer depends on how long the relaxation runs: here a budget of force
evaluations for FIRE and for background-damped dynamics (the thesis's γ_b and the fastest γ_b of a
scan), both from the same snapshot.

Route 2, linear response (``graindem.protocols.linear_response``): one sparse solve per strain,
the limit the probe approaches as δε → 0 and the relaxation becomes exact. It is the reference
line of the figure.

Usage::

    python benchmarks/speed_accuracy_probe.py [--n 400] [--fraction 0.70] [--seed 1]

Writes ``docs/figures/speed_accuracy_probe.png`` and the tables between the markers in
``docs/linear_response.md``.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import matplotlib.pyplot as plt
import numpy as np

from graindem import BACKGROUND_DAMPING, LINEAR_GLASS, Simulation
from graindem.protocols.fire import damped_relaxation, minimize
from graindem.protocols.linear_response import elastic_tensor

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from _packings import decompress, packing  # noqa: E402

AMPLITUDE = 1e-6
STRAINS = {"B": np.eye(3) / 3, "G_xy": np.diag([0.5, -0.5, 0.0])}
FIRE_BUDGETS = [10, 20, 50, 100, 200, 400, 800, 1600]
DAMPED_BUDGETS = [100, 300, 1000, 3000, 10_000, 30_000, 100_000, 300_000]
DAMPING_SCAN = [0.1, 0.3, 1.0, 3.0, 10.0, 30.0]
MARK_BEGIN = "<!-- speed-accuracy tables: begin (written by benchmarks/speed_accuracy_probe.py) -->"
MARK_END = "<!-- speed-accuracy tables: end -->"


def modulus(name: str, stress_change: np.ndarray) -> float:
    """B = tr δσ/3 for tr δε = 1; G_xy = (δσxx − δσyy)/2 for δεxx − δεyy = 1."""
    if name == "B":
        return float(np.trace(stress_change) / 3)
    return float((stress_change[0, 0] - stress_change[1, 1]) / 2)


def strain_box(sim: Simulation, h0: np.ndarray, strain: np.ndarray, sign: float) -> None:
    """Box ← (I − sign·δ·ε) h0: compression-positive strain sign·δ·ε."""
    sim.deform_box_to((np.eye(3) - sign * AMPLITUDE * strain) @ h0)


def fire_probe(sim, state, name, budget):
    """The probe with FIRE limited to ``budget`` iterations per sign."""
    h0 = sim.box
    stresses, steps, wall = [], 0, 0.0
    for sign in (1.0, -1.0):
        sim._engine.import_state(state)
        strain_box(sim, h0, STRAINS[name], sign)
        r = minimize(sim, ftol=1e-14, max_steps=budget)
        stresses.append(sim.stress())
        steps += r.steps
        wall += r.wall_time
    sim._engine.import_state(state)
    return modulus(name, (stresses[0] - stresses[1]) / (2 * AMPLITUDE)), steps, wall


def damped_probe(sim, state, name, gamma, budgets):
    """The probe with background damping γ_b, read after each budget of steps per sign."""
    h0 = sim.box
    stresses = {b: [] for b in budgets}
    walls = {b: 0.0 for b in budgets}
    saved = sim.background_damping
    for sign in (1.0, -1.0):
        sim._engine.import_state(state)
        sim.background_damping = gamma
        strain_box(sim, h0, STRAINS[name], sign)
        done, start = 0, time.perf_counter()
        for b in budgets:
            sim.run(b - done)
            done = b
            walls[b] += time.perf_counter() - start
            stresses[b].append(sim.stress())
    sim.background_damping = saved
    sim._engine.import_state(state)
    return {b: (modulus(name, (s[0] - s[1]) / (2 * AMPLITUDE)), 2 * b, walls[b])
            for b, s in stresses.items()}


def steps_to_criterion(sim, state, ftol=1e-8):
    """Force evaluations to reach ``ftol`` after a pure-shear jump of 1e-4: FIRE and a scan of
    γ_b."""
    h0 = sim.box
    rows = []
    sim._engine.import_state(state)
    sim.deform_box_to((np.eye(3) + 1e-4 * STRAINS["G_xy"]) @ h0)
    jumped = sim._engine.export_state()
    r = minimize(sim, ftol=ftol)
    rows.append(("FIRE", r.steps, r.wall_time, r.converged))
    for gamma in DAMPING_SCAN:
        sim._engine.import_state(jumped)
        r = damped_relaxation(sim, ftol=ftol, max_steps=2_000_000, background_damping=gamma,
                              check_every=20)
        rows.append((f"damped γ_b = {gamma:g} kg/s", r.steps, r.wall_time, r.converged))
    sim._engine.import_state(state)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--fraction", type=float, default=0.70)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    plt.switch_backend("Agg")

    sim = packing(args.n, args.seed, fraction_max=0.75, material=LINEAR_GLASS)
    decompress(sim, args.fraction)
    minimize(sim, ftol=1e-12)
    state = sim._engine.export_state()
    lr = elastic_tensor(sim)
    exact = {"B": lr.bulk, "G_xy": lr.shear_xy}
    print(f"N = {sim.n}, ν = {sim.volume_fraction():.3f}, P = {sim.pressure():.4e} Pa, "
          f"rattlers {lr.removed.size}")
    print(f"linear response: B = {lr.bulk:.6e}, G_xy = {lr.shear_xy:.6e} Pa in "
          f"{lr.wall_time * 1e3:.1f} ms ({lr.iterations.sum()} CG products, 6 strains)")

    criterion_rows = steps_to_criterion(sim, state)
    fastest = min((r for r in criterion_rows[1:] if r[3]), key=lambda r: r[1])
    tuned = float(fastest[0].split("=")[1].split()[0])
    for row in criterion_rows:
        print(f"  {row[0]:28s} {row[1]:9d} steps {row[2] * 1e3:9.1f} ms converged={row[3]}")

    curves = {}
    for name in STRAINS:
        curves[("FIRE", name)] = [fire_probe(sim, state, name, b) for b in FIRE_BUDGETS]
        for gamma in sorted({BACKGROUND_DAMPING, tuned}):
            label = f"damped γ_b = {gamma:g} kg/s"
            d = damped_probe(sim, state, name, gamma, DAMPED_BUDGETS)
            curves[(label, name)] = [d[b] for b in DAMPED_BUDGETS]

    # ---- figure ------------------------------------------------------------------------------
    fig, axes = plt.subplots(2, 2, figsize=(10, 8))
    for col, name in enumerate(STRAINS):
        for (label, n2), pts in curves.items():
            if n2 != name:
                continue
            steps = [p[1] for p in pts]
            value = [p[0] for p in pts]
            wall = [p[2] for p in pts]
            err = [max(abs(v / exact[name] - 1), 1e-16) for v in value]
            axes[0, col].semilogx(steps, value, "o-", label=label)
            axes[1, col].loglog(wall, err, "o-", label=label)
        axes[0, col].axhline(exact[name], color="k", ls="--", label="linear response")
        axes[0, col].set_ylim(0, 1.6 * exact[name])
        axes[0, col].set_xlabel("force evaluations (both signs)")
        axes[0, col].set_ylabel(f"{name} [Pa]")
        axes[1, col].axvline(lr.wall_time, color="k", ls="--",
                             label="linear response (6×6 tensor)")
        axes[1, col].set_xlabel("wall time [s]")
        axes[1, col].set_ylabel(f"|{name}/{name}_LR − 1|")
        axes[0, col].legend(fontsize=8)
        axes[1, col].legend(fontsize=8)
    fig.suptitle(f"Dynamic probe (δε = {AMPLITUDE:g}) vs linear response: N = {sim.n}, "
                 f"ν = {sim.volume_fraction():.2f}, linear law (Table 5.1), frictionless")
    fig.tight_layout()
    figure = ROOT / "docs" / "figures" / "speed_accuracy_probe.png"
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=110)

    # ---- tables ------------------------------------------------------------------------------
    lines = [MARK_BEGIN, "",
             f"Measured by `python benchmarks/speed_accuracy_probe.py --n {args.n} --fraction "
             f"{args.fraction} --seed {args.seed}`: N = {sim.n}, ν = {sim.volume_fraction():.3f}, "
             f"P = {sim.pressure():.3e} Pa, {lr.removed.size} rattlers, {lr.contacts} contacts; "
             f"linear law of Table 5.1, frictionless, probe amplitude {AMPLITUDE:g}. Wall times "
             "are of one run on a shared 2-core machine.", "",
             f"Linear response: B = {lr.bulk:.5e} Pa, G_xy = {lr.shear_xy:.5e} Pa (affine "
             f"{lr.bulk_affine:.5e}, {lr.shear_xy_affine:.5e}), full 6×6 tensor in "
             f"{lr.wall_time * 1e3:.1f} ms ({int(lr.iterations.sum())} matrix–vector products).",
             "", "Force evaluations to reach max|F|/⟨f⟩ < 1e-8 after a pure-shear jump of 1e-4:",
             "", "| relaxation | steps | wall time [ms] | steps / FIRE steps |",
             "| --- | ---: | ---: | ---: |"]
    fire_steps = criterion_rows[0][1]
    for label, steps, wall, ok in criterion_rows:
        mark = "" if ok else " (not converged)"
        lines.append(f"| {label}{mark} | {steps} | {wall * 1e3:.1f} | {steps / fire_steps:.0f} |")
    lines += ["", "Probe error against linear response by relaxation budget (both signs):", "",
              "| relaxation | force evaluations | wall time [ms] | B error | G_xy error |",
              "| --- | ---: | ---: | ---: | ---: |"]
    labels = ["FIRE"] + [f"damped γ_b = {g:g} kg/s" for g in sorted({BACKGROUND_DAMPING, tuned})]
    for label in labels:
        for pb, pg in zip(curves[(label, "B")], curves[(label, "G_xy")], strict=True):
            lines.append(f"| {label} | {pb[1]} | {(pb[2] + pg[2]) / 2 * 1e3:.1f} | "
                         f"{pb[0] / exact['B'] - 1:+.1e} | {pg[0] / exact['G_xy'] - 1:+.1e} |")
    lines += ["", MARK_END]
    doc = ROOT / "docs" / "linear_response.md"
    text = doc.read_text()
    head, rest = text.split(MARK_BEGIN)
    _, tail = rest.split(MARK_END)
    doc.write_text(head + "\n".join(lines) + tail)
    print(f"wrote {figure} and the tables of {doc}")


if __name__ == "__main__":
    main()
