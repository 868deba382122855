"""What an iteration of the FIRE minimiser costs against a step of the dynamics, on the S-Hertz
and S-linear packings (N = 256, the size of the quick studies, and 4096), 1 and 2 threads,
round-robin. The studies' static states (target pressures, linear response) spend most of
their time in FIRE, so an iteration should cost little more than a step. The table goes into
the `minimiser` section of BENCHMARKS.md.

    python benchmarks/minimiser_cost.py [--reps 3] [--iterations 2000]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import packings  # noqa: E402
import report  # noqa: E402

from graindem.protocols.fire import minimize  # noqa: E402

SIZES = (256, 4096)
SCENES = (packings.S_HERTZ, packings.S_LINEAR)


def perturbed(sim, seed: int = 0) -> None:
    """Moves every centre by ~1e-4 of a radius, so that FIRE has forces to remove."""
    r = float(np.mean(sim.radius))
    rng = np.random.default_rng(seed)
    sim.position = sim.position + rng.normal(0.0, 1e-4 * r, sim.position.shape)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--iterations", type=int, default=2000,
                    help="steps and FIRE iterations per run at N = 4096 (x 16 at N = 256)")
    ap.add_argument("--no-write", action="store_true", help="do not touch BENCHMARKS.md")
    args = ap.parse_args()
    machine = report.machine()
    print(machine, flush=True)
    configs = [(spec, n, th) for spec in SCENES for n in SIZES for th in (1, 2)]
    sims = {}
    for spec, n, th in configs:
        p = packings.packing(spec, n)
        stepping = packings.simulation(p, spec, threads=th)
        stepping.pressure()
        relaxing = packings.simulation(p, spec, threads=th)
        perturbed(relaxing)
        sims[(spec.name, n, th)] = (stepping, relaxing)
    steps = {n: args.iterations * (4096 // n) for n in SIZES}
    times: dict = {k: ([], []) for k in sims}
    for _ in range(args.reps):
        for key, (stepping, relaxing) in sims.items():
            k = steps[key[1]]
            t0 = time.perf_counter()
            stepping.run(k)
            t1 = time.perf_counter()
            r = minimize(relaxing, ftol=1e-300, max_steps=k)
            t2 = time.perf_counter()
            assert r.steps == k, f"FIRE stopped after {r.steps} of {k} iterations"
            times[key][0].append(t1 - t0)
            times[key][1].append(t2 - t1)
            print(f"  {key[0]:9s} N = {key[1]:5d}, {key[2]} thread(s): step "
                  f"{(t1 - t0) / k * 1e6:8.1f} µs, FIRE iteration {(t2 - t1) / k * 1e6:8.1f} µs",
                  flush=True)
    lines = ["| scene | N | threads | µs per step (median) | µs per FIRE iteration (median) "
             "| iteration / step (paired) |", "|---|---|---|---|---|---|"]
    for key in sims:
        k = steps[key[1]]
        step_t, fire_t = (np.asarray(t) for t in times[key])
        paired = float(np.median(fire_t / step_t))
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | {np.median(step_t) / k * 1e6:.1f} | "
                     f"{np.median(fire_t) / k * 1e6:.1f} | {paired:.2f} |")
    body = "\n".join([
        "## Cost of a FIRE iteration against a step (`benchmarks/minimiser_cost.py`)",
        "",
        f"Machine: {machine}. Each scene's static packing: a run of k velocity-Verlet steps, "
        "then FIRE (`graindem.protocols.fire.minimize`) for k iterations from the same packing "
        f"with every centre moved by ~1e-4 radius; k = {args.iterations} at N = 4096 and 16 "
        f"times that at N = 256, {args.reps} round-robin repetitions. An iteration evaluates "
        "the elastic forces (dashpots at rest) and the criterion's sums, as the target-pressure "
        "search and the linear-response relaxation do. Paired: the median over repetitions of "
        "the ratio within one repetition.",
        "",
        *lines,
    ])
    print(body)
    if not args.no_write:
        report.write_section("minimiser", body)


if __name__ == "__main__":
    main()
