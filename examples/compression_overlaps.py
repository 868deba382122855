"""How deep the thesis's compression to ν_max (§5.3.1) presses Hertz spheres together: glass, or
a glass–rubber mixture (chapter 6).

The first three phases of the preparation (randomize, compress to ν = 0.5, relax) run as in
:func:`graindem.protocols.prepare.prepare`; the fourth compresses to ν_max (0.82 by default)
with the overlap guard raised to twice the smaller radius, and every 1/40 of it the touching
pairs are read. Each row gives ν, the largest, mean and 99th-percentile overlap δ/min(r_i, r_j)
of the touching pairs, the radii and materials of the pair with the largest one, and the ratio
of kinetic to elastic energy (a compression far from quasi-static shows a large ratio).

docs/results.md uses it for two stops of the overlap guard in the quick studies. The Hertz
glass study's, at ν ≈ 0.72 (section (b)), is set by the depth of the compression, not by its
rate or the time step:

    python examples/compression_overlaps.py --friction 0.5 --steps 4000
    python examples/compression_overlaps.py --friction 0.5 --steps 4000 --compression-steps 20000
    python examples/compression_overlaps.py --friction 0.0 --steps 4000

The glass–rubber study's, for 35 % of rubber 1 compressed to 0.72 (section (c)), by the rate:
the compression is 1, 5 and 25 times as long here:

    python examples/compression_overlaps.py --rubber-fraction 0.35 --max-fraction 0.72
    python examples/compression_overlaps.py --rubber-fraction 0.35 --max-fraction 0.72 \
        --compression-steps 20000
    python examples/compression_overlaps.py --rubber-fraction 0.35 --max-fraction 0.72 \
        --compression-steps 100000

Glass of Table 5.2 and rubber 1 of Table 6.2 (the rubber's share of the solid volume), radii
uniform over a factor 3 about ⟨r⟩ = 2 mm for both, Δt = 1e-8 s, γ_b = 0.1 kg/s.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from graindem.materials import BACKGROUND_DAMPING, GLASS, RUBBER_1, THESIS_TIME_STEP
from graindem.measure import Measurement
from graindem.packing import random_sample
from graindem.protocols.base import Phase, Recorder, run_phase
from graindem.protocols.prepare import THESIS_MAX_FRACTION, THESIS_PLATEAU_FRACTION
from graindem.simulation import Simulation

READINGS = 40
"""Readings of the touching pairs during the compression to ν_max."""


def arguments() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--particles", type=int, default=256)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--friction", type=float, default=0.5, help="μ of both materials")
    p.add_argument("--rubber-fraction", type=float, default=0.0,
                   help="rubber 1's share of the solid volume")
    p.add_argument("--max-fraction", type=float, default=THESIS_MAX_FRACTION, help="ν_max")
    p.add_argument("--steps", type=int, default=4000, help="steps of each of the first phases")
    p.add_argument("--compression-steps", type=int, default=None,
                   help="steps of the compression to ν_max (default: --steps)")
    p.add_argument("--threads", type=int, default=0, help="0: every core")
    return p.parse_args()


def prepared(args: argparse.Namespace) -> Simulation:
    """The sample after randomize, compress to ν = 0.5 and relax, guard at two radii."""
    materials = [dataclasses.replace(m, friction=args.friction) for m in (GLASS, RUBBER_1)]
    f = args.rubber_fraction
    sample = random_sample(args.particles, mean_radius=2e-3, polydispersity=3.0,
                           materials=materials, volume_fractions=[1.0 - f, f], seed=args.seed)
    sim = Simulation(**sample.simulation_kwargs(
        law="hertz", dt=THESIS_TIME_STEP, background_damping=BACKGROUND_DAMPING,
        tangential="linear" if args.friction > 0 else "none", max_overlap_fraction=2.0,
        threads=args.threads))
    for phase in (Phase("randomize", args.steps),
                  Phase("compress", args.steps, volume_fraction=THESIS_PLATEAU_FRACTION),
                  Phase("relax", args.steps)):
        run_phase(sim, phase)
    return sim


def reading(sim: Simulation, m: Measurement) -> str:
    """One row: ν, the overlaps relative to the smaller radius, the worst pair, and E_kin/E_el
    of the state's measurement ``m``."""
    c, r = sim.contacts(), sim.radius
    i, j = c["i"], c["j"]
    if len(i) == 0:
        return f"| {m.volume_fraction:.4f} | no contacts | | | | |"
    rel = c["overlap"] / np.minimum(r[i], r[j])
    w = int(np.argmax(rel))
    names = [sim.materials[k].name for k in sim.material[[i[w], j[w]]]]
    return (f"| {m.volume_fraction:.4f} | {rel[w]:.3f} | {rel.mean():.3f} | "
            f"{np.quantile(rel, 0.99):.3f} | {r[i[w]] * 1e3:.2f} ({names[0]}) / "
            f"{r[j[w]] * 1e3:.2f} ({names[1]}) | "
            f"{m.kinetic_energy / max(m.elastic_energy, 1e-300):.2e} |")


class Printer(Recorder):
    """A :class:`Recorder` that also prints a :func:`reading` of each state it records."""

    def record(self, sim: Simulation, phase: str) -> Measurement:
        m = super().record(sim, phase)
        print(reading(sim, m), flush=True)
        return m


def main() -> None:
    args = arguments()
    sim = prepared(args)
    every = max((args.compression_steps or args.steps) // READINGS, 1)
    squeeze = Phase("compress_max", every * READINGS, volume_fraction=args.max_fraction)
    print(f"N = {args.particles}, seed {args.seed}, μ = {args.friction}, rubber "
          f"{args.rubber_fraction:.0%} of the solid volume, compression to ν = "
          f"{args.max_fraction} in {squeeze.steps} steps")
    print("| ν | largest δ/r_min | mean | 99th percentile | worst pair: r [mm] (material) | "
          "E_kin/E_el |")
    print("|---|---|---|---|---|---|")
    run_phase(sim, squeeze, Printer(every), record_start=False)


if __name__ == "__main__":
    main()
