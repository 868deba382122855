"""The thesis's full-size packings (§5.3, Table 5.1) and their moduli along the decompression
branch: N = 9261 frictionless spheres, ⟨r⟩ = 1 mm, W = 3, linear law (LINEAR_GLASS:
k = 1e8 N/m, γ = 1 kg/s), γ_b = 0.1 kg/s, Δt = 1e-8 s; the five phases of §5.3.1 at 4000 steps
each (ν 0.3 → 0.5 → relax → 0.82 → 0.5); snapshots on the decompression branch, each relaxed
and probed by isotropic and pure-shear increments of amplitude 1e-6 (§5.3.2).

Writes into ``--out`` (default ``prepare_full_output/``):
- ``prepare_full_series.parquet``: the preparation's time series (Fig. 5.2);
- ``prepare_full_moduli.parquet`` and ``.csv``: one row per probed state (ν, P*, C, C*, F_v,
  B*, G* with loading, unloading and affine values, relaxation steps, wall time);
- ``prepare_full_moduli.png``: B*(ν) and G*(ν) (Figs. 5.4a, 5.5a for μ = 0), and
  ``prepare_full_preparation.png``: ν and P* against time (Fig. 5.2).

A relaxation that has not met its criterion within ``--max-steps`` is finished by FIRE
(:func:`graindem.protocols.probe.probe`, ``fallback``); states that are still not static are
kept in the table (``relaxed`` = false) and drawn as grey crosses off the curves, where their
loading and unloading values agree within 1 %, or not at all.

Usage::

    python examples/prepare_full.py                       # the full size (about an hour)
    python examples/prepare_full.py --particles 1000 --states 0.8,0.7   # a quick look
    python examples/prepare_full.py --particles 256       # all nine states in about 25 s

The overlap guard is the preparation's (:data:`graindem.protocols.prepare.LINEAR_OVERLAP_LIMIT`:
a run stops when an overlap exceeds 0.8 of the smaller radius; a full radius with friction).
The compression to ν = 0.82 presses the smallest spheres into their neighbours by up to about
half their radius at every N; with the engine's default of 0.5, N = 256 (seed 1) stopped at
step 15743 on an overlap of 0.501 and the full-size run passed with 1 % to spare.

RUN TIME, measured once with the defaults (2 cores shared with other jobs, load average 5–9):
59 min wall, 48 min CPU. Preparation 67 s; probes 2.5–6 min per state at ν ≥ 0.68
(0.8–1.2e5 steps, ≈ 400 steps/s), and 25 min at ν = 0.67, where five relaxations ran to the
cap of 2e5 steps.

Results of that run (N = 9261, seed 1, amplitude 1e-6; made before relaxations that reach the
cap were finished by FIRE, so the states at 0.68 and 0.67 below are the damped dynamics' alone):
jamming fraction 0.658 on the branch; deviatoric ratio q/P = 0.010 on average over the jammed
branch (ν > 0.7), g₃ = F_v/(νC) = 1.243 at ν = 0.82 rising to 1.27 at 0.68;

    ν     P*      C*     B*     G*     (loading/unloading agree within)
    0.82  0.1007  9.52   0.690  0.177  2e-5
    0.80  0.0848  9.26   0.650  0.157  5e-5
    0.78  0.0696  8.98   0.605  0.136  5e-5
    0.76  0.0551  8.69   0.563  0.131  8e-5
    0.74  0.0417  8.35   0.511  0.101  3e-4
    0.72  0.0291  8.00   0.458  0.101  2e-4
    0.70  0.0176  7.57   0.401  0.071  8e-4
    0.68  0.0074  7.04   0.333  0.045  2e-3 (one relaxation at the cap)
    0.67  0.0029  6.65   not relaxed: the marginal packing still rearranged, the values are
                         meaningless and flagged (relaxed = false)

G* is a single plane (xy); its scatter between neighbouring states (0.74 and 0.72 alike) is the
sample-to-sample fluctuation of one shear component of a finite packing, not a relaxation
error (loading and unloading agree).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
import polars as pl

import graindem as gd
from graindem.packing import random_sample
from graindem.protocols.prepare import Preparation, prepare
from graindem.protocols.probe import probe

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STATES = (0.82, 0.80, 0.78, 0.76, 0.74, 0.72, 0.70, 0.68, 0.67)
"""Probed volume fractions on the decompression branch (0.82 → 0.5)."""


FRICTIONAL_OVERLAP_LIMIT = 1.0
"""Overlap guard with friction: a run stops when δ > 1.0 min(r_a, r_b). A frictional packing
jams lower (ν ≈ 0.60) and is pressed further past jamming at ν_max = 0.82 than the frictionless
one, whose limit is the protocol's own (:data:`graindem.protocols.prepare.LINEAR_OVERLAP_LIMIT`,
0.8: the compression overlaps the smallest spheres by up to about half their radius)."""


def prepare_sample(particles: int, *, friction: float = 0.0, seed: int = 1,
                   states: Sequence[float] = STATES) -> Preparation:
    """The sample of Table 5.1 (⟨r⟩ = 1 mm, W = 3) prepared by §5.3.1, with snapshots at
    ``states`` on the decompression branch."""
    material = gd.LINEAR_GLASS.replace(friction=friction)
    sample = random_sample(particles, mean_radius=1e-3, polydispersity=3,
                           materials=[material], seed=seed)
    guard = {"max_overlap_fraction": FRICTIONAL_OVERLAP_LIMIT} if friction > 0 else {}
    return prepare(sample, snapshot_fractions=states, record_every=100, **guard)


def main(out: Path, *, particles: int = 9261, states=STATES, friction: float = 0.0,
         amplitude: float = 1e-6, seed: int = 1, max_steps: int = 200_000) -> pl.DataFrame:
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    prep = prepare_sample(particles, friction=friction, seed=seed, states=states)
    t_prep = time.perf_counter() - t0
    prep.series.write_parquet(out / "prepare_full_series.parquet")
    nu_c = prep.jamming_fraction()
    print(f"prepared N = {particles} in {t_prep:.0f} s; jamming fraction {nu_c:.4f}", flush=True)

    rows = []
    for snap in prep.snapshots:
        t = time.perf_counter()
        res = probe(snap, amplitude, max_steps=max_steps)
        row = res.as_row() | {"friction": friction, "particles": particles, "seed": seed,
                              "branch_fraction": snap["volume_fraction"],
                              "jamming_fraction": nu_c,
                              "wall_time": time.perf_counter() - t}
        rows.append(row)
        print(f"ν = {res.volume_fraction:.3f}: P* = {res.pressure_star:.4g}, "
              f"B* = {res.bulk_modulus_star:.4f}, G* = {res.shear_modulus_star:.4f}, "
              f"C* = {res.coordination_nonrattler:.3f}, relaxed = {res.relaxed}, "
              f"{res.relaxation_steps} steps, {row['wall_time']:.0f} s", flush=True)
    table = pl.DataFrame(rows)
    table.write_parquet(out / "prepare_full_moduli.parquet")
    table.write_csv(out / "prepare_full_moduli.csv")
    _plot_moduli(table, out / "prepare_full_moduli.png")
    _plot_preparation(prep.series, prep.simulation, out / "prepare_full_preparation.png")
    print(f"total {time.perf_counter() - t0:.0f} s", flush=True)
    return table


def _plot_moduli(table: pl.DataFrame, path: Path) -> None:
    ok = table.filter(pl.col("relaxed"))
    # Unrelaxed states are drawn only where loading and unloading agree within 1 %.
    consistent = ((pl.col("bulk_modulus_loading") / pl.col("bulk_modulus_unloading") - 1).abs()
                  < 0.01) & ((pl.col("shear_modulus_loading")
                              / pl.col("shear_modulus_unloading") - 1).abs() < 0.01)
    bad = table.filter(~pl.col("relaxed") & consistent)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, label in ((axes[0], "bulk", "B*"), (axes[1], "shear", "G*")):
        for part, style, name in (("", "o-", "reversible"), ("_affine", "s--", "affine")):
            col = pl.col(f"{key}_modulus{part}") / pl.col("stiffness_scale")
            ax.plot(ok["volume_fraction"], ok.select(col).to_series(), style,
                    mfc="none" if part else None, label=name)
        if bad.height:
            ax.plot(bad["volume_fraction"],
                    bad.select(pl.col(f"{key}_modulus") / pl.col("stiffness_scale"))
                    .to_series(),
                    "x", color="grey", label="not relaxed")
        ax.set_xlabel("volume fraction ν")
        ax.set_ylabel(label)
        ax.legend()
    fig.suptitle("moduli on the decompression branch (linear law, Table 5.1)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _plot_preparation(series: pl.DataFrame, sim, path: Path) -> None:
    from graindem.protocols.probe import stiffness_scale

    t = series["time"].to_numpy() * 1e6
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, series["volume_fraction"].to_numpy(), "k-")
    ax.set_xlabel("time [µs]")
    ax.set_ylabel("ν")
    right = ax.twinx()
    right.semilogy(t, np.maximum(series["pressure"].to_numpy() / stiffness_scale(sim), 1e-9),
                   "r-", lw=0.8)
    right.set_ylabel("P*", color="r")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("prepare_full_output"))
    parser.add_argument("--particles", type=int, default=9261)
    parser.add_argument("--states", type=lambda s: tuple(float(x) for x in s.split(",")),
                        default=STATES)
    parser.add_argument("--friction", type=float, default=0.0)
    parser.add_argument("--amplitude", type=float, default=1e-6)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--max-steps", type=int, default=200_000,
                        help="step limit of each relaxation")
    args = parser.parse_args()
    main(args.out, particles=args.particles, states=args.states, friction=args.friction,
         amplitude=args.amplitude, seed=args.seed, max_steps=args.max_steps)
