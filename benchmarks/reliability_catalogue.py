"""The tables of docs/reliability.md: what graindem answers to bad input, and what a dense
frictional packing costs in memory.

``inputs``: every entry of :data:`CASES` puts one field of a valid scene (two spheres of the
linear glass of Table 5.1, touching, in a periodic 20 mm box, Δt = 1e-8 s) at or beyond its
valid range,
builds ``graindem.Simulation`` with it and, when that succeeds, runs 20 steps; the table lists
the outcome (ValueError, InstabilityError, or accepted) and the message. Any other exception is
a bug and makes the script exit non-zero.

``memory``: builds periodic tilings of a prepared dense frictional packing (300 spheres at
ν = 0.59 from benchmarks/soak.py, tiled k³ times) in a fresh process each, and reads VmRSS and
VmHWM of /proc/self/status before and after ``Simulation(...)`` and after its first steps.

Run: ``python benchmarks/reliability_catalogue.py inputs memory`` rewrites the two tables between
their markers in docs/reliability.md.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import graindem
from graindem import LINEAR_GLASS, Bond, InstabilityError, Material, Simulation, UnitSystem

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "reliability.md"
NAN, INF = float("nan"), float("inf")


def base() -> dict:
    """The valid scene every case starts from."""
    return {
        "radius": [1e-3, 1e-3],
        "position": [[5e-3, 5e-3, 5e-3], [6.999e-3, 5e-3, 5e-3]],
        "velocity": [[0.1, 0, 0], [-0.1, 0, 0]],
        "materials": [LINEAR_GLASS],
        "law": "linear",
        "dt": 1e-8,
        "box": [0.02, 0.02, 0.02],
    }


# (field, shown value, the value)
CASES: list[tuple[str, str, object]] = [
    ("radius", "[nan, 1e-3]", [NAN, 1e-3]),
    ("radius", "[0, 1e-3]", [0.0, 1e-3]),
    ("radius", "[-1e-3, 1e-3]", [-1e-3, 1e-3]),
    ("radius", "[inf, 1e-3]", [INF, 1e-3]),
    ("radius", "[1e300, 1e-3]", [1e300, 1e-3]),
    ("radius", "[1e-300, 1e-3]", [1e-300, 1e-3]),
    ("radius", "[]", []),
    ("radius", "1e-3 (a scalar)", 1e-3),
    ("radius", "[[1e-3], [1e-3]]", [[1e-3], [1e-3]]),
    ("radius", "['a', 'b']", ["a", "b"]),
    ("radius", "['1e-3', '1e-3'] (numeric strings)", ["1e-3", "1e-3"]),
    ("radius", "[1e-3, [1e-3]] (ragged)", [1e-3, [1e-3]]),
    ("radius", "[1e-3, 1e-3, 1e-3] (3 for 2 positions)", [1e-3] * 3),
    ("position", "[[nan, 0, 0], ...]", [[NAN, 0, 0], [7e-3, 5e-3, 5e-3]]),
    ("position", "[[inf, 0, 0], ...]", [[INF, 0, 0], [7e-3, 5e-3, 5e-3]]),
    ("position", "shape (2, 2)", [[0, 0], [1, 1]]),
    ("position", "shape (6,)", [0.0] * 6),
    ("position", "complex array", np.zeros((2, 3), complex) + 1j),
    ("position", "ragged rows", [[0, 0, 0], [0, 0]]),
    ("position", "'abc'", "abc"),
    ("position", "both at the same centre", [[5e-3] * 3, [5e-3] * 3]),
    ("position", "1e306 m (overflows in mm)", [[1e306, 0, 0], [0, 0, 0]]),
    ("velocity", "[[nan, 0, 0], ...]", [[NAN, 0, 0], [0, 0, 0]]),
    ("velocity", "3 rows for 2 spheres", np.zeros((3, 3))),
    ("velocity", "1e300 m/s", [[1e300, 0, 0], [0, 0, 0]]),
    ("angular_velocity", "[[0, -inf, 0], ...]", [[0, -INF, 0], [0, 0, 0]]),
    ("mass", "[0, 1e-6]", [0.0, 1e-6]),
    ("mass", "[5e-324, 1e-6] (1/m overflows)", [5e-324, 1e-6]),
    ("mass", "['m', 'm']", ["m", "m"]),
    ("material", "[0, 1] with one material", [0, 1]),
    ("material", "[-1, 0]", [-1, 0]),
    ("material", "[0.0, 0.0] (floats)", [0.0, 0.0]),
    ("materials", "[]", []),
    ("materials", "[5]", [5]),
    ("materials", "5", 5),
    ("materials", "None", None),
    ("materials", "Hertz law with a linear-only material", [LINEAR_GLASS]),
    ("fixed", "[2, 2]", [2, 2]),
    ("fixed", "[{}, {}]", [{}, {}]),
    ("fixed", "[True] (1 for 2)", [True]),
    ("dt", "0", 0.0),
    ("dt", "-1e-8", -1e-8),
    ("dt", "nan", NAN),
    ("dt", "inf", INF),
    ("dt", "'1e-8'", "1e-8"),
    ("dt", "None", None),
    ("dt", "10**400", 10**400),
    ("dt", "1e-6 (above the stability limit)", 1e-6),
    ("max_overlap_fraction", "0", 0.0),
    ("max_overlap_fraction", "1e-12 (any contact trips it)", 1e-12),
    ("background_damping", "-0.1", -0.1),
    ("background_damping", "nan", NAN),
    ("rotational_damping", "-1e-9", -1e-9),
    ("rotational_damping", "inf", INF),
    ("skin", "-1e-4", -1e-4),
    ("skin", "1e300", 1e300),
    ("law", "'LINEAR'", "LINEAR"),
    ("law", "5", 5),
    ("law", "numpy array of names", np.array(["linear", "hertz"])),
    ("tangential", "'coulomb'", "coulomb"),
    ("attraction", "None", None),
    ("integrator", "'rk4'", "rk4"),
    ("integrator", "5", 5),
    ("gravity", "(0, 0)", (0, 0)),
    ("gravity", "(nan, 0, 0)", (NAN, 0, 0)),
    ("gravity", "'abc'", "abc"),
    ("box", "(0, 1, 1)", (0, 1, 1)),
    ("box", "(-1, 1, 1)", (-1, 1, 1)),
    ("box", "(nan, 1, 1)", (NAN, 1, 1)),
    ("box", "left-handed 3x3", [[1, 0, 0], [0, 1, 0], [0, 0, -1]]),
    ("box", "(1e-3,)*3 (smaller than the spheres)", (1e-3,) * 3),
    ("box", "(1e300,)*3 (volume overflows)", (1e300,) * 3),
    ("box", "'abc'", "abc"),
    ("threads", "-1", -1),
    ("threads", "100000", 100_000),
    ("threads", "2**70", 2**70),
    ("threads", "1.5", 1.5),
    ("units", "'SI'", "SI"),
    ("bonds", "Bond(0, 2) with 2 spheres", [Bond(0, 2, 1.0, 1e-3)]),
    ("bonds", "Bond(0, 0)", [Bond(0, 0, 1.0, 1e-3)]),
    ("bonds", "stiffness -1", [Bond(0, 1, -1.0, 1e-3)]),
    ("bonds", "rest_length nan", [Bond(0, 1, 1.0, NAN)]),
    ("bonds", "5", 5),
    ("bonds", "[(0, 1, 1.0, 1e-3)] (a tuple)", [(0, 1, 1.0, 1e-3)]),
]

# Cases whose scene needs another field changed as well.
CONTEXT = {
    "Hertz law with a linear-only material": {"law": "hertz"},
}
# Calls on a built simulation: (call, shown argument, function of the simulation).
CALLS: list[tuple[str, str, object]] = [
    ("run", "steps = -1", lambda s: s.run(-1)),
    ("run", "steps = 1.5", lambda s: s.run(1.5)),
    ("run", "steps = 2**70", lambda s: s.run(2**70)),
    ("run", "chunk = None", lambda s: s.run(10, chunk=None)),
    ("run_for", "duration = nan", lambda s: s.run_for(NAN)),
    ("dt", "= -1", lambda s: setattr(s, "dt", -1.0)),
    ("dt", "= 1e-3 (above the limit)", lambda s: setattr(s, "dt", 1e-3)),
    ("position", "= NaN array", lambda s: setattr(s, "position", np.full((2, 3), NAN))),
    ("velocity", "= 3 rows", lambda s: setattr(s, "velocity", np.zeros((3, 3)))),
    ("velocity_gradient", "= 'abc'", lambda s: setattr(s, "velocity_gradient", "abc")),
    ("velocity_gradient", "= 1e300 I, then run", lambda s: (
        setattr(s, "velocity_gradient", np.eye(3) * 1e300), s.run(1))),
    ("deform_box_to", "a singular box", lambda s: s.deform_box_to(np.zeros((3, 3)))),
    ("deform_box_to", "a box thinner than the spheres", lambda s: s.deform_box_to(
        np.diag([0.02, 0.02, 3e-3]))),
    ("import_state", "neighbour reference NaN", lambda s: s._engine.import_state(
        {**s._engine.export_state(), "neighbor_reference": np.full((2, 3), NAN)})),
    ("import_state", "a string", lambda s: s._engine.import_state("state")),
    ("import_state", "'time' missing", lambda s: s._engine.import_state(
        {k: v for k, v in s._engine.export_state().items() if k != "time"})),
    ("Engine.run", "steps = -1 (native)", lambda s: s._engine.run(-1)),
    ("Engine.dt", "= 'x' (native)", lambda s: setattr(s._engine, "dt", "x")),
]
MATERIAL_CASES: list[tuple[str, str, dict]] = [
    ("density", "0", {"density": 0.0}),
    ("density", "10**400", {"density": 10**400}),
    ("poisson", "0.7", {"poisson": 0.7, "shear_modulus": 1e9}),
    ("friction", "-0.1", {"friction": -0.1}),
    ("friction_dynamic", "0.6 > friction 0.5", {"friction": 0.5, "friction_dynamic": 0.6}),
    ("stiffness", "'1e8'", {"stiffness": "1e8"}),
    ("stiffness", "1e300 (the pair mean overflows)", {"stiffness": 1e300}),
]

UNIT_CASES: list[tuple[str, dict]] = [
    ("mass = 0", {"mass": 0.0}),
    ("length = 10**400", {"length": 10**400}),
    ("mass = 102906, length = 590331, time = 2.976e-154 (the energy scale underflows)",
     {"mass": 102906, "length": 590331.0, "time": 2.976410060560653e-154}),
]


def outcome(call) -> tuple[str, str]:
    """('ValueError' | 'InstabilityError' | 'accepted', message); anything else raises."""
    try:
        call()
    except InstabilityError as e:
        return "InstabilityError", str(e)
    except ValueError as e:
        return "ValueError", str(e)
    return "accepted", ""


def build_and_run(kw: dict):
    def call():
        sim = Simulation(**kw)
        sim.run(20)
        x, v = sim.position, sim.velocity
        if not (np.isfinite(x).all() and np.isfinite(v).all()):
            raise AssertionError(f"non-finite state without an error: {kw}")
    return call


def _cell(text: str, width: int = 150) -> str:
    text = text.replace("|", "\\|").replace("\n", " ")
    return text if len(text) <= width else text[: width - 3] + "..."


def inputs_table() -> str:
    rows = ["| field | value | outcome | message |", "| --- | --- | --- | --- |"]
    for field, shown, value in CASES:
        kw = base()
        kw.update(CONTEXT.get(shown, {}))
        kw[field] = value
        kind, msg = outcome(build_and_run(kw))
        rows.append(f"| `{field}` | `{_cell(shown, 50)}` | {kind} | {_cell(msg)} |")
    for call_name, shown, fn in CALLS:
        sim = Simulation(**base())
        kind, msg = outcome(lambda fn=fn, sim=sim: fn(sim))
        rows.append(f"| `{call_name}` | `{_cell(shown, 50)}` | {kind} | {_cell(msg)} |")
    for field, shown, changes in MATERIAL_CASES:
        def call(changes=changes):
            m = Material(**{"name": "m", "density": 2000.0, "stiffness": 1e8, **changes})
            build_and_run({**base(), "materials": [m]})()
        kind, msg = outcome(call)
        rows.append(f"| `Material.{field}` | `{_cell(shown, 50)}` | {kind} | {_cell(msg)} |")
    for shown, kw in UNIT_CASES:
        def call(kw=kw):
            build_and_run({**base(), "units": UnitSystem(**kw)})()
        kind, msg = outcome(call)
        rows.append(f"| `UnitSystem` | `{_cell(shown, 50)}` | {kind} | {_cell(msg)} |")
    return "\n".join(rows)


# ---- memory ----------------------------------------------------------------------------------

MEASURE = r"""
import json, sys
import numpy as np
sys.path.insert(0, {bench!r})
from soak import MATERIAL, rss_bytes
from graindem import LINEAR_GLASS, Simulation

def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024

base = np.load({packing!r})
k, frictional = {k}, {frictional}
r0, x0, h0 = base["radius"], base["position"], base["box"]
shifts = np.array([(a, b, c) for a in range(k) for b in range(k) for c in range(k)], float)
radius = np.tile(r0, len(shifts))
position = (x0[None, :, :] + (shifts @ h0.T)[:, None, :]).reshape(-1, 3)
material = MATERIAL if frictional else MATERIAL.replace(friction=0.0, name="frictionless")
before = rss_bytes()
sim = Simulation(radius=radius, position=position, materials=[material], law="linear",
                 dt=1e-8, box=h0 * k, threads=1)
built = rss_bytes()
sim.run(10)
stepped = rss_bytes()
builds = sim.neighbor_builds
sim.position = sim.position  # a neighbour-list rebuild, whose transient the peak includes
assert sim.neighbor_builds == builds + 1
sim.run(10)
contacts = len(sim.contacts()["i"])
print(json.dumps({{"n": int(sim.n), "frictional": frictional, "before": before,
                  "built": built, "stepped": stepped, "rebuilt": rss_bytes(), "peak": hwm(),
                  "pairs": int(sim._engine.pair_count), "contacts": contacts}}))
"""


def measure_memory(tilings=(7, 10), frictional=(True, False)) -> list[dict]:
    """One fresh process per (k, frictional): N = 300 k³ spheres."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from soak import prepare

    sim = prepare(300)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        packing = Path(tmp) / "packing.npz"
        np.savez(packing, radius=sim.radius, position=sim.position, box=sim.box)
        for fr in frictional:
            for k in tilings:
                code = MEASURE.format(bench=str(ROOT / "benchmarks"), packing=str(packing),
                                      k=k, frictional=fr)
                res = subprocess.run([sys.executable, "-c", code], capture_output=True,
                                     text=True, check=True)
                out.append(json.loads(res.stdout.strip().splitlines()[-1]))
    return out


def memory_table(rows: list[dict]) -> str:
    lines = ["| N | friction | neighbour pairs / N | contacts / N | RSS before [MiB] | "
             "after Simulation() [MiB] | after 10 steps [MiB] | after a rebuild [MiB] | "
             "peak [MiB] | (peak − before)/N [B] |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    mib = 2**20
    for r in rows:
        lines.append(
            f"| {r['n']:,} | {'μ = 0.5' if r['frictional'] else 'none'} | "
            f"{r['pairs'] / r['n']:.2f} | {r['contacts'] / r['n']:.2f} | "
            f"{r['before'] / mib:.0f} | {r['built'] / mib:.0f} | {r['stepped'] / mib:.0f} | "
            f"{r['rebuilt'] / mib:.0f} | {r['peak'] / mib:.0f} | "
            f"{(r['peak'] - r['before']) / r['n']:.0f} |")
    for fr in (True, False):
        pts = sorted((r["n"], r["peak"] - r["before"]) for r in rows if r["frictional"] == fr)
        if len(pts) >= 2:
            (n1, m1), (n2, m2) = pts[0], pts[-1]
            slope = (m2 - m1) / (n2 - n1)
            base = m1 - slope * n1
            lines.append("")
            lines.append(f"{'Frictional' if fr else 'Frictionless'}: peak = {base / 1e6:.2f} MB "
                         f"+ {slope:.0f} B × N (through N = {n1:,} and {n2:,}); 24 GiB hold "
                         f"about {(24 * 2**30 - base) / slope:.3g} spheres.")
    return "\n".join(lines)


def replace_between(text: str, name: str, table: str) -> str:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no {start} ... {end} markers")
    return pattern.sub(lambda _: f"{start}\n{table}\n{end}", text)


def main(argv: list[str]) -> int:
    parts = argv or ["inputs"]
    text = DOC.read_text()
    if "inputs" in parts:
        table = inputs_table()
        print(table)
        text = replace_between(text, "inputs", table)
    if "memory" in parts:
        rows = measure_memory()
        print(json.dumps(rows, indent=1))
        table = memory_table(rows)
        print(table)
        text = replace_between(text, "memory", table)
    DOC.write_text(text)
    print(f"graindem {graindem.__version__}: wrote {DOC}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
