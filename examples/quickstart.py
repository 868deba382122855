"""Quickstart: the friction sweep of thesis §5.3 in miniature, run from one command.

    python examples/quickstart.py [--out DIR] [--workers N]

A :class:`graindem.studies.Study` with the linear contact law and the particles of Table 5.1
(k = 1e8 N/m, k_t = 2e7 N/m, ⟨r⟩ = 1 mm, W = 3), N = 256 spheres, friction μ ∈ {0, 0.5}: each
sample is prepared as in §5.3.1 (gas at ν = 0.3 → compression to 0.5 → relaxation →
compression to ν_max = 0.82 → decompression to 0.6; 4000 steps for each compression and the
decompression as in the thesis, 2000 for randomisation and relaxation) and probed at ν = 0.80,
0.74, 0.68 on the decompression branch (§5.3.2): the moduli B* = δP*/δε_v (eq. 5.11) and
G* = δ(σ_xx − σ_yy)*/(2 δ(ε_xx − ε_yy)) (eq. 5.12), made dimensionless by k* = k/(2⟨r⟩)
(eq. 5.9), are printed as a table, written as
``table.parquet`` and ``table.csv``, and drawn against ν (``moduli.png``) in ``DIR``
(default ``out/quickstart``). Rerunning with the same ``DIR`` reuses the stored samples.

ν_max = 0.82 is the thesis's: with the linear law the smallest spheres (r_min = 0.5 mm) then
overlap by about half their radius, beyond the engine's overlap guard (0.5 of the smaller
radius), so the study guards at 0.8 (``contact.max_overlap_fraction``, set here although it is
the default for the linear law); the linear law has no geometric limit on the overlap, and the
guard only catches runaway steps.

Measured run time: 11.5 s wall time on 2 cores (two worker processes, one sample each; 19 s
before the probe damped the spins, 47 s then on cores shared with other jobs).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import polars as pl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from graindem import plots
from graindem.studies import Study, Sweep, SweepInterrupted

DEFAULT_OUT = Path("out") / "quickstart"
COLUMNS = ("friction", "volume_fraction", "pressure_star", "coordination", "fabric_trace",
           "bulk_modulus_star", "shear_modulus_star", "relaxed")


def quickstart_study(particles: int = 256, phase_steps: int = 4000,
                     relaxation_steps: int = 100_000) -> Study:
    """The quickstart's study: N = ``particles``; the two compressions and the decompression
    take ``phase_steps`` steps, randomisation and relaxation half as many; each relaxation of
    the probe stops after ``relaxation_steps`` steps at the latest. The μ = 0.5 states relax
    in 63000–71000 steps over their six relaxations, the frictionless ones in 71000–98500.
    (Before the probe damped the spins with the translations, the μ = 0.5 state at ν = 0.68
    needed 148000 steps and was left unrelaxed by a cap of 50000.)"""
    short = max(1, phase_steps // 2)
    return Study(
        name="quickstart",
        description="Friction sweep with the linear law (thesis §5.3), small",
        materials={"glass": "linear_glass"},
        contact={"law": "linear", "max_overlap_fraction": 0.8},
        packing={"particles": particles, "mean_radius": 1e-3, "polydispersity": 3.0},
        prepare={"phases": [
            {"name": "randomize", "steps": short},
            {"name": "compress", "steps": short, "volume_fraction": 0.5},
            {"name": "relax", "steps": short},
            {"name": "compress", "steps": phase_steps, "volume_fraction": 0.82},
            {"name": "decompress", "steps": phase_steps, "volume_fraction": 0.6},
        ]},
        probe={"amplitude": 1e-6, "relaxation": {"max_steps": relaxation_steps}},
        sweep={"friction": [0.0, 0.5], "volume_fraction": [0.80, 0.74, 0.68], "seeds": [0]},
    )


@dataclass
class QuickstartResult:
    """The moduli table and where it and the figure were written."""

    table: pl.DataFrame
    table_path: Path
    csv_path: Path
    figure_path: Path


def moduli_figure(table: pl.DataFrame, path: Path) -> Path:
    """(a) B* and (b) G* against ν, one curve per μ (the left panels of Figs. 5.4, 5.5)."""
    t = plots.thesis_columns(table)
    fig = Figure(figsize=(10, 4.2), dpi=110)
    FigureCanvasAgg(fig)
    for k, (y, panel) in enumerate((("B_star", "a"), ("G_star", "b"))):
        plots.curves(fig.add_subplot(1, 2, k + 1), t, "nu", y, by="mu", panel=panel)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    return path


def run_quickstart(out: str | Path = DEFAULT_OUT, *, study: Study | None = None,
                   workers: int | None = None, progress: bool = True) -> QuickstartResult:
    """Runs (or resumes) the sweep of ``study`` (default :func:`quickstart_study`) into
    ``out``, and draws the moduli figure there."""
    out = Path(out)
    result = Sweep(study or quickstart_study(), out).run(workers=workers, progress=progress)
    figure = moduli_figure(result.table, out / "moduli.png")
    return QuickstartResult(result.table, result.table_path, result.csv_path, figure)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="output folder")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default one per core; 0: in this process)")
    args = parser.parse_args(argv)
    try:
        r = run_quickstart(args.out, workers=args.workers)
    except SweepInterrupted as e:  # Ctrl-C or SIGTERM: what is done is kept
        print(f"\n{e} ({e.result.table_path})", file=sys.stderr)
        return 130
    with pl.Config(tbl_rows=-1, tbl_cols=-1, tbl_width_chars=160, float_precision=4):
        print(r.table.select(COLUMNS).sort("friction", "volume_fraction"))
    print(f"table: {r.table_path}, {r.csv_path}\nfigure: {r.figure_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
