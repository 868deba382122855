"""The peers' scenes in Yade, for `peers.py --yade`.

Yade (the Debian package, 2023.02a) runs a Python script of its own: this module writes the
packing (centres, radii, periodic cell) and the scene's parameters beside a fixed script, runs
`yade -jN -n -x`, and reads back one line of results as a `lammps_deck.LammpsResult`, so that
`peers.py` treats it as it treats the other peers.

- S-Hertz: `FrictMat` (E = 2G(1 + ν) = 69.6 GPa, ν = 0.2, tan φ = μ = 0.3) with
  `Ip2_FrictMat_FrictMat_MindlinPhys` and `Law2_ScGeom_MindlinPhys_Mindlin`: Hertz–Mindlin with
  the same k_n = 4/3 E* sqrt(R* δ) as graindem, dashpots from a restitution of 0.9 (as in the
  peers' table) instead of graindem's viscosity.
- S-linear: `ViscElMat` with `Law2_ScGeom_ViscElPhys_Basic`. Yade combines the two materials'
  k_n and c_n in series (k₁k₂/(k₁ + k₂)), so each material gets twice graindem's pair values:
  the same k_n = 1e8 N/m and dashpot, frictionless.

The state as written is measured after a first step in which every body is held
(`blockedDOFs`), so forces and stress (Love–Weber, `utils.getStress`, compression negative,
hence the sign) belong to the written positions; then the bodies are freed and the timed steps
run. Contact pressure and contact count agree with graindem's to round-off.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import report

from graindem.io import lammps_deck

EXECUTABLE = "yade"
RESTITUTION = 0.9
"""The S-Hertz restitution coefficient (normal and tangential) Yade derives its dashpots from."""

STYLE = {"S-Hertz": "FrictMat Mindlin", "S-linear": "ViscElMat"}
"""The contact model of each scene, as the benchmark's tables name it."""

WORKERS = "OpenMP threads"
"""What the benchmark's 1 and 2 count."""

NOTE = ("Yade 2023.02a (Debian) on the same packing, with the same springs and its own Hertz "
        f"dashpots (from a restitution of {RESTITUTION}; `benchmarks/yade_peer.py`; stress by "
        "Love–Weber, `utils.getStress`).")
"""What the benchmark's section says of this peer."""

MARK = "GRAINDEM_PEER "

SCRIPT = r'''
import json, math, time
import numpy as np
from yade import utils

p = json.load(open("params.json"))
scene = np.load("scene.npz")
O.periodic = True
O.cell.hSize = Matrix3(*[float(v) for v in scene["box"].flatten()])
if p["model"] == "hertz":
    mat = FrictMat(young=p["young"], poisson=p["poisson"],
                   frictionAngle=math.atan(p["friction"]), density=p["density"])
    phys = Ip2_FrictMat_FrictMat_MindlinPhys(en=p["restitution"], es=p["restitution"])
    law = Law2_ScGeom_MindlinPhys_Mindlin()
else:
    mat = ViscElMat(kn=p["kn"], ks=0.0, cn=p["cn"], cs=0.0, frictionAngle=0.0,
                    density=p["density"])
    phys = Ip2_ViscElMat_ViscElMat_ViscElPhys()
    law = Law2_ScGeom_ViscElPhys_Basic()
m = O.materials.append(mat)
for x, r in zip(scene["position"], scene["radius"]):
    O.bodies.append(utils.sphere([float(c) for c in x], float(r), material=m))
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb()], verletDist=p["skin"]),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [phys], [law]),
    NewtonIntegrator(damping=0.0),
]
O.dt = p["dt"]


def row(step):
    s = utils.getStress()
    stress = [-s[0, 0], -s[1, 1], -s[2, 2], -s[0, 1], -s[0, 2], -s[1, 2]]
    return {"step": step, "pressure": sum(stress[:3]) / 3.0, "stress": stress,
            "contacts": sum(1 for i in O.interactions if i.isReal),
            "kinetic_energy": utils.kineticEnergy()}


for b in O.bodies:
    b.state.blockedDOFs = "xyzXYZ"
O.step()
initial = row(0)
for b in O.bodies:
    b.state.blockedDOFs = ""
t0 = time.perf_counter()
O.run(p["steps"], True)
seconds = time.perf_counter() - t0
print("%s%s" % (p["mark"], json.dumps({"initial": initial, "final": row(p["steps"]),
                                        "seconds": seconds, "atoms": len(O.bodies)})),
      flush=True)
'''


def executable() -> str | None:
    """Path of the Yade executable, or None when it is not installed."""
    return shutil.which(EXECUTABLE)


def install() -> None:
    """Installs Yade from the Debian package, or exits saying why."""
    report.install_debian("Yade", ["yade"], executable)


def parameters(scene: str, spec, *, dt: float, skin: float, steps: int) -> dict:
    """What the script reads from ``params.json`` for ``scene``."""
    mat = spec.material
    common = {"dt": dt, "skin": skin, "steps": steps, "density": mat.density, "mark": MARK}
    if scene == "S-Hertz":
        return {**common, "model": "hertz", "young": mat.youngs_modulus, "poisson": mat.poisson,
                "friction": mat.friction, "restitution": RESTITUTION}
    if scene == "S-linear":
        if mat.friction != 0.0:
            raise ValueError(f"scene: S-linear is frictionless, not μ = {mat.friction}")
        return {**common, "model": "linear", "kn": 2.0 * mat.stiffness, "cn": 2.0 * mat.damping}
    raise ValueError(f"scene: {scene!r} is neither S-Hertz nor S-linear")


def write(scene: str, spec, sim, directory: Path, *, steps: int) -> Path:
    """Writes the script, ``scene.npz`` (the state of ``sim``) and ``params.json`` into
    ``directory``; returns the script's path."""
    directory.mkdir(parents=True, exist_ok=True)
    np.savez(directory / "scene.npz", position=sim.position, radius=sim.radius, box=sim.box)
    params = parameters(scene, spec, dt=sim.dt, skin=sim.skin, steps=steps)
    (directory / "params.json").write_text(json.dumps(params))
    script = directory / "yade_scene.py"
    script.write_text(SCRIPT)
    return script


def _row(d: dict) -> lammps_deck.ThermoRow:
    return lammps_deck.ThermoRow(step=d["step"], pressure=d["pressure"],
                                 stress=tuple(d["stress"]), contacts=d["contacts"],
                                 kinetic_energy=d["kinetic_energy"])


def parse_output(text: str, threads: int, steps: int) -> lammps_deck.LammpsResult:
    """The script's result line in ``text`` as a result with two loops: the state as written
    (no step) and the timed run."""
    lines = [line for line in text.splitlines() if line.startswith(MARK)]
    if not lines:
        raise ValueError(f"output: holds no line starting {MARK.strip()!r}")
    d = json.loads(lines[-1][len(MARK):])
    first = _row(d["initial"])
    return lammps_deck.LammpsResult(loops=(
        lammps_deck.Loop(rows=(first,), seconds=0.0, ranks=threads, steps=0, atoms=d["atoms"]),
        lammps_deck.Loop(rows=(first, _row(d["final"])), seconds=d["seconds"], ranks=threads,
                         steps=steps, atoms=d["atoms"]),
    ), log=text)


def run(script: Path, threads: int, timeout: float = 3600) -> lammps_deck.LammpsResult:
    """Runs a script written by :func:`write` on ``threads`` OpenMP threads."""
    exe = executable()
    if exe is None:
        raise ValueError(f"{EXECUTABLE}: not on the PATH")
    params = json.loads((script.parent / "params.json").read_text())
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    out = subprocess.run([exe, f"-j{threads}", "-n", "-x", script.name], cwd=script.parent,
                         capture_output=True, text=True, timeout=timeout, env=env)
    if out.returncode != 0:
        raise RuntimeError(f"Yade failed ({out.returncode}): {out.stdout[-2000:]}"
                           f"{out.stderr[-2000:]}")
    return parse_output(out.stdout, threads, params["steps"])


def runner(scene: str, spec, sim, deck: lammps_deck.Deck, steps: int
           ) -> Callable[[int], lammps_deck.LammpsResult]:
    """Writes the script of ``scene`` (the state of ``sim``) beside ``deck``; returns the
    function of the thread count that runs it."""
    script = write(scene, spec, sim, deck.directory / "yade", steps=steps)
    return lambda threads: run(script, threads)
