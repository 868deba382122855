"""The ``graindem`` command line.

    graindem study FILE.toml [--quick] [--out DIR] [--workers N] [--scheduler ADDR] [--status]
    graindem prepare FILE.toml [--quick] [--out DIR] [--friction MU] [--rubber-fraction X]
                               [--rubber-stiffness NAME] [--seed S]
    graindem probe CHECKPOINT.npz [--study FILE.toml [--quick]] [--amplitude A] [--out TABLE]
    graindem probe FILE.data --material NAME [--material NAME ...] [--law L] [--friction MU]
                             [--units si|cgs] [--dt S] [--study FILE.toml [--quick]] ...
    graindem plot TABLE (--figure 5.4 | --x COL --y COL [--hue COL] [--logx] [--logy] [--fit])
                        [--out PNG]
    graindem info

``study`` runs the sweep a study file describes (:mod:`graindem.studies`): every sample is
stored as soon as it is done, so the same command after an interruption continues where it
stopped; the table goes to ``DIR/table.parquet`` and ``DIR/table.csv``. With ``--status`` it
runs nothing and prints how far the study in ``DIR`` has got (a running one too) and, once
some stages are timed, how long the stages left take one worker at the mean of those timed
(:meth:`~graindem.studies.Sweep.timing`). ``prepare``
runs the preparation (§5.3.1) of one sample of a study — the first value of each axis unless
chosen — and writes its time series and a checkpoint of each probed state; ``probe`` measures B
and G of such a checkpoint (§5.3.2) with the probe settings ``prepare`` recorded in it (those
of the study, or of its quick version) or those of ``--study``; given ``--material``, it
measures a packing LAMMPS wrote instead (:mod:`graindem.io.lammps_data`), each atom type of
a material preset, with a study's default contact settings. ``plot`` draws a thesis figure
(:mod:`graindem.plots`) or one column of a table against another. ``info`` prints the version,
the threads, the material presets and the limits of this machine.

Errors in the input print one line naming the offending key or option and exit with status 2;
failed samples exit with status 1 after the others are stored.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import os
import platform
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import polars as pl

from graindem.studies.config import PRESETS, ContactLaw, Probe, Study
from graindem.studies.samples import Sample, samples
from graindem.studies.sweep import (
    Sweep,
    SweepError,
    SweepInterrupted,
    SweepTiming,
    function_name,
    worker_count,
)
from graindem.units import SI


def _sample_function(spec: str | None) -> Callable | None:
    """``module:function`` → the function (the built-in prepare-and-probe when ``None``)."""
    if spec is None:
        return None
    module, _, name = spec.partition(":")
    if not module or not name:
        raise ValueError(f"--sample: = {spec!r} must read MODULE:FUNCTION")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"--sample: cannot load {spec!r} ({e})") from None
    if not callable(fn):
        raise ValueError(f"--sample: {spec!r} is not callable")
    return fn


def _study(args: argparse.Namespace) -> int:
    study = _load_study(args)
    out = _default_out(args)
    sweep = Sweep(study, out, _sample_function(args.sample))
    if args.status:
        now = sweep.progress()
        print(f"{study.name}: {now.stages_done} of {now.stages} stages done, "
              f"{now.samples_stored} of {now.samples} samples stored in {out}")
        _print_timing(sweep, None, sys.stdout)
        return 0
    n, done = len(sweep.samples), len(sweep.finished())
    print(f"{study.name}: {n} samples of N = {study.packing.particles} "
          f"({done} already stored in {out}); sample function "
          f"{function_name(sweep.sample_function)}", file=sys.stderr)
    _print_timing(sweep, None if args.scheduler else
                  worker_count(args.workers, len(sweep.pending())), sys.stderr)
    try:
        result = sweep.run(workers=args.workers, scheduler=args.scheduler,
                           progress=not args.no_progress)
    except SweepError as e:
        print(e, file=sys.stderr)
        return 1
    except SweepInterrupted as e:
        print(f"\n{e} ({e.result.table_path})", file=sys.stderr)
        return 130
    print(f"computed {result.computed}, reused {result.reused}; {result.table.height} rows → "
          f"{result.table_path}, {result.csv_path}")
    return 0


def _print_timing(sweep: Sweep, workers: int | None, file) -> None:
    """The :func:`timing_line` of ``sweep``, once some stage is timed."""
    timing = sweep.timing()
    if timing.preparations or timing.states:
        print(timing_line(timing, workers), file=file)


def timing_line(timing: SweepTiming, workers: int | None = None) -> str:
    """One line on the timed stages and the stages left, e.g. ``time: 2 preparations timed,
    12 min each on average; 2 probed states timed, 50 s each on average; the 7 stages left ≈
    17 min of one worker (8.5 min on 2)``. ``workers`` (the run's local worker processes, at most
    one per sample left: a sample's stages run one after another) divides the projection."""
    parts = [f"{_count(len(times), kind)} timed, {duration(sum(times) / len(times))} each on "
             "average" for kind, times in (("preparation", timing.preparations),
                                          ("probed state", timing.states)) if times]
    left = timing.preparations_left + timing.states_left
    remaining = timing.remaining()
    if not left:
        tail = "nothing left"
    elif remaining is None:
        untimed = "preparation" if timing.preparations_left and not timing.preparations \
            else "probed state"
        tail = f"the {_count(left, 'stage')} left: no {untimed} timed yet"
    else:
        tail = f"the {_count(left, 'stage')} left ≈ {duration(remaining)} of one worker"
        if workers and workers > 1:
            tail += f" ({duration(remaining / workers)} on {workers})"
    return "time: " + "; ".join(parts) + "; " + tail


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def duration(seconds: float) -> str:
    """``seconds`` in s, min or h, to two significant figures below 100 of the unit."""
    value, unit = next(((seconds / size, unit) for unit, size in (("h", 3600.0), ("min", 60.0))
                        if seconds >= size), (seconds, "s"))
    return f"{value:.2g} {unit}" if value < 100 else f"{value:.0f} {unit}"


def _default_out(args: argparse.Namespace) -> Path:
    return Path(args.out) if args.out else \
        Path("results") / (Path(args.file).stem + ("-quick" if args.quick else ""))


def _load_study(args: argparse.Namespace) -> Study:
    study = Study.load(args.file)
    return study.with_quick() if args.quick else study


def _chosen_sample(study: Study, args: argparse.Namespace) -> Sample:
    """The sample whose axis values the options name (the first value of any other axis)."""
    chosen = samples(study)
    for option, name in (("--friction", "friction"), ("--rubber-fraction", "rubber_fraction"),
                         ("--rubber-stiffness", "rubber_stiffness"), ("--seed", "seed")):
        value = getattr(args, name)
        if value is None:
            continue
        axis = sorted({getattr(s, name) for s in chosen}, key=str)
        chosen = [s for s in chosen if getattr(s, name) == value]
        if not chosen:
            raise ValueError(f"{option}: = {value!r} is not on the study's axis "
                             f"({', '.join(map(str, axis))})")
    return chosen[0]


def _prepare(args: argparse.Namespace) -> int:
    from graindem.io.atomic import write_atomic
    from graindem.io.checkpoint import save_checkpoint
    from graindem.measure import measure
    from graindem.protocols.base import restore
    from graindem.studies.elastic import states_to_probe

    study = _load_study(args)
    sample = _chosen_sample(study, args)
    out = _default_out(args) / "prepare" / sample.key
    print(f"{study.name}: preparing sample {sample.key} {sample.parameters()} "
          f"with N = {sample.packing.particles}", file=sys.stderr)
    prep, states = states_to_probe(sample)
    write_atomic(out / "series.parquet", prep.series.write_parquet)
    write_atomic(out / "series.csv", prep.series.write_csv)
    for k, (target, state, extra) in enumerate(states):
        sim = restore(state) if isinstance(state, dict) else state
        path = out / f"state{k}.npz"
        save_checkpoint(sim, path, metadata={
            "study": study.name, "sample": sample.key, **sample.parameters(),
            f"target_{sample.state_variable}": target, **extra,
            "probe": study.to_dict()["probe"]})
        m = measure(sim)
        print(f"{path}: ν = {m.volume_fraction:.4f}, P = {m.pressure:.4g} Pa, "
              f"C = {m.coordination:.3f}")
    print(f"{out / 'series.parquet'}: {prep.series.height} rows")
    return 0


def _probe_settings(args: argparse.Namespace, metadata: dict | None) -> Probe:
    """The [probe] settings of ``--study`` (its quick version with ``--quick``), else those
    ``prepare`` recorded in the checkpoint's ``metadata``, else the defaults."""
    if args.study:
        study = Study.load(args.study)
        return (study.with_quick() if args.quick else study).probe
    recorded = (metadata or {}).get("probe")
    if not isinstance(recorded, dict):
        return Probe()
    try:
        settings = Probe(**recorded)
    except (TypeError, ValueError) as e:  # written by another version of graindem
        raise ValueError(f"CHECKPOINT: the probe settings recorded in {args.checkpoint} are not "
                         f"this version's ({e}); give --study") from None
    print(f"{args.checkpoint}: probe settings of the study that prepared it", file=sys.stderr)
    return settings


def _probe(args: argparse.Namespace) -> int:
    from graindem.studies.elastic import probe_state

    if args.quick and not args.study:
        raise ValueError("--quick: takes the [quick] settings of a study; give --study too")
    if args.material:
        sim, metadata, source = _data_scene(args), None, "data_file"
    else:
        for option in ("law", "friction", "units", "dt", "frame"):
            if getattr(args, option) is not None:
                raise ValueError(f"--{option}: sets up the scene of a LAMMPS data file; give "
                                 "--material with it (a checkpoint holds its own scene)")
        checkpoint = _checkpoint(args)
        sim, metadata, source = checkpoint.simulation(), checkpoint.metadata, "checkpoint"
    settings = _probe_settings(args, metadata)
    if args.amplitude is not None:
        settings = dataclasses.replace(settings, amplitude=args.amplitude)
    row = {source: str(args.checkpoint), **probe_state(settings, sim)}
    for name, value in row.items():
        print(f"{name}: {value}")
    if args.out:
        from graindem.io.atomic import write_atomic

        table, out = pl.DataFrame([row]), Path(args.out)
        write_atomic(out, table.write_csv if out.suffix == ".csv" else table.write_parquet)
    return 0


def _checkpoint(args: argparse.Namespace):
    from graindem.io.checkpoint import read_checkpoint

    if Path(args.checkpoint).suffix != ".npz":
        raise ValueError(f"--material: {args.checkpoint} is not a checkpoint (.npz); a LAMMPS "
                         "data file needs the material of its atom types")
    try:
        return read_checkpoint(args.checkpoint)
    except OSError as e:  # a checkpoint of the wrong kind is a CheckpointError that names it
        raise ValueError(f"CHECKPOINT: {args.checkpoint} cannot be read "
                         f"({e.strerror or e})") from None


def _data_scene(args: argparse.Namespace):
    """The scene of a LAMMPS data file or dump
    (:func:`graindem.io.lammps_data.read_scene`), atom type
    k + 1 of the k-th ``--material`` (one name: every type), ``--friction`` in place of the
    presets' own, the contact settings of a study by default (:class:`ContactLaw`) with
    ``--law``: tangential springs 'linear' for the linear law and 'mindlin' for Hertz when
    there is friction."""
    law = args.law or "linear"
    from graindem.io.lammps_data import read_scene

    data = read_scene(args.checkpoint, units=args.units or "si", frame=args.frame)
    names = args.material * data.types if len(args.material) == 1 else args.material
    for name in names:
        if name not in PRESETS:
            raise ValueError(f"--material: {name!r} is not a preset ({', '.join(PRESETS)})")
    if len(names) != data.types:
        raise ValueError(f"--material: {len(names)} given for the {data.types} atom types of "
                         f"{args.checkpoint}; give one for all, or one per type")
    materials = [PRESETS[name] for name in names]
    if args.friction is not None:
        materials = [m.replace(friction=args.friction) for m in materials]
    contact = ContactLaw(law=law)
    frictional = any(m.friction > 0 for m in materials)
    tangential = ("linear" if law == "linear" else "mindlin") if frictional else "none"
    return data.simulation(materials, law=law, tangential=tangential,
                           dt=contact.time_step if args.dt is None else args.dt,
                           attraction=contact.attraction,
                           background_damping=contact.background_damping,
                           max_overlap_fraction=contact.max_overlap_fraction, units=SI)


FIGURES = ("5.3", "5.4", "5.5", "5.6", "5.7", "6.1", "6.2", "6.3")
"""The thesis's figures ``plot --figure`` draws (:mod:`graindem.plots`)."""


def _plot(args: argparse.Namespace) -> int:
    from graindem import plots

    path = Path(args.table)
    try:
        table = pl.read_csv(path) if path.suffix == ".csv" else pl.read_parquet(path)
    except (OSError, pl.exceptions.PolarsError) as e:
        raise ValueError(f"TABLE: {path} cannot be read ({e})") from None
    if args.figure is not None:
        out = Path(args.out) if args.out else \
            path.with_name(f"fig_{args.figure.replace('.', '_')}.png")
        getattr(plots, f"fig_{args.figure.replace('.', '_')}")(table, out)
        print(out)
        return 0
    if args.x is None or args.y is None:
        raise ValueError("--x: give --x and --y (or --figure)")
    for option, column in (("--x", args.x), ("--y", args.y), ("--hue", args.hue)):
        if column is not None and column not in table.columns:
            raise ValueError(f"{option}: column {column!r} is not in the table; its columns "
                             f"are {', '.join(table.columns)}")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4.5), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    plots.curves(ax, table, args.x, args.y, by=args.hue, logx=args.logx, logy=args.logy,
                 fit=args.fit)
    if args.title:
        ax.set_title(args.title)
    fig.tight_layout()
    out = Path(args.out) if args.out else path.with_name(f"{args.y}_vs_{args.x}.png")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png")
    print(out)
    return 0


def _machine_limits() -> list[tuple[str, str]]:
    cores = os.cpu_count() or 1
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else cores
    rows = [("cores", f"{cores} ({usable} usable by this process)")]
    try:
        mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        rows.append(("memory", f"{mem / 2**30:.1f} GiB"))
    except (ValueError, OSError):
        pass
    for name, label in (("cpu.max", "cgroup cpu.max"), ("memory.max", "cgroup memory.max")):
        f = Path("/sys/fs/cgroup") / name
        if f.exists():
            value = f.read_text().strip()
            if name == "memory.max" and value.isdigit():
                value = f"{int(value) / 2**30:.1f} GiB"
            rows.append((label, value))
    return rows


def _info(args: argparse.Namespace) -> int:
    from graindem import __version__

    cores = os.cpu_count() or 1
    rayon = os.environ.get("RAYON_NUM_THREADS")
    threads = f"{rayon} (RAYON_NUM_THREADS)" if rayon else f"{cores} (one per core)"
    print(f"graindem {__version__}")
    print(f"python {platform.python_version()}, polars {pl.__version__}, "
          f"{platform.system()} {platform.machine()}")
    print(f"engine threads: {threads}")
    print("machine:")
    for label, value in _machine_limits():
        print(f"  {label}: {value}")
    print("material presets (SI):")
    print(f"  {'name':<13}{'ρ kg/m³':>9}{'k N/m':>10}{'G Pa':>10}{'ν':>6}{'E* Pa':>12}"
          f"{'k_t N/m':>10}{'μ':>6}")
    for name, m in PRESETS.items():
        e_star = f"{m.effective_modulus:.4e}" if m.shear_modulus is not None else "-"
        print(f"  {name:<13}{m.density:>9g}{_g(m.stiffness):>10}{_g(m.shear_modulus):>10}"
              f"{_g(m.poisson):>6}{e_star:>12}{_g(m.tangential_stiffness):>10}"
              f"{_g(m.friction):>6}")
    return 0


def _g(v: float | None) -> str:
    return "-" if v is None else f"{v:g}"


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"= {text!r} must be an integer >= 0") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"= {n} must be >= 0")
    return n


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="graindem", description="Elastic moduli of granular packings: DEM studies.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("study", help="run (or resume) the sweep of a study file",
                       description="Run the sweep of a TOML study file; rerun to resume.")
    p.add_argument("file", metavar="FILE.toml")
    p.add_argument("--quick", action="store_true",
                   help="a small version for a first look (the study's [quick] settings)")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default results/<file stem>[-quick])")
    p.add_argument("--workers", type=_workers, metavar="N",
                   help="local worker processes (default one per core; 0: in this process)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="compute on the Dask cluster of this scheduler (tcp://host:port)")
    p.add_argument("--sample", metavar="MODULE:FUNCTION",
                   help="a sample function other than the built-in prepare-and-probe")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--status", action="store_true",
                   help="run nothing: print how far the study in the output folder has got "
                        "(stages: each sample's preparation and probed states)")
    p.set_defaults(func=_study)

    p = sub.add_parser("prepare", help="prepare one sample of a study, checkpoint its states",
                       description="Prepare one sample of a study (§5.3.1): the first value "
                                   "of each axis unless chosen below.")
    p.add_argument("file", metavar="FILE.toml")
    p.add_argument("--quick", action="store_true", help="the study's small version")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default results/<file stem>[-quick]); files go to "
                        "DIR/prepare/<sample key>/")
    p.add_argument("--friction", type=float, metavar="MU")
    p.add_argument("--rubber-fraction", dest="rubber_fraction", type=float, metavar="X")
    p.add_argument("--rubber-stiffness", dest="rubber_stiffness", metavar="NAME")
    p.add_argument("--seed", type=int, metavar="S")
    p.set_defaults(func=_prepare)

    p = sub.add_parser("probe", help="bulk and shear moduli of a checkpointed state or of a "
                                     "LAMMPS data file's packing",
                       description="Probe a checkpoint written by `graindem prepare` (§5.3.2), "
                                   "or with --material the packing of a LAMMPS data file.")
    p.add_argument("checkpoint", metavar="STATE",
                   help="a checkpoint of `graindem prepare` (.npz), or with --material a LAMMPS "
                        "or LIGGGHTS data file (write_data, atom_style sphere or granular) or "
                        "text dump (dump custom)")
    p.add_argument("--material", action="append", metavar="NAME",
                   help="the preset of each atom type of a LAMMPS data file, in type order "
                        f"(once for all types): {', '.join(PRESETS)}")
    p.add_argument("--law", choices=("linear", "hertz"),
                   help="contact law of a LAMMPS data file's scene (default linear)")
    p.add_argument("--friction", type=float, metavar="MU",
                   help="μ of every material of a data file's scene (default the presets')")
    p.add_argument("--units", choices=("si", "cgs"),
                   help="the LAMMPS units of the data file (default si)")
    p.add_argument("--frame", type=int, metavar="K",
                   help="the frame of a LAMMPS dump to probe (default the last)")
    p.add_argument("--dt", type=float, metavar="S",
                   help="time step of a data file's scene [s] (default a study's, 1e-8)")
    p.add_argument("--study", metavar="FILE.toml",
                   help="take the [probe] settings from here (default: those `prepare` "
                        "recorded in the checkpoint, else the defaults)")
    p.add_argument("--quick", action="store_true",
                   help="the probe settings of the study's small version (with --study), as "
                        "`study --quick` and `prepare --quick` use")
    p.add_argument("--amplitude", type=float, metavar="A", help="strain increment")
    p.add_argument("--out", metavar="TABLE", help="also write the row (.csv or .parquet)")
    p.set_defaults(func=_probe)

    p = sub.add_parser("plot", help="a thesis figure, or one column against another",
                       description="Draw a thesis figure (--figure) or one column of a result "
                                   "table against another (--x, --y), as PNG.")
    p.add_argument("table", metavar="TABLE", help="table.parquet or table.csv")
    p.add_argument("--figure", choices=FIGURES, help="a figure of the thesis (chapters 5-6)")
    p.add_argument("--x", metavar="COL")
    p.add_argument("--y", metavar="COL")
    p.add_argument("--hue", metavar="COL", help="one curve per value of this column")
    p.add_argument("--logx", action="store_true")
    p.add_argument("--logy", action="store_true")
    p.add_argument("--fit", action="store_true", help="fit a power law y = a x^b per curve")
    p.add_argument("--title")
    p.add_argument("--out", metavar="PNG",
                   help="default: fig_<n>.png or <y>_vs_<x>.png beside the table")
    p.set_defaults(func=_plot)

    p = sub.add_parser("info", help="version, threads, material presets, machine limits")
    p.set_defaults(func=_info)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``graindem`` script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print(f"graindem {args.command}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a path that cannot be written or read
        print(f"graindem {args.command}: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
