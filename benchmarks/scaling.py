"""Cost per particle-step and memory per particle against N (S-Hertz, 1 and 2 threads).

N = 1000 is its own prepared packing; the larger ones tile the S-Hertz N = 4096 packing
(`packings.py`), so every N has the same local structure; N = 16384 (2 × 2 × 1 tiles) is the
first size at or above 10⁴, where the spread of the cost is taken from. Each N runs in a fresh
process: its resident memory is read before and after building the 1-thread simulation (RSS
growth per particle: engine state, neighbour lists, springs, and the Python wrapper's copies),
then the 1-thread and the 2-thread simulations are timed alternately, `--reps` times each. The
table goes into the `scaling` section of BENCHMARKS.md.

    python benchmarks/scaling.py [--reps 3] [--max-n 1048576] [--particle-steps 4e7]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import packings  # noqa: E402
import report  # noqa: E402

TILES = {
    4096: (1, 1, 1),
    16384: (2, 2, 1),
    32768: (2, 2, 2),
    110592: (3, 3, 3),
    262144: (4, 4, 4),
    512000: (5, 5, 5),
    1048576: (8, 8, 4),
}


def _rss() -> int:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    import resource

    return pages * resource.getpagesize()


def _packing(n: int) -> packings.Packing:
    if n == 1000:
        return packings.packing(packings.S_HERTZ, 1000)
    return packings.packing(packings.S_HERTZ, 4096).tiled(TILES[n])


def child(n: int, reps: int, particle_steps: float) -> dict:
    """Runs in the measuring process; returns its numbers as a dict."""
    import gc

    p = _packing(n)
    spec = packings.S_HERTZ
    gc.collect()
    before = _rss()
    one = packings.simulation(p, spec, threads=1)
    one.pressure()
    gc.collect()
    memory = (_rss() - before) / n
    two = packings.simulation(p, spec, threads=2)
    two.pressure()
    steps = max(10, int(particle_steps / n))
    seconds: dict[int, list[float]] = {1: [], 2: []}
    trips = []
    for _ in range(reps):
        trips.append(report.round_trip_ns())
        for threads, sim in ((1, one), (2, two)):
            t0 = time.perf_counter()
            sim.run(steps)
            seconds[threads].append(time.perf_counter() - t0)
    z = 2.0 * len(one.contacts()["i"]) / n
    return {"n": n, "steps": steps, "memory": memory, "z": z, "seconds": seconds,
            "trip": statistics.median(trips)}


def cost_spread(rows: list[dict], from_n: int = 10_000) -> list[str]:
    """One line per thread count: the largest over the smallest median cost per particle-step
    among the rows (in increasing N) with N ≥ ``from_n``, or why there is none."""
    ref = [r for r in rows if r["n"] >= from_n]
    out = []
    for th in ("1", "2"):
        costs = [1.0 / report.Timing(r["n"], r["steps"], tuple(r["seconds"][th])).median
                 for r in ref]
        if len(costs) >= 2:
            out.append(f"{th} thread(s): largest/smallest cost for N = {ref[0]['n']}–"
                       f"{ref[-1]['n']} = {max(costs) / min(costs):.2f}")
        else:
            out.append(f"{th} thread(s): the spread of the cost needs two sizes N ≥ "
                       f"{from_n} (this run has {len(costs)})")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--max-n", type=int, default=1048576)
    ap.add_argument("--particle-steps", type=float, default=4e7,
                    help="particle-steps per timed run (steps = this / N, at least 10)")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--no-write", action="store_true", help="do not touch BENCHMARKS.md")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.reps, args.particle_steps)))
        return
    machine = report.machine()
    print(machine, flush=True)
    packings.packing(packings.S_HERTZ, 4096)
    packings.packing(packings.S_HERTZ, 1000)
    rows = []
    for n in [1000, *TILES]:
        if n > args.max_n:
            continue
        out = subprocess.run([sys.executable, __file__, "--child", str(n), "--reps",
                              str(args.reps), "--particle-steps", str(args.particle_steps)],
                             capture_output=True, text=True, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(r)
        t1 = report.Timing(n, r["steps"], tuple(r["seconds"]["1"]))
        t2 = report.Timing(n, r["steps"], tuple(r["seconds"]["2"]))
        print(f"N = {n:8d}: {1e9 / t1.median:6.1f} ns/particle-step (1 thread), "
              f"{1e9 / t2.median:6.1f} (2 threads), {r['memory']:.0f} B/particle, "
              f"z = {r['z']:.3f}", flush=True)
    lines = ["| N | z | steps × runs | ns per particle-step, 1 thread (median / best) | "
             "2 threads (median / best) | 1→2 speed-up (median) | round trip [ns] | "
             "memory [B/particle] |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        n = r["n"]
        t1 = report.Timing(n, r["steps"], tuple(r["seconds"]["1"]))
        t2 = report.Timing(n, r["steps"], tuple(r["seconds"]["2"]))
        lines.append(f"| {n} | {r['z']:.3f} | {r['steps']} x {len(t1.seconds)} | "
                     f"{1e9 / t1.median:.1f} / {1e9 / t1.best:.1f} | "
                     f"{1e9 / t2.median:.1f} / {1e9 / t2.best:.1f} | "
                     f"{t2.median / t1.median:.2f} | {r['trip']:.0f} | {r['memory']:.0f} |")
    spread = cost_spread(rows)
    body = "\n".join([
        "## Cost per particle-step against N (`benchmarks/scaling.py`)",
        "",
        f"Machine: {machine}. S-Hertz (Hertz–Mindlin, μ = 0.3, static packing; N > 4096 tile "
        "the 4096 packing). Memory: resident-set growth when the 1-thread simulation is "
        "built, divided by N. Round trip: the time a cache line takes between the two cores "
        "(`report.round_trip_ns`), median of the readings before each repetition; what the "
        "two threads of a small scene gain went with it in some measurements and not in others "
        "(`docs/decisions.md`). The machine is shared: compare within a row or a column of one "
        "run.",
        "",
        *lines,
        "",
        *[f"- {s}" for s in spread],
    ])
    print(body)
    if not args.no_write:
        report.write_section("scaling", body)


if __name__ == "__main__":
    main()
