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

Run time on this machine (2 shared cores, N = 9261, nine states): see RUN TIME below, written
from the run's own log.

Usage::

    python examples/prepare_full.py                       # the full size (long)
    python examples/prepare_full.py --particles 1000 --states 0.8,0.7   # a quick look

RUN TIME: not yet measured.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib
import numpy as np
import polars as pl

import graindem as gd
from graindem.packing import random_sample
from graindem.protocols.prepare import prepare
from graindem.protocols.probe import probe

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STATES = (0.82, 0.80, 0.78, 0.76, 0.74, 0.72, 0.70, 0.68, 0.67)
"""Probed volume fractions on the decompression branch (0.82 → 0.5)."""


def main(out: Path, *, particles: int = 9261, states=STATES, friction: float = 0.0,
         amplitude: float = 1e-6, seed: int = 1) -> pl.DataFrame:
    out.mkdir(parents=True, exist_ok=True)
    material = gd.LINEAR_GLASS.replace(friction=friction)
    t0 = time.perf_counter()
    sample = random_sample(particles, mean_radius=1e-3, polydispersity=3,
                           materials=[material], seed=seed)
    prep = prepare(sample, snapshot_fractions=states, record_every=100,
                   max_overlap_fraction=1.0 if friction > 0 else 0.5)
    t_prep = time.perf_counter() - t0
    prep.series.write_parquet(out / "prepare_full_series.parquet")
    nu_c = prep.jamming_fraction()
    print(f"prepared N = {particles} in {t_prep:.0f} s; jamming fraction {nu_c:.4f}", flush=True)

    rows = []
    for snap in prep.snapshots:
        t = time.perf_counter()
        res = probe(snap, amplitude)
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
    nu = table["volume_fraction"].to_numpy()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, label in ((axes[0], "bulk", "B*"), (axes[1], "shear", "G*")):
        scale = table["stiffness_scale"].to_numpy()
        ax.plot(nu, table[f"{key}_modulus"].to_numpy() / scale, "o-", label="reversible")
        ax.plot(nu, table[f"{key}_modulus_affine"].to_numpy() / scale, "s--", mfc="none",
                label="affine")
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
    args = parser.parse_args()
    main(args.out, particles=args.particles, states=args.states, friction=args.friction,
         amplitude=args.amplitude, seed=args.seed)
