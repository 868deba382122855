"""A graindem scene as a LAMMPS data file and input deck, and a runner that reads the result back.

The deck runs the same physics with LAMMPS's classic granular pair styles (Silbert et al. 2001;
LAMMPS ``pair_gran`` documentation), in ``units si``, ``atom_style sphere``, a periodic box,
``fix nve/sphere`` (velocity Verlet with the same kick–drift–force–kick order as graindem) and
``comm_modify vel yes``. Which style a scene becomes:

============================  ==============================================================
graindem law, tangential      LAMMPS pair style
============================  ==============================================================
linear, none                  ``gran/hooke kn 0 gamma_n 0 0 0``
linear, linear                ``gran/hooke/history kn kt gamma_n gamma_t mu 1``
hertz, none                   ``gran/hertz/history kn 0 gamma_n 0 0 0``
hertz, mindlin                ``gran/hertz/history kn kt gamma_n gamma_t mu 1``
============================  ==============================================================

``attraction='clamped'`` adds the ``limit_damping`` keyword (f_n ≥ 0); 'allowed' leaves the
dashpot free to pull, as graindem's default does.

Elastic constants map exactly:

- linear (thesis eq. 3.3): f_n = k δ, LAMMPS f_n = kn δ, so kn = k [N/m];
- Hertz (thesis eq. 3.12): f_n = E* sqrt(d_eff) δ^{3/2} with d_eff = 4 R_eff,
  R_eff = R_i R_j/(R_i + R_j), E* = 2G/(3(1−ν)) (eq. 3.7); LAMMPS f_n = kn sqrt(R_eff) δ^{3/2},
  so kn = 2 E* [Pa], which equals (4/3) E/(2(1−ν²)), the "4/3 E_eff" of Johnson's k_H;
- tangential springs: linear k_t = kt [N/m]; Mindlin k_t = kt sqrt(R_eff δ) in both codes, so
  kt is graindem's Mindlin factor [Pa]; the tangential lever arm is the full radius in both;
- Coulomb: one μ (graindem's μ_s must equal μ_d).

Damping does not map exactly for polydisperse spheres. LAMMPS multiplies its constants by the
reduced mass m_eff of each pair (and, for Hertz, by sqrt(R_eff δ) for the tangential dashpot too),
graindem's are per material pair:

- linear: graindem γ δ̇, LAMMPS m_eff γ_n δ̇  →  γ_n = γ / m_ref [1/s];
- Hertz: graindem η_H sqrt(d_eff δ) δ̇ = 2 η_H sqrt(R_eff δ) δ̇, LAMMPS m_eff γ_n sqrt(R_eff δ) δ̇
  → γ_n = 2 η_H / m_ref [1/(s·m)];
- tangential: graindem γ_t v_t; LAMMPS m_eff γ_t' v_t (hooke/history) → γ_t' = γ_t / m_ref, or
  m_eff γ_t' sqrt(R_eff δ) v_t (hertz/history) → γ_t' = γ_t / (m_ref sqrt(R_ref δ_ref)).

The reference pair defaults to two particles of the mean mass (m_ref = m̄/2), of the mean radius
(R_ref = r̄/2), at the mean overlap of the current contacts (δ_ref). So the two codes have the
same dashpot for that pair and differ for others; on a configuration at rest the dashpots do
nothing and the forces agree to round-off.

Not expressible in the classic styles, and refused with a ``ValueError`` naming the field: an
open boundary, a deforming box (a velocity gradient), a box matrix that is not upper triangular
or whose tilt exceeds LAMMPS's limit, unlike contact parameters for different materials, Mindlin
springs with the linear law or constant ones with Hertz, μ_s ≠ μ_d, bonds, fixed particles,
gravity, and integrators other than velocity Verlet. Background damping becomes
``fix viscous γ_b`` (f = −γ_b v, as graindem's on a box at rest).

The tangential springs ξ are not in the data file (LAMMPS keeps its shear history in restart
files, not data files): LAMMPS starts every contact with ξ = 0. A scene whose springs are loaded
is written with a ``UserWarning`` naming how many are; its pressure still agrees (f_t ⊥ l), its
deviatoric stress and later motion do not. ``Simulation.clear_springs()`` gives LAMMPS's start.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graindem.portable import sphere_volumes

_FLOAT = "{:.17g}"


def _f(x: float) -> str:
    return _FLOAT.format(float(x))


@dataclass(frozen=True)
class PairStyle:
    """A LAMMPS classic granular pair style with its coefficients (SI)."""

    style: str
    kn: float
    kt: float
    gamma_n: float
    gamma_t: float
    mu: float
    limit_damping: bool

    def command(self) -> str:
        """The ``pair_style`` line."""
        damp_flag = 1 if self.gamma_t > 0 else 0
        line = (f"pair_style {self.style} {_f(self.kn)} {_f(self.kt)} {_f(self.gamma_n)} "
                f"{_f(self.gamma_t)} {_f(self.mu)} {damp_flag}")
        return line + (" limit_damping" if self.limit_damping else "")


@dataclass(frozen=True)
class Deck:
    """Paths of a written deck."""

    directory: Path
    data: Path
    input: Path
    pair_style: PairStyle


@dataclass(frozen=True)
class ThermoRow:
    """One thermo line: step, contact pressure [Pa] and tensor (xx, yy, zz, xy, xz, yz) from
    the pair virial, number of contacts, kinetic energy [J]."""

    step: int
    pressure: float
    stress: tuple[float, float, float, float, float, float]
    contacts: int
    kinetic_energy: float


@dataclass(frozen=True)
class Loop:
    """One ``run``: its thermo rows and LAMMPS's own loop timer."""

    rows: tuple[ThermoRow, ...]
    seconds: float
    ranks: int
    steps: int
    atoms: int


@dataclass(frozen=True)
class LammpsResult:
    """The runs of one deck: ``loops[0]`` is the ``run 0`` on the written state."""

    loops: tuple[Loop, ...]
    log: str

    @property
    def initial(self) -> ThermoRow:
        """The thermo row of the state as written (before any step)."""
        return self.loops[0].rows[0]

    @property
    def timed(self) -> Loop:
        """The stepping run (the last one)."""
        return self.loops[-1]


def _uniform_pair(sim, key: str) -> float:
    table = sim._pair_si[key]
    if not np.all(table == table.flat[0]):
        raise ValueError(
            f"materials: the pair {key} differs between material pairs; LAMMPS's classic "
            "granular styles take one set of coefficients"
        )
    return float(table.flat[0])


def _check_scene(sim) -> np.ndarray:
    if sim.law is None:
        raise ValueError("law: a scene without contacts has no LAMMPS granular pair style")
    h = sim.box
    if h is None:
        raise ValueError("box: the LAMMPS deck needs a periodic box")
    if np.any(sim.velocity_gradient != 0):
        raise ValueError("velocity_gradient: a deforming box is not exported; set it to zero")
    if h[1, 0] != 0 or h[2, 0] != 0 or h[2, 1] != 0:
        raise ValueError(
            "box: LAMMPS needs the first box vector along x and the second in the xy plane "
            "(an upper triangular box matrix)"
        )
    if abs(h[0, 1]) > 0.5 * h[0, 0] or abs(h[0, 2]) > 0.5 * h[0, 0] \
            or abs(h[1, 2]) > 0.5 * h[1, 1]:
        raise ValueError("box: a tilt exceeds half the box length, which LAMMPS refuses")
    if sim.bonds:
        raise ValueError("bonds: bonded springs are not exported")
    if np.any(sim.fixed):
        raise ValueError("fixed: fixed particles are not exported")
    if any(g != 0 for g in sim.gravity):
        raise ValueError("gravity: is not exported; the deck is for periodic packings")
    if sim._engine.integrator != "velocity_verlet":
        raise ValueError(
            f"integrator: = {sim._engine.integrator!r}; fix nve/sphere is velocity Verlet"
        )
    return h


def pair_style(sim, *, reference_mass: float | None = None,
               reference_overlap: float | None = None) -> PairStyle:
    """The classic pair style that runs ``sim``'s contact law (mapping in the module doc).

    Args:
        sim: a :class:`graindem.Simulation`.
        reference_mass: m_ref [kg] of the pair whose dashpots match; default m̄/2.
        reference_overlap: δ_ref [m] for the Hertz tangential dashpot; default the mean overlap
            of the current contacts.
    """
    _check_scene(sim)
    k = _uniform_pair(sim, "stiffness")
    gamma = _uniform_pair(sim, "damping")
    kt = _uniform_pair(sim, "tangential_stiffness")
    gamma_t = _uniform_pair(sim, "tangential_damping")
    mu = _uniform_pair(sim, "friction_static")
    if _uniform_pair(sim, "friction_dynamic") != mu:
        raise ValueError("materials: LAMMPS has one friction coefficient; friction_dynamic "
                         "must equal friction")
    if reference_mass is None:
        reference_mass = 0.5 * float(np.mean(sim.mass))
    if not (math.isfinite(reference_mass) and reference_mass > 0):
        raise ValueError(f"reference_mass: = {reference_mass!r} must be finite and > 0")
    frictionless = sim.tangential == "none"
    if frictionless:
        kt, gamma_t, mu = 0.0, 0.0, 0.0
    if sim.law == "linear":
        if sim.tangential == "mindlin":
            raise ValueError("tangential: 'mindlin' springs with the linear law have no "
                             "classic LAMMPS style")
        style = "gran/hooke" if frictionless else "gran/hooke/history"
        kn = k
        gamma_n = gamma / reference_mass
        gamma_tl = gamma_t / reference_mass
    else:
        if sim.tangential == "linear":
            raise ValueError("tangential: constant springs with the Hertz law have no classic "
                             "LAMMPS style; use 'mindlin'")
        style = "gran/hertz/history"
        kn = 2.0 * k
        gamma_n = 2.0 * gamma / reference_mass
        gamma_tl = 0.0
        if gamma_t > 0:
            if reference_overlap is None:
                overlap = sim.contacts()["overlap"]
                if len(overlap) == 0:
                    raise ValueError("reference_overlap: the scene has no contacts to take a "
                                     "mean overlap from; give one")
                reference_overlap = float(np.mean(overlap))
            if not (math.isfinite(reference_overlap) and reference_overlap > 0):
                raise ValueError(
                    f"reference_overlap: = {reference_overlap!r} must be finite and > 0")
            r_ref = 0.5 * float(np.mean(sim.radius))
            gamma_tl = gamma_t / (reference_mass * math.sqrt(r_ref * reference_overlap))
    return PairStyle(style=style, kn=kn, kt=kt, gamma_n=gamma_n, gamma_t=gamma_tl, mu=mu,
                     limit_damping=sim.attraction == "clamped")


def data_file(sim) -> str:
    """The LAMMPS data file of ``sim`` (atom_style sphere: id type diameter density x y z,
    and a Velocities section: id vx vy vz ωx ωy ωz), every number to 17 significant digits so
    that LAMMPS reads back the same doubles."""
    h = _check_scene(sim)
    x = sim.position
    v = sim.velocity
    w = sim.angular_velocity
    r = sim.radius
    m = sim.mass
    density = m / sphere_volumes(r)
    n = len(r)
    lines = [
        "graindem scene (units si)",
        "",
        f"{n} atoms",
        f"{len(sim.materials)} atom types",
        "",
        f"0 {_f(h[0, 0])} xlo xhi",
        f"0 {_f(h[1, 1])} ylo yhi",
        f"0 {_f(h[2, 2])} zlo zhi",
    ]
    if h[0, 1] != 0 or h[0, 2] != 0 or h[1, 2] != 0:
        lines.append(f"{_f(h[0, 1])} {_f(h[0, 2])} {_f(h[1, 2])} xy xz yz")
    lines += ["", "Atoms # sphere", ""]
    types = sim.material.astype(np.int64) + 1
    for i in range(n):
        lines.append(f"{i + 1} {types[i]} {_f(2.0 * r[i])} {_f(density[i])} "
                     f"{_f(x[i, 0])} {_f(x[i, 1])} {_f(x[i, 2])}")
    lines += ["", "Velocities", ""]
    for i in range(n):
        lines.append(f"{i + 1} {_f(v[i, 0])} {_f(v[i, 1])} {_f(v[i, 2])} "
                     f"{_f(w[i, 0])} {_f(w[i, 1])} {_f(w[i, 2])}")
    return "\n".join(lines) + "\n"


THERMO_LINES = (
    "compute touch all contact/atom",
    "compute ntouch all reduce sum c_touch",
    "variable contacts equal c_ntouch/2",
    "thermo_style custom step c_pr c_pr[1] c_pr[2] c_pr[3] c_pr[4] c_pr[5] c_pr[6] v_contacts ke",
    "thermo_modify format float %.17g norm no",
)
"""The contact count and the thermo table :func:`parse_log` reads, after a pressure compute
``pr`` of the pair virial (LAMMPS and LIGGGHTS alike)."""


def input_deck(sim, style: PairStyle, *, data_name: str, steps: int = 0,
               thermo_every: int | None = None) -> str:
    """The input script: reads ``data_name``, prints the contact pressure and contact count of
    the state as written (``run 0``), then runs ``steps`` steps (timed by LAMMPS's loop
    timer)."""
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ValueError(f"steps: = {steps!r} must be an integer >= 0")
    if thermo_every is None:
        thermo_every = max(steps, 1)
    if isinstance(thermo_every, bool) or not isinstance(thermo_every, int) or thermo_every < 1:
        raise ValueError(f"thermo_every: = {thermo_every!r} must be an integer >= 1")
    skin = sim.skin
    lines = [
        "# graindem scene exported for LAMMPS (classic granular styles, SI units)",
        "units si",
        "atom_style sphere",
        "atom_modify map array",
        "boundary p p p",
        "newton on",
        "comm_modify vel yes",
        f"read_data {data_name}",
        style.command(),
        "pair_coeff * *",
        f"neighbor {_f(skin)} bin",
        "neigh_modify delay 0 every 1 check yes",
        f"timestep {_f(sim.dt)}",
        "fix integrate all nve/sphere",
    ]
    if sim.background_damping > 0:
        lines.append(f"fix background all viscous {_f(sim.background_damping)}")
    lines += [
        "compute pr all pressure NULL pair",
        *THERMO_LINES,
        "thermo 1",
        "run 0",
    ]
    if steps > 0:
        lines += [f"thermo {thermo_every}", f"run {steps}"]
    return "\n".join(lines) + "\n"


def _warn_of_loaded_springs(sim) -> None:
    loaded = int(np.count_nonzero(np.any(sim.contacts()["spring"] != 0, axis=1)))
    if loaded:
        warnings.warn(f"springs: {loaded} contacts carry a tangential spring, which the LAMMPS "
                      "data file cannot hold; LAMMPS starts them at zero (call "
                      "clear_springs() to export that start exactly)", UserWarning, stacklevel=3)


def write_deck(sim, directory, *, name: str = "scene", steps: int = 0,
               thermo_every: int | None = None, reference_mass: float | None = None,
               reference_overlap: float | None = None) -> Deck:
    """Writes ``data.<name>`` and ``in.<name>`` into ``directory`` (created if needed)."""
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise ValueError(f"name: = {name!r} must be letters, digits, '_', '.' or '-'")
    style = pair_style(sim, reference_mass=reference_mass, reference_overlap=reference_overlap)
    _warn_of_loaded_springs(sim)
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    data = d / f"data.{name}"
    deck = d / f"in.{name}"
    data.write_text(data_file(sim))
    deck.write_text(input_deck(sim, style, data_name=data.name, steps=steps,
                               thermo_every=thermo_every))
    return Deck(directory=d, data=data, input=deck, pair_style=style)


_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms",
                   re.M)


def parse_log(text: str) -> LammpsResult:
    """Reads the thermo rows and loop timers of a log written by :func:`input_deck`'s script
    (or by a script with the same ``thermo_style`` in LIGGGHTS, whose header drops the ``c_``
    of the compute and is indented)."""
    loops = []
    lines = text.splitlines()
    rows: list[ThermoRow] = []
    in_table = False
    for line in lines:
        if line.split()[:2] in (["Step", "c_pr"], ["Step", "pr"]):
            in_table, rows = True, []
            continue
        m = _LOOP.match(line)
        if m:
            loops.append(Loop(rows=tuple(rows), seconds=float(m.group(1)),
                              ranks=int(m.group(2)), steps=int(m.group(3)),
                              atoms=int(m.group(4))))
            in_table = False
            continue
        if in_table:
            f = line.split()
            if len(f) != 10:
                continue
            rows.append(ThermoRow(step=int(f[0]), pressure=float(f[1]),
                                  stress=tuple(float(s) for s in f[2:8]),
                                  contacts=int(round(float(f[8]))),
                                  kinetic_energy=float(f[9])))
    if not loops or not loops[0].rows:
        raise ValueError("log: holds no thermo table of a graindem deck")
    return LammpsResult(loops=tuple(loops), log=text)


def lammps_executable(lmp: str = "lmp") -> str | None:
    """Path of the LAMMPS executable, or None when it is not installed."""
    return shutil.which(lmp)


def run(deck: Deck, *, ranks: int = 1, lmp: str = "lmp", timeout: float | None = None
        ) -> LammpsResult:
    """Runs ``deck`` with ``ranks`` MPI ranks (one OpenMP thread each) and parses its log."""
    if isinstance(ranks, bool) or not isinstance(ranks, int) or ranks < 1:
        raise ValueError(f"ranks: = {ranks!r} must be an integer >= 1")
    exe = lammps_executable(lmp)
    if exe is None:
        raise ValueError(f"lmp: {lmp!r} is not on the PATH")
    cmd = [exe, "-in", deck.input.name, "-log", "none", "-echo", "none"]
    if ranks > 1:
        mpirun = shutil.which("mpirun")
        if mpirun is None:
            raise ValueError("ranks: more than one rank needs mpirun")
        extra = ["--allow-run-as-root"] if os.geteuid() == 0 else []
        cmd = [mpirun, *extra, "-np", str(ranks), *cmd]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run(cmd, cwd=deck.directory, capture_output=True, text=True,
                         timeout=timeout, env=env)
    if out.returncode != 0:
        raise RuntimeError(f"LAMMPS failed ({out.returncode}): {out.stdout[-2000:]}"
                           f"{out.stderr[-2000:]}")
    return parse_log(out.stdout)
