"""Shared pieces of the benchmark scripts: the machine, timing statistics, installing a peer code
from Debian, and writing a script's section of ``BENCHMARKS.md`` (between
``<!-- name:begin -->`` and ``<!-- name:end -->``)."""

from __future__ import annotations

import datetime
import multiprocessing
import os
import platform
import re
import shlex
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BENCHMARKS_MD = ROOT / "BENCHMARKS.md"


def install_debian(name: str, packages: list[str], found: Callable[[], str | None]) -> None:
    """Installs ``packages`` with apt-get for ``name``, which the caller found absent; exits
    saying why when apt-get fails or ``found()`` (its path, or None) still finds nothing."""
    print(f"{name} is absent: installing the Debian packages {' '.join(packages)}", flush=True)
    for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", *packages]):
        try:
            subprocess.run(cmd, check=True)
        except (OSError, subprocess.CalledProcessError) as e:
            sys.exit(f"{name} could not be installed ({' '.join(cmd)}: {e})")
    if found() is None:
        sys.exit(f"{name} was installed but is still not on PATH")


def machine() -> str:
    """CPU model, core count and load, from lscpu and /proc/loadavg."""
    model, cores = platform.processor() or "?", os.cpu_count()
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        m = re.search(r"^Model name:\s*(.+)$", out, re.M)
        model = m.group(1).strip() if m else model
        c = re.search(r"^CPU\(s\):\s*(\d+)$", out, re.M)
        cores = int(c.group(1)) if c else cores
    except (OSError, subprocess.CalledProcessError):
        pass
    try:
        load = Path("/proc/loadavg").read_text().split()[:3]
    except OSError:
        load = ["?"]
    return f"{model}, {cores} cores; load average at start {' '.join(load)}"


def _spin(n: int) -> float:
    """A pure arithmetic loop (no memory traffic): the work of one core."""
    x = 1.0
    for _ in range(n):
        x = x * 0.999999 + 1e-7
    return x


def _timed_spin(n: int) -> float:
    t0 = time.perf_counter()
    _spin(n)
    return time.perf_counter() - t0


def core_ceiling(n: int = 4_000_000) -> float:
    """Throughput of two processes running an arithmetic loop at once, relative to one.

    2.0 on two free cores. On a virtual machine whose two cores share physical cores with other
    work this falls below 2: it bounds the 1 → 2 thread speed-up any code can show in that run.
    """
    with multiprocessing.get_context("fork").Pool(2) as pool:
        pool.map(_timed_spin, [n // 10, n // 10])  # start-up
        single = min(pool.apply(_timed_spin, (n,)) for _ in range(2))
        double = min(max(pool.map(_timed_spin, [n, n])) for _ in range(2))
    return 2.0 * single / double


def round_trip_ns() -> float:
    """Median of three measurements of the time a cache line takes to pass from one core to the
    other and back (``graindem.core_round_trip_ns``).

    Two independent processes share no written data, so the core ceiling does not see this; the
    two threads of one simulation do. On the virtual machine of ``BENCHMARKS.md`` the round trip
    moves between ~100 and ~450 ns within seconds; the speed of a two-thread step of a small
    scene went with it in some measurements and not in others (``docs/decisions.md``), so a
    reading describes its own moment only.
    """
    import graindem

    graindem.core_round_trip_ns(1000)  # both threads started and on their cores
    return statistics.median(graindem.core_round_trip_ns(50_000) for _ in range(3))


def ceiling_note() -> str:
    """One sentence with the measured two-core ceiling and cross-core round trip, for the
    machine line of a section."""
    c = core_ceiling()
    return (f"Two-core ceiling measured at start: {c:.2f}× (an arithmetic loop in two processes "
            "at once against one; 2.00 on two free cores); cache-line round trip between the "
            f"two cores {round_trip_ns():.0f} ns")


def command() -> str:
    return "python " + " ".join(shlex.quote(a) for a in [os.path.relpath(sys.argv[0], ROOT),
                                                          *sys.argv[1:]])


@dataclass(frozen=True)
class Timing:
    """Repeated timings of ``steps`` steps of ``n`` particles."""

    n: int
    steps: int
    seconds: tuple[float, ...]

    def rates(self) -> list[float]:
        return sorted(self.n * self.steps / s for s in self.seconds)

    @property
    def best(self) -> float:
        return self.rates()[-1]

    @property
    def median(self) -> float:
        return statistics.median(self.rates())

    @property
    def slowest(self) -> float:
        return self.rates()[0]

    def paired(self, other: Timing) -> float:
        """Median over repetitions k of (rate of run k here) / (rate of run k of ``other``).

        The scripts time their variants round-robin, so run k of each lies within seconds of
        the others, while the host's speed drifts by up to a factor of two over minutes: a
        ratio taken within each round cancels that drift, a ratio of two medians does not.
        """
        return statistics.median(self.n * self.steps * b / (other.n * other.steps * a)
                                 for a, b in zip(self.seconds, other.seconds, strict=True))

    def ms_per_step(self) -> tuple[float, float]:
        """(minimum, median) milliseconds per step."""
        return 1e3 * self.n / self.best, 1e3 * self.n / self.median


def mega(x: float) -> str:
    return f"{x / 1e6:.2f} M"


def write_section(name: str, body: str) -> None:
    """Replaces (or appends) the section ``name`` of BENCHMARKS.md."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    block = f"{begin}\n{body.rstrip()}\n\n_Written {stamp} by `{command()}`._\n{end}"
    text = BENCHMARKS_MD.read_text() if BENCHMARKS_MD.exists() else "# Benchmarks\n"
    if begin in text and end in text:
        a, b = text.index(begin), text.index(end) + len(end)
        text = text[:a] + block + text[b:]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    BENCHMARKS_MD.write_text(text)
