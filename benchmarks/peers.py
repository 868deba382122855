"""graindem against LAMMPS's classic granular styles (and LIGGGHTS, Yade) on the peers' scenes.

For each scene (S-Hertz N = 4096, S-linear N = 4096, S-Hertz N = 32768 = the 4096 packing tiled
2×2×2; see `packings.py`) the same static configuration is
1. written as a LAMMPS deck; the contact pressure (pair virial) and contact count of both codes
   are printed with their difference;
2. timed round-robin — graindem 1 and 2 threads, LAMMPS 1 and 2 MPI ranks, one after the other,
   repeated — each with its own stepping-loop timer (graindem: wall time of `Simulation.run`,
   set-up and the first force evaluation excluded; LAMMPS: "Loop time"), with the cache-line
   round trip between the two cores measured before each repetition (`report.round_trip_ns`).
With ``--liggghts`` LIGGGHTS on 1 and 2 ranks joins the round-robin on the same data file
(`liggghts.py`), with ``--yade`` Yade on 1 and 2 threads (`yade_peer.py`); both have the same
springs and their own Hertz dashpots, and get columns of their own. The table goes into the
`peers` section of BENCHMARKS.md. The machine is shared, so only the ratios of one run mean
anything.

    python benchmarks/peers.py [--reps 3] [--steps 5000] [--large-steps 1000] [--scenes ...]
                               [--liggghts] [--yade]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import liggghts  # noqa: E402
import packings  # noqa: E402
import report  # noqa: E402
import yade_peer  # noqa: E402

from graindem.io import lammps_deck  # noqa: E402

LAMMPS_STYLE = {"S-Hertz": "gran/hertz/history", "S-linear": "gran/hooke"}

OPTIONAL = {"LIGGGHTS": liggghts, "Yade": yade_peer}
"""The peers timed on request; each module gives `STYLE`, `WORKERS`, `NOTE`, `executable`,
`install` and `runner`."""

STYLE = {"LAMMPS": LAMMPS_STYLE, **{p: m.STYLE for p, m in OPTIONAL.items()}}
"""Each peer's contact model per scene, as the tables name it."""

UNIT = {"graindem": "threads", "LAMMPS": "MPI ranks", **{p: m.WORKERS for p, m in OPTIONAL.items()}}
"""What each code's 1 and 2 count."""


def graindem_time(p: packings.Packing, spec: packings.SceneSpec, threads: int, steps: int
                  ) -> tuple[float, float]:
    """(seconds for ``steps`` steps, contacts per particle at the end)."""
    sim = packings.simulation(p, spec, threads=threads)
    sim.pressure()  # first force evaluation, outside the timed loop
    t0 = time.perf_counter()
    sim.run(steps)
    seconds = time.perf_counter() - t0
    return seconds, 2.0 * len(sim.contacts()["i"]) / p.n


def peer_time(run, workers: int) -> tuple[float, float]:
    """(loop seconds, contacts per particle at the end) of a peer's ``run`` on ``workers`` ranks
    or threads."""
    loop = run(workers).timed
    return loop.seconds, 2.0 * loop.rows[-1].contacts / loop.atoms


def compare_static(sim, res: lammps_deck.LammpsResult, peer: str) -> str:
    p_g, c_g = sim.pressure(), len(sim.contacts()["i"])
    row = res.initial
    line = (f"pressure graindem {p_g:.12e} Pa, {peer} {row.pressure:.12e} Pa, relative "
            f"difference {(row.pressure - p_g) / p_g:.2e}; contacts graindem {c_g}, {peer} "
            f"{row.contacts}, difference {row.contacts - c_g}")
    print("   ", line, flush=True)
    return line


def peer_runs(name: str, spec: packings.SceneSpec, sim, deck: lammps_deck.Deck,
              peers: list[str], steps: int) -> dict:
    """For each of ``peers``, a function of the rank or thread count that runs the scene of
    ``sim`` (written as ``deck``) there."""
    runs = {peer: OPTIONAL[peer].runner(name, spec, sim, deck, steps)
            for peer in peers if peer in OPTIONAL}
    return {"LAMMPS": lambda k: lammps_deck.run(deck, ranks=k, timeout=3600), **runs}


def run_scene(name: str, n: int, steps: int, reps: int, workdir: Path, peers: list[str]
              ) -> tuple[list, list[str], str]:
    """The scene's rows, its static comparisons (one line per peer) and its repetitions."""
    spec = packings.S_HERTZ if name == "S-Hertz" else packings.S_LINEAR
    base = packings.packing(spec, 4096)
    p = base if n == 4096 else base.tiled((2, 2, 2))
    assert p.n == n
    sim = packings.simulation(p, spec)
    deck = lammps_deck.write_deck(sim, workdir / f"{name}-{n}", steps=steps)
    assert deck.pair_style.style == LAMMPS_STYLE[name], deck.pair_style
    print(f"{name} N = {n}: φ = {p.volume_fraction():.4f}, {deck.pair_style.command()}",
          flush=True)
    runs = peer_runs(name, spec, sim, deck, peers, steps)
    statics = [compare_static(sim, runs[peer](1), peer) for peer in peers]
    codes = ["graindem", *peers]
    del sim
    configs = [(code, th) for code in codes for th in (1, 2)]
    seconds: dict[tuple[str, int], list[float]] = {c: [] for c in configs}
    z: dict[tuple[str, int], list[float]] = {c: [] for c in configs}
    trips = []
    for rep in range(reps):
        trips.append(report.round_trip_ns())
        print(f"  rep {rep + 1}: cache-line round trip between the cores {trips[-1]:.0f} ns",
              flush=True)
        # Forward, then backward (ABBA): a drift of the host's speed that is linear in time
        # then weighs on every configuration alike.
        for code, threads in configs if rep % 2 == 0 else configs[::-1]:
            if code == "graindem":
                s, zz = graindem_time(p, spec, threads, steps)
            else:
                s, zz = peer_time(runs[code], threads)
            seconds[(code, threads)].append(s)
            z[(code, threads)].append(zz)
            print(f"  rep {rep + 1} {code:8s} {threads} thread(s): {n * steps / s / 1e6:7.2f} M "
                  f"particle-steps/s, z = {zz:.3f}", flush=True)
    rows = []
    for c in configs:
        t = report.Timing(n=n, steps=steps, seconds=tuple(seconds[c]))
        rows.append((name, n, c[0], c[1], statistics.mean(z[c]), t))
    return rows, statics, repetitions(name, n, trips, seconds, codes)


def repetitions(name: str, n: int, trips: list[float],
                seconds: dict[tuple[str, int], list[float]], codes: list[str]) -> str:
    """One line per scene: each repetition's round trip with the 1 → 2 speed-ups it saw, one
    per code in ``codes``' order."""
    def up(code: str, k: int) -> float:
        return seconds[(code, 1)][k] / seconds[(code, 2)][k]

    reps = "; ".join(f"{t:.0f} ns: " + " / ".join(f"{up(c, k):.2f}" for c in codes)
                     for k, t in enumerate(trips))
    return f"- {name}, N = {n}: {reps}"


def table(rows) -> str:
    head = ("| code (style) | scene | N | threads | z | best | median | slowest | ms/step min | "
            "ms/step median | steps × runs |\n|---|---|---|---|---|---|---|---|---|---|---|")
    out = [head]
    for name, n, code, threads, z, t in rows:
        label = code if code == "graindem" else f"{code} {STYLE[code][name]}"
        lo, med = t.ms_per_step()
        out.append(f"| {label} | {name} | {n} | {threads} ({UNIT[code]}) | {z:.3f} | "
                   f"{report.mega(t.best)} | {report.mega(t.median)} | "
                   f"{report.mega(t.slowest)} | {lo:.3f} | {med:.3f} | "
                   f"{t.steps} x {len(t.seconds)} |")
    return "\n".join(out)


def ratios(rows) -> str:
    """graindem against each peer in the rows (paired, median over median, best over best),
    then every code's 1 → 2 speed-up."""
    by = {(r[0], r[1], r[2], r[3]): r[5] for r in rows}
    peers = [c for c in STYLE if any(r[2] == c for r in rows)]
    scenes = sorted({(r[0], r[1]) for r in rows}, key=lambda s: (s[1], s[0]))
    out = ["| scene | N | threads | "
           + " | ".join(f"graindem / {c} (paired) | (median / median) | (best / best)"
                        for c in peers) + " |",
           "|---|---|---|" + "---|---|---|" * len(peers)]
    for name, n in scenes:
        for th in (1, 2):
            g_ = by[(name, n, "graindem", th)]
            cells = []
            for c in peers:
                o = by[(name, n, c, th)]
                cells += [f"{g_.paired(o):.2f}", f"{g_.median / o.median:.2f}",
                          f"{g_.best / o.best:.2f}"]
            out.append(f"| {name} | {n} | {th} | " + " | ".join(cells) + " |")
    codes = ["graindem", *peers]
    out += ["", "| scene | N | " + " | ".join(f"{c} 1→2 {UNIT[c]} (paired / median ratio)"
                                            for c in codes) + " |",
            "|---|---|" + "---|" * len(codes)]
    for name, n in scenes:
        cells = []
        for c in codes:
            one, two = by[(name, n, c, 1)], by[(name, n, c, 2)]
            cells.append(f"{two.paired(one):.2f} / {two.median / one.median:.2f}")
        out.append(f"| {name} | {n} | " + " | ".join(cells) + " |")
    out += ["", "Paired: the median over repetitions of the ratio within one repetition, whose "
            "runs lie seconds apart; it cancels the host's drift over minutes, which the ratio "
            "of two medians does not."]
    return "\n".join(out)


def install(peer: str) -> None:
    """Installs ``peer`` from its Debian package when it is absent (LAMMPS with Open MPI), or
    exits saying why."""
    if peer == "LAMMPS":
        if lammps_deck.lammps_executable() is None:
            report.install_debian("LAMMPS", ["lammps", "openmpi-bin"],
                                  lammps_deck.lammps_executable)
    elif OPTIONAL[peer].executable() is None:
        OPTIONAL[peer].install()


def heading(peers: list[str]) -> str:
    """'graindem and LAMMPS', 'graindem, LAMMPS and Yade', ..."""
    codes = ["graindem", *peers]
    return " and ".join(codes) if len(codes) == 2 else ", ".join(codes[:-1]) + " and " + codes[-1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--steps", type=int, default=5000, help="steps per run, N = 4096")
    ap.add_argument("--large-steps", type=int, default=1000, help="steps per run, N = 32768")
    ap.add_argument("--scenes", nargs="*", default=["S-Hertz:4096", "S-linear:4096",
                                                     "S-Hertz:32768"])
    ap.add_argument("--liggghts", action="store_true",
                    help="time LIGGGHTS as well (installed from the Debian package if absent)")
    ap.add_argument("--yade", action="store_true",
                    help="time Yade as well (installed from the Debian package if absent)")
    ap.add_argument("--no-write", action="store_true", help="do not touch BENCHMARKS.md")
    args = ap.parse_args()
    peers = ["LAMMPS", *(["LIGGGHTS"] if args.liggghts else []), *(["Yade"] if args.yade else [])]
    for peer in peers:
        install(peer)
    machine = f"{report.machine()}. {report.ceiling_note()}"
    print(machine, flush=True)
    rows, statics, reps = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for item in args.scenes:
            name, n = item.split(":")
            n = int(n)
            steps = args.steps if n <= 4096 else args.large_steps
            r, s, k = run_scene(name, n, steps, args.reps, Path(tmp), peers)
            rows += r
            statics += [f"- {name}, N = {n}: {line}" for line in s]
            reps.append(k)
    order = ", ".join(f"{c} 1 and 2 {UNIT[c]}" for c in ["graindem", *peers])
    body = "\n".join([
        f"## {heading(peers)} side by side (`benchmarks/peers.py`)",
        "",
        f"Machine: {machine}. LAMMPS 29Sep2021 (Debian), classic granular styles; "
        + "".join(f"{OPTIONAL[p].NOTE} " for p in peers if p in OPTIONAL)
        + "graindem release build. Particle-steps per second = N × steps / loop time, best / "
        f"median / slowest of {args.reps} round-robin runs ({order}, then the same backwards, "
        "repeated). The machine is shared with other work: only the ratios of one run are "
        "meaningful.",
        "",
        "Same static configuration in every code before timing (contact pressure from the pair "
        "virial, contacts = touching pairs):",
        "",
        *statics,
        "",
        table(rows),
        "",
        ratios(rows),
        "",
        "Each repetition's cache-line round trip between the two cores, measured just before it, "
        "with the 1 → 2 speed-ups of that repetition ("
        + " / ".join(f"{c} {UNIT[c]}" for c in ["graindem", *peers])
        + "): the two threads of one simulation share written data, MPI ranks exchange copies.",
        "",
        *reps,
    ])
    print(body)
    if not args.no_write:
        report.write_section("peers", body)


if __name__ == "__main__":
    main()
