"""What each model feature costs on one packing: the S-Hertz N = 4096 static packing run with
linear or Hertz normal law, frictionless or frictional (tangential springs with history, torques
and rotation: in graindem rotation comes with friction, a frictionless scene integrates no
angular velocities), 1 and 2 threads, round-robin. The table goes into the `features` section
of BENCHMARKS.md.

    python benchmarks/feature_cost.py [--reps 3] [--steps 3000] [--n 4096]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import packings  # noqa: E402
import report  # noqa: E402

import graindem as g  # noqa: E402

VARIANTS = [
    ("linear, frictionless (no rotation)", "linear", "none"),
    ("linear, friction μ = 0.3, constant k_t (rotation)", "linear", "linear"),
    ("Hertz, frictionless (no rotation)", "hertz", "none"),
    ("Hertz–Mindlin, friction μ = 0.3 (rotation)", "hertz", "mindlin"),
]


def simulation(p: packings.Packing, law: str, tangential: str, threads: int) -> g.Simulation:
    if law == "hertz":
        mat, dt = packings.HERTZ_GLASS, packings.S_HERTZ.dt
    else:
        mat = packings.LINEAR_GLASS.replace(friction=0.3, tangential_stiffness=2e7,
                                            tangential_damping=0.2)
        dt = packings.S_LINEAR.dt
    if tangential == "none":
        mat = mat.replace(friction=0.0)
    return g.Simulation(radius=p.radius, position=p.position, materials=[mat], law=law,
                        tangential=tangential, dt=dt, box=p.box, skin=packings.SKIN,
                        threads=threads)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--n", type=int, default=4096, choices=[4096, 32768])
    ap.add_argument("--no-write", action="store_true", help="do not touch BENCHMARKS.md")
    args = ap.parse_args()
    machine = report.machine()
    print(machine, flush=True)
    base = packings.packing(packings.S_HERTZ, 4096)
    p = base if args.n == 4096 else base.tiled((2, 2, 2))
    sims = {(v, th): simulation(p, v[1], v[2], th) for v in VARIANTS for th in (1, 2)}
    for s in sims.values():
        s.pressure()
    seconds: dict = {k: [] for k in sims}
    for _ in range(args.reps):
        for key, sim in sims.items():
            t0 = time.perf_counter()
            sim.run(args.steps)
            seconds[key].append(time.perf_counter() - t0)
            print(f"  {key[0][0]:52s} {key[1]} thread(s): "
                  f"{p.n * args.steps / seconds[key][-1] / 1e6:6.2f} M particle-steps/s",
                  flush=True)
    ref = {th: report.Timing(p.n, args.steps, tuple(seconds[(VARIANTS[0], th)]))
           for th in (1, 2)}
    lines = ["| variant | threads | z | M particle-steps/s (median / best) | ns per particle-step "
             "(median) | cost relative to linear frictionless |", "|---|---|---|---|---|---|"]
    for (v, th), sim in sims.items():
        t = report.Timing(p.n, args.steps, tuple(seconds[(v, th)]))
        z = 2.0 * len(sim.contacts()["i"]) / p.n
        lines.append(f"| {v[0]} | {th} | {z:.3f} | {t.median / 1e6:.2f} / {t.best / 1e6:.2f} | "
                     f"{1e9 / t.median:.1f} | {ref[th].paired(t):.2f} |")
    body = "\n".join([
        "## Cost of the model features (`benchmarks/feature_cost.py`)",
        "",
        f"Machine: {machine}. The S-Hertz N = {p.n} static packing under each law (same "
        "geometry, so the same contacts; the linear law is S-linear's k_n = 1e8 N/m), "
        f"{args.steps} steps × {args.reps} round-robin runs. The machine is shared: compare "
        "within one run. The relative cost is the median over runs of the ratio within one "
        "round (`report.Timing.paired`).",
        "",
        *lines,
    ])
    print(body)
    if not args.no_write:
        report.write_section("features", body)


if __name__ == "__main__":
    main()
