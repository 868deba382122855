"""How deep the thesis's compression to ν_max = 0.82 (§5.3.1) presses Hertz glass spheres together.

The first three phases of the preparation (randomize, compress to ν = 0.5, relax) run as in
:func:`graindem.protocols.prepare.prepare`; the fourth compresses to ν_max with the overlap guard
raised to 0.99 of a radius, and every 1/40 of it the touching pairs are read. Each row gives ν,
the largest, mean and 99th-percentile overlap δ/min(r_i, r_j) of the touching pairs, the radii of
the pair with the largest one, and the ratio of kinetic to elastic energy (a state far from
quasi-static would show a large ratio). docs/results.md, section (b), uses it to show that the
overlap guard's stop at ν ≈ 0.72 in the quick Hertz glass study is set by the depth of the
compression, not by its rate or the time step:

    python examples/compression_overlaps.py --friction 0.5 --steps 4000
    python examples/compression_overlaps.py --friction 0.5 --steps 4000 --compression-steps 20000
    python examples/compression_overlaps.py --friction 0.0 --steps 4000

Glass of Table 5.2, radii uniform over a factor 3 about ⟨r⟩ = 2 mm, Δt = 1e-8 s, γ_b = 0.1 kg/s.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from graindem.materials import BACKGROUND_DAMPING, GLASS, THESIS_TIME_STEP
from graindem.measure import Measurement, measure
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
    p.add_argument("--friction", type=float, default=0.5, help="μ of the glass")
    p.add_argument("--steps", type=int, default=4000, help="steps of each of the first phases")
    p.add_argument("--compression-steps", type=int, default=None,
                   help="steps of the compression to ν_max (default: --steps)")
    p.add_argument("--threads", type=int, default=0, help="0: every core")
    return p.parse_args()


def prepared(args: argparse.Namespace) -> Simulation:
    """The sample after randomize, compress to ν = 0.5 and relax, guard at 0.99 of a radius."""
    glass = dataclasses.replace(GLASS, friction=args.friction)
    sample = random_sample(args.particles, mean_radius=2e-3, polydispersity=3.0,
                           materials=[glass], seed=args.seed)
    sim = Simulation(**sample.simulation_kwargs(
        law="hertz", dt=THESIS_TIME_STEP, background_damping=BACKGROUND_DAMPING,
        tangential="linear" if args.friction > 0 else "none", max_overlap_fraction=0.99,
        threads=args.threads))
    for phase in (Phase("randomize", args.steps),
                  Phase("compress", args.steps, volume_fraction=THESIS_PLATEAU_FRACTION),
                  Phase("relax", args.steps)):
        run_phase(sim, phase)
    return sim


def reading(sim: Simulation) -> str:
    """One row: ν, the overlaps relative to the smaller radius, the worst pair, E_kin/E_el."""
    c, r = sim.contacts(), sim.radius
    i, j = c["i"], c["j"]
    rel = c["overlap"] / np.minimum(r[i], r[j])
    m = int(np.argmax(rel))
    e = sim.energies()
    kinetic = e["kinetic_translational"] + e["kinetic_rotational"]
    elastic = e["elastic_normal"] + e["elastic_tangential"]
    return (f"| {sim.volume_fraction():.4f} | {rel[m]:.3f} | {rel.mean():.3f} | "
            f"{np.quantile(rel, 0.99):.3f} | {r[i[m]] * 1e3:.2f} / {r[j[m]] * 1e3:.2f} | "
            f"{kinetic / elastic:.2e} |")


class Printer(Recorder):
    """Prints a :func:`reading` at each of :func:`run_phase`'s records instead of keeping one."""

    def record(self, sim: Simulation, phase: str) -> Measurement:
        print(reading(sim), flush=True)
        return measure(sim)


def main() -> None:
    args = arguments()
    sim = prepared(args)
    every = max((args.compression_steps or args.steps) // READINGS, 1)
    squeeze = Phase("compress_max", every * READINGS, volume_fraction=THESIS_MAX_FRACTION)
    print(f"N = {args.particles}, seed {args.seed}, μ = {args.friction}, "
          f"compression to ν = {THESIS_MAX_FRACTION} in {squeeze.steps} steps")
    print("| ν | largest δ/r_min | mean | 99th percentile | worst pair r [mm] | E_kin/E_el |")
    print("|---|---|---|---|---|---|")
    run_phase(sim, squeeze, Printer(every), record_start=False)


if __name__ == "__main__":
    main()
