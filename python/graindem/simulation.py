"""`Simulation`: a scene of spheres in SI units, stepped by the Rust engine.

The wrapper validates every input in Python (a ``ValueError`` names the field), converts SI to
engine units with a :class:`~graindem.units.UnitSystem` (the thesis's mm/µg/µs by default), builds
the per-material-pair table, and hands flat arrays to the native ``Engine``. Everything it
returns is SI again.

>>> import numpy as np
>>> from graindem import Simulation, LINEAR_GLASS
>>> sim = Simulation(radius=[1e-3, 1e-3], position=[[0, 0, 0], [2.1e-3, 0, 0]],
...                  velocity=[[1, 0, 0], [-1, 0, 0]], materials=[LINEAR_GLASS],
...                  law="linear", dt=1e-8)
>>> sim.run(6000)   # the 0.1 mm gap closes at 50 µs; the contact lasts 0.64 µs
>>> bool(sim.velocity[0, 0] < 0)   # the spheres have bounced
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from graindem import _graindem
from graindem import units as U
from graindem.limits import check_scene
from graindem.materials import Material, pair_parameters
from graindem.portable import cubes, sphere_volumes
from graindem.units import THESIS, UnitSystem

InstabilityError = _graindem.InstabilityError

MAX_OVERLAP_FRACTION = 0.5
"""The default ``max_overlap_fraction`` of a :class:`Simulation`: a run stops when an overlap
exceeds half the smaller radius."""

_PAIR_DIMS = {
    "linear": {
        "stiffness": U.STIFFNESS,
        "damping": U.DAMPING,
    },
    "hertz": {
        "stiffness": U.PRESSURE,
        "damping": U.HERTZ_VISCOSITY,
    },
}
_TANGENTIAL_DIMS = {"linear": U.STIFFNESS, "mindlin": U.MINDLIN, "none": U.STIFFNESS}


def _vectors(name: str, value, n: int | None) -> np.ndarray:
    a = _floats(name, value)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name}: has shape {a.shape}, expected (N, 3)")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name}: has {a.shape[0]} rows, expected {n} "
                         "(one per particle: the length of radius)")
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        i, k = bad[0]
        raise ValueError(f"{name}[{i}][{k}]: = {a[i, k]} must be finite")
    return np.ascontiguousarray(a)


def _scalars(name: str, value, n: int | None, *, positive: bool) -> np.ndarray:
    a = _floats(name, value)
    if a.ndim != 1:
        raise ValueError(f"{name}: has shape {a.shape}, expected (N,)")
    if n is not None and len(a) != n:
        raise ValueError(f"{name}: has length {len(a)}, expected {n} (one per particle)")
    bad = np.flatnonzero(~np.isfinite(a) | ((a <= 0) if positive else (a < 0)))
    if len(bad):
        i = bad[0]
        rule = "finite and > 0" if positive else "finite and >= 0"
        raise ValueError(f"{name}[{i}]: = {a[i]} must be {rule}")
    return np.ascontiguousarray(a)


def _real(value) -> float | None:
    """``value`` as a float if it is a real number (not a bool), else None; an integer beyond
    the float range becomes ±inf."""
    if isinstance(value, bool | np.bool_) or \
            not isinstance(value, int | float | np.integer | np.floating):
        return None
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _positive(name: str, value: float) -> float:
    x = _real(value)
    if x is None or not math.isfinite(x) or x <= 0:
        raise ValueError(f"{name}: = {value!r} must be a finite number > 0")
    return x


def _non_negative(name: str, value: float) -> float:
    x = _real(value)
    if x is None or not math.isfinite(x) or x < 0:
        raise ValueError(f"{name}: = {value!r} must be a finite number >= 0")
    return x


@dataclass(frozen=True)
class Bond:
    """A spring between particles ``i`` and ``j`` (thesis chapter 2): stiffness [N/m], rest
    length [m], dashpot [kg/s]."""

    i: int
    j: int
    stiffness: float
    rest_length: float
    damping: float = 0.0


def _choice(name: str, value, options: tuple) -> None:
    if not any(value is o or (isinstance(value, str) and value == o) for o in options):
        raise ValueError(f"{name}: = {value!r} is not one of {', '.join(map(repr, options))}")


def _array(name: str, value) -> np.ndarray:
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: cannot be read as an array ({e})") from None


def _floats(name: str, value) -> np.ndarray:
    """``value`` as a float64 array; complex numbers, strings and dates are refused rather
    than cast (numpy would drop an imaginary part or parse "1e-3")."""
    try:
        raw = np.asarray(value)
        if raw.dtype.kind in "cUSVMm":
            raise TypeError(f"holds {raw.dtype} values")
        return np.array(raw, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: cannot be read as an array of floats ({e})") from None


def _listed(name: str, value, kind: str) -> list:
    try:
        return list(value)
    except TypeError:
        raise ValueError(f"{name}: = {value!r} must be a sequence of {kind}") from None


def _box_matrix(box) -> np.ndarray | None:
    if box is None:
        return None
    a = _floats("box", box)
    if a.shape == (3,):
        a = np.diag(a)
    if a.shape != (3, 3):
        raise ValueError(f"box: has shape {a.shape}, expected (3,) edge lengths or (3, 3)")
    if not np.all(np.isfinite(a)):
        raise ValueError("box: must be finite")
    with np.errstate(over="ignore"):  # an overflowing volume is refused by the engine
        det = np.linalg.det(a)
    if not det > 0:
        raise ValueError("box: its columns must be a right-handed basis (det > 0)")
    return a


class Simulation:
    """Spheres, their contact law and a domain, in SI units.

    Args:
        radius: (N,) radii [m].
        position: (N, 3) centres [m].
        velocity: (N, 3) [m/s], relative to the affine field of a deforming box; default 0.
        angular_velocity: (N, 3) [rad/s]; default 0.
        materials: the materials; ``material`` indexes into it.
        material: (N,) material index per particle; default all 0.
        mass: (N,) [kg]; default ρ·4/3 π r³ from the material.
        fixed: (N,) bool; fixed particles keep their velocity whatever the force.
        law: 'linear' (eq. 3.3), 'hertz' (eq. 3.12), or None for no contacts (bonded scenes).
        tangential: 'none', 'linear' (constant k_t) or 'mindlin' (k_t ∝ sqrt(R δ)); default
            'linear' when any material has friction > 0, else 'none'.
        attraction: 'allowed' (the thesis's dashpot, which may pull at the end of a contact) or
            'clamped' (f_n ≥ 0).
        dt: time step [s].
        integrator: 'velocity_verlet', 'velocity_verlet_predicted' or 'symplectic_euler'.
        background_damping: γ_b [kg/s] on the velocity relative to the affine field (§3.2.5).
        rotational_damping: γ_rot [kg·m²/s], a torque −γ_rot ω on every particle (0, as in the
            thesis, whose background damping acts on translation alone).
        gravity: [m/s²].
        box: None (open space), three edge lengths, or a (3, 3) matrix whose columns are the box
            vectors [m]: a periodic box.
        skin: neighbour-list skin [m]; default 0.1 ⟨r⟩... (0.1 × mean radius).
        bonds: springs between particles.
        units: engine unit system; default the thesis's mm/µg/µs.
        threads: worker threads (0: all cores, or RAYON_NUM_THREADS; a scene of at most 512
            particles then runs on the calling thread, since its pair pass is one task).
        max_overlap_fraction: a run stops with :class:`InstabilityError` when an overlap exceeds
            this fraction of the smaller radius.
        allow_unstable_dt: accept a ``dt`` above the integrator's stability limit
            (:meth:`stability_limit`); without it such a ``dt`` is a ``ValueError``.
    """

    def __init__(
        self,
        *,
        radius,
        position,
        materials: Sequence[Material],
        law: str | None = "linear",
        dt: float,
        velocity=None,
        angular_velocity=None,
        material=None,
        mass=None,
        fixed=None,
        tangential: str | None = None,
        attraction: str = "allowed",
        integrator: str = "velocity_verlet",
        background_damping: float = 0.0,
        rotational_damping: float = 0.0,
        gravity=(0.0, 0.0, 0.0),
        box=None,
        skin: float | None = None,
        bonds: Sequence[Bond] = (),
        units: UnitSystem = THESIS,
        threads: int = 0,
        max_overlap_fraction: float = MAX_OVERLAP_FRACTION,
        allow_unstable_dt: bool = False,
    ) -> None:
        check_scene(radius, materials)  # refuse a scene far beyond the memory before copying
        if not isinstance(units, UnitSystem):
            raise ValueError(f"units: = {units!r} must be a UnitSystem")
        self.units = units
        r = _scalars("radius", radius, None, positive=True)
        n = len(r)
        if n == 0:
            raise ValueError("radius: needs at least one particle")
        x = _vectors("position", position, n)
        v = np.zeros((n, 3)) if velocity is None else _vectors("velocity", velocity, n)
        w = (np.zeros((n, 3)) if angular_velocity is None
             else _vectors("angular_velocity", angular_velocity, n))
        materials = _listed("materials", materials, "Material")
        if not materials:
            raise ValueError("materials: needs at least one Material")
        for k, m in enumerate(materials):
            if not isinstance(m, Material):
                raise ValueError(f"materials[{k}]: = {m!r} is not a Material")
        if material is None:
            mat = np.zeros(n, dtype=np.uint32)
        else:
            raw = _array("material", material)
            if raw.ndim != 1 or len(raw) != n:
                raise ValueError(f"material: has shape {raw.shape}, expected ({n},)")
            if raw.dtype.kind not in "iu":
                raise ValueError("material: must hold integer material ids")
            bad = np.flatnonzero((raw < 0) | (raw >= len(materials)))
            if len(bad):
                raise ValueError(
                    f"material[{bad[0]}]: = {raw[bad[0]]} is not a known material id "
                    f"(0..{len(materials) - 1})"
                )
            mat = raw.astype(np.uint32)
        if mass is None:
            rho = np.array([materials[k].density for k in mat])
            with np.errstate(over="ignore", under="ignore"):
                m_si = rho * 4.0 / 3.0 * np.pi * cubes(r)
            bad = np.flatnonzero(~np.isfinite(m_si) | (m_si <= 0))
            if len(bad):
                i = bad[0]
                raise ValueError(f"radius[{i}]: = {r[i]} gives the mass ρ·4/3 π r³ = {m_si[i]}, "
                                 "which must be finite and > 0")
        else:
            m_si = _scalars("mass", mass, n, positive=True)
        fx = np.zeros(n, dtype=bool) if fixed is None else _array("fixed", fixed)
        if fx.shape != (n,):
            raise ValueError(f"fixed: has shape {fx.shape}, expected ({n},)")
        if fx.dtype.kind in "iu" and np.all((fx == 0) | (fx == 1)):
            fx = fx.astype(bool)
        if fx.dtype != bool:
            raise ValueError(f"fixed: has dtype {fx.dtype}, expected bool flags (or 0/1)")
        dt = _positive("dt", dt)
        background_damping = _non_negative("background_damping", background_damping)
        rotational_damping = _non_negative("rotational_damping", rotational_damping)
        max_overlap_fraction = _positive("max_overlap_fraction", max_overlap_fraction)
        _choice("law", law, ("linear", "hertz", None))
        if tangential is None:
            tangential = "linear" if any(m.friction > 0 for m in materials) else "none"
        _choice("tangential", tangential, ("none", "linear", "mindlin"))
        _choice("attraction", attraction, ("allowed", "clamped"))
        _choice("integrator", integrator,
                ("velocity_verlet", "velocity_verlet_predicted", "symplectic_euler"))
        g = _floats("gravity", gravity)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity: = {gravity!r} must be three finite numbers")
        h = _box_matrix(box)
        if skin is None:
            skin = 0.1 * float(np.mean(r))
        skin = _non_negative("skin", skin)
        if isinstance(threads, bool) or not isinstance(threads, int) or not 0 <= threads <= 1024:
            raise ValueError(f"threads: = {threads!r} must be an integer in 0..1024")
        self.materials = tuple(materials)
        self.law = law
        self.tangential = tangential
        self.attraction = attraction
        self.skin = skin
        """Neighbour-list skin [m]."""
        self.gravity = tuple(float(c) for c in g)
        """Gravity [m/s²]."""
        self.fixed = fx.copy()
        """(N,) bool: particles that keep their velocity."""
        self.bonds = tuple(_listed("bonds", bonds, "Bond"))
        """The bonded springs."""
        self._pair_si = self._pair_tables(law or "linear", tangential) if law else None
        pair = self._engine_pair_tables(law, tangential)
        u = units
        bond_arrays = self._bond_arrays(self.bonds, n)
        self._engine = _graindem.Engine(
            position=u.to_engine(x, U.LENGTH),
            velocity=u.to_engine(v, U.VELOCITY),
            angular_velocity=u.to_engine(w, U.ANGULAR_VELOCITY),
            radius=u.to_engine(r, U.LENGTH),
            mass=u.to_engine(m_si, U.MASS),
            material=mat,
            fixed=fx,
            pair_params=pair,
            normal=law,
            tangential=tangential,
            attraction=attraction,
            dt=u.to_engine(dt, U.TIME),
            integrator=integrator,
            background_damping=u.to_engine(background_damping, U.DAMPING),
            rotational_damping=u.to_engine(rotational_damping, U.ROTATIONAL_DAMPING),
            gravity=list(u.to_engine(g, U.ACCELERATION)),
            box_matrix=None if h is None else u.to_engine(h, U.LENGTH),
            skin=u.to_engine(skin, U.LENGTH),
            bonds=bond_arrays,
            max_overlap_fraction=max_overlap_fraction,
            threads=threads,
        )
        if not isinstance(allow_unstable_dt, bool):
            raise ValueError(f"allow_unstable_dt: = {allow_unstable_dt!r} must be a bool")
        self.allow_unstable_dt = allow_unstable_dt
        self._check_dt(u.to_engine(dt, U.TIME))
        # The validated SI inputs, enough to build this simulation again (graindem.io.checkpoint).
        self._spec = {
            "radius": r, "mass": m_si, "material": mat, "fixed": fx,
            "materials": self.materials, "law": law, "tangential": tangential,
            "attraction": attraction, "dt": dt, "integrator": integrator,
            "background_damping": background_damping, "rotational_damping": rotational_damping,
            "gravity": g, "box": h, "skin": skin,
            "bonds": tuple(bonds), "units": units, "threads": threads,
            "max_overlap_fraction": max_overlap_fraction, "allow_unstable_dt": allow_unstable_dt,
        }

    # ---- construction helpers ----------------------------------------------------------------

    def _pair_tables(self, law: str, tangential: str) -> dict[str, np.ndarray]:
        m = len(self.materials)
        keys = ("stiffness", "damping", "tangential_stiffness", "tangential_damping",
                "friction_static", "friction_dynamic")
        out = {k: np.zeros((m, m)) for k in keys}
        for a in range(m):
            for b in range(m):
                p = pair_parameters(self.materials[a], self.materials[b], law)
                for k in keys:
                    out[k][a, b] = p[k]
        return out

    def _engine_pair_tables(self, law: str | None, tangential: str) -> dict[str, np.ndarray]:
        u = self.units
        if law is None:
            m = len(self.materials)
            ones = np.ones((m, m))
            z = np.zeros((m, m))
            return {"stiffness": ones, "damping": z, "tangential_stiffness": z,
                    "tangential_damping": z, "friction_static": z, "friction_dynamic": z}
        si = self._pair_si
        dims = _PAIR_DIMS[law]
        return {
            "stiffness": u.to_engine(si["stiffness"], dims["stiffness"]),
            "damping": u.to_engine(si["damping"], dims["damping"]),
            "tangential_stiffness": u.to_engine(si["tangential_stiffness"],
                                                _TANGENTIAL_DIMS[tangential]),
            "tangential_damping": u.to_engine(si["tangential_damping"], U.DAMPING),
            "friction_static": si["friction_static"].copy(),
            "friction_dynamic": si["friction_dynamic"].copy(),
        }

    def _bond_arrays(self, bonds: Sequence[Bond], n: int) -> dict[str, np.ndarray] | None:
        bonds = _listed("bonds", bonds, "Bond")
        if not bonds:
            return None
        u = self.units
        for k, b in enumerate(bonds):
            if not isinstance(b, Bond):
                raise ValueError(f"bonds[{k}]: = {b!r} is not a Bond")
            for end in ("i", "j"):
                idx = getattr(b, end)
                if isinstance(idx, bool) or not isinstance(idx, int | np.integer) \
                        or not 0 <= idx < n:
                    raise ValueError(f"bonds[{k}].{end}: = {idx!r} must be a particle index "
                                     f"in 0..{n - 1}")
            _positive(f"bonds[{k}].stiffness", b.stiffness)
            _non_negative(f"bonds[{k}].rest_length", b.rest_length)
            _non_negative(f"bonds[{k}].damping", b.damping)
        return {
            "i": np.array([b.i for b in bonds], dtype=np.uint32),
            "j": np.array([b.j for b in bonds], dtype=np.uint32),
            "stiffness": u.to_engine(np.array([b.stiffness for b in bonds], float), U.STIFFNESS),
            "rest_length": u.to_engine(np.array([b.rest_length for b in bonds], float), U.LENGTH),
            "damping": u.to_engine(np.array([b.damping for b in bonds], float), U.DAMPING),
        }

    def stability_limit(self) -> dict | None:
        """The integrator's time-step limit for the stiffest, lightest interaction of the scene
        (``graindem::guard`` documents it): ``dt_max`` [s], the shortest contact time
        ``contact_time`` t_c [s], ``suggested_dt`` = t_c/50 [s] (§5.3.1) and ``limited_by``.
        Velocity Verlet on a linear spring is stable for ω Δt < 2, ω = sqrt(k/m_ij); dashpots
        lower the limit; the Hertz law is taken at its tangent stiffness at the largest accepted
        overlap, ``max_overlap_fraction`` × the smaller radius. This is the limit of one pair; a
        packing needs a smaller step (several contacts per particle), hence t_c/50. None without
        interactions."""
        lim = self._engine.stability_limit()
        if lim is None:
            return None
        return {
            "dt_max": self._si(lim["dt_max"], U.TIME),
            "contact_time": self._si(lim["contact_time"], U.TIME),
            "suggested_dt": self._si(lim["suggested_dt"], U.TIME),
            "limited_by": lim["limited_by"],
        }

    def _check_dt(self, dt_engine: float) -> None:
        """Refuses a step above the stability limit unless ``allow_unstable_dt``."""
        lim = self._engine.stability_limit()
        if self.allow_unstable_dt or lim is None or dt_engine <= lim["dt_max"]:
            return
        u = self.units
        raise ValueError(
            f"dt: = {u.to_si(dt_engine, U.TIME):.4e} s exceeds the stability limit "
            f"{u.to_si(lim['dt_max'], U.TIME):.4e} s of {self._engine.integrator} for the "
            f"{lim['limited_by']}; use dt <= {u.to_si(lim['suggested_dt'], U.TIME):.4e} s "
            "(t_c/50), or pass allow_unstable_dt=True"
        )

    # ---- stepping ----------------------------------------------------------------------------

    def _instability_in_si(self, e: InstabilityError) -> InstabilityError:
        """The engine's report with its suggested dt in seconds."""
        dt = None if e.suggested_dt is None else self._si(e.suggested_dt, U.TIME)
        text = str(e).split("; suggested dt <= ")[0]
        if dt is not None:
            text += f"; suggested dt <= {dt:.4e} s"
        err = InstabilityError(text)
        err.step, err.particles, err.suggested_dt = e.step, list(e.particles), dt
        return err

    def _ensure_forces(self) -> None:
        try:
            self._engine.ensure_forces()
        except InstabilityError as e:
            raise self._instability_in_si(e) from None

    def run(self, steps: int, *, chunk: int = 2000) -> None:
        """Advances ``steps`` steps (GIL released; Ctrl-C is honoured between chunks). A blow-up
        raises :class:`InstabilityError` with ``.step`` (the failing step, counted from 0),
        ``.particles`` and ``.suggested_dt`` [s]."""
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 0:
            raise ValueError(f"steps: = {steps!r} must be an integer >= 0")
        if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
            raise ValueError(f"chunk: = {chunk!r} must be an integer >= 1")
        try:
            self._engine.run(int(steps), int(chunk))
        except InstabilityError as e:
            raise self._instability_in_si(e) from None

    def run_for(self, duration: float) -> int:
        """Advances by ``duration`` seconds (rounded to whole steps); returns the step count."""
        _non_negative("duration", duration)
        steps = int(round(duration / self.dt))
        self.run(steps)
        return steps

    # ---- state (SI) --------------------------------------------------------------------------

    def _si(self, value, dim):
        return None if value is None else self.units.to_si(value, dim)

    @property
    def n(self) -> int:
        """Number of particles."""
        return self._engine.n

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._si(self._engine.time, U.TIME)

    @property
    def step(self) -> int:
        """Steps taken."""
        return self._engine.step

    @property
    def dt(self) -> float:
        """Time step [s]."""
        return self._si(self._engine.dt, U.TIME)

    @dt.setter
    def dt(self, value: float) -> None:
        dt = self.units.to_engine(_positive("dt", value), U.TIME)
        self._check_dt(dt)
        self._engine.dt = dt

    @property
    def background_damping(self) -> float:
        """γ_b [kg/s]."""
        return self._si(self._engine.background_damping, U.DAMPING)

    @background_damping.setter
    def background_damping(self, value: float) -> None:
        self._engine.background_damping = self.units.to_engine(
            _non_negative("background_damping", value), U.DAMPING)

    @property
    def rotational_damping(self) -> float:
        """γ_rot [kg·m²/s] of the torque −γ_rot ω on every particle."""
        return self._si(self._engine.rotational_damping, U.ROTATIONAL_DAMPING)

    @rotational_damping.setter
    def rotational_damping(self, value: float) -> None:
        self._engine.rotational_damping = self.units.to_engine(
            _non_negative("rotational_damping", value), U.ROTATIONAL_DAMPING)

    @property
    def position(self) -> np.ndarray:
        """(N, 3) centres [m] (a copy)."""
        return self._si(self._engine.position, U.LENGTH)

    @position.setter
    def position(self, value) -> None:
        x = _vectors("position", value, self.n)
        self._engine.set_positions(self.units.to_engine(x, U.LENGTH))

    @property
    def velocity(self) -> np.ndarray:
        """(N, 3) velocities relative to the affine field [m/s] (a copy)."""
        return self._si(self._engine.velocity, U.VELOCITY)

    @velocity.setter
    def velocity(self, value) -> None:
        v = _vectors("velocity", value, self.n)
        self._engine.set_velocities(self.units.to_engine(v, U.VELOCITY))

    @property
    def angular_velocity(self) -> np.ndarray:
        """(N, 3) [rad/s] (a copy)."""
        return self._si(self._engine.angular_velocity, U.ANGULAR_VELOCITY)

    @angular_velocity.setter
    def angular_velocity(self, value) -> None:
        w = _vectors("angular_velocity", value, self.n)
        self._engine.set_angular_velocities(self.units.to_engine(w, U.ANGULAR_VELOCITY))

    @property
    def force(self) -> np.ndarray:
        """(N, 3) forces of the last evaluation [N]."""
        self._ensure_forces()
        return self._si(self._engine.force, U.FORCE)

    @property
    def torque(self) -> np.ndarray:
        """(N, 3) torques of the last evaluation [N·m]."""
        self._ensure_forces()
        return self._si(self._engine.torque, U.TORQUE)

    @property
    def radius(self) -> np.ndarray:
        return self._si(self._engine.radius, U.LENGTH)

    @property
    def mass(self) -> np.ndarray:
        return self._si(self._engine.mass, U.MASS)

    @property
    def inertia(self) -> np.ndarray:
        """Moments of inertia [kg·m²] (2/5 m r² for a sphere)."""
        return self._si(self._engine.inertia, U.INERTIA)

    @property
    def material(self) -> np.ndarray:
        return self._engine.material

    @property
    def frictional(self) -> bool:
        """Whether contacts can carry a tangential force: a tangential law, and a pair of the
        materials the particles have with μ_s > 0 (μ_ij = min(μ_i, μ_j)). A pair with μ_s = 0
        slides at any tangential increment, so without such a pair the scene responds as a
        frictionless one (its linear response has no rotations, its rattlers need 4 contacts).
        """
        return self._engine.frictional

    @property
    def box(self) -> np.ndarray | None:
        """(3, 3) box matrix, columns are the box vectors [m]; None in open space."""
        return self._si(self._engine.box_matrix, U.LENGTH)

    @property
    def volume(self) -> float | None:
        """Box volume [m³]."""
        h = self.box
        return None if h is None else float(np.linalg.det(h))

    @property
    def velocity_gradient(self) -> np.ndarray | None:
        """L [1/s] of the box (ḣ = L h)."""
        return self._si(self._engine.velocity_gradient, U.ANGULAR_VELOCITY)

    @velocity_gradient.setter
    def velocity_gradient(self, value) -> None:
        a = _floats("velocity_gradient", value)
        if a.shape != (3, 3) or not np.all(np.isfinite(a)):
            raise ValueError("velocity_gradient: must be a finite (3, 3) array")
        self._engine.set_velocity_gradient(self.units.to_engine(a, U.ANGULAR_VELOCITY))

    def deform_box_to(self, h) -> None:
        """Replaces the box by ``h`` [m] and maps every position affinely."""
        a = _box_matrix(h)
        if a is None:
            raise ValueError("box: must be given")
        self._engine.deform_box_to(self.units.to_engine(a, U.LENGTH))

    def clear_springs(self) -> None:
        """Drops every tangential spring."""
        self._engine.clear_springs()

    # ---- measurements (SI) -------------------------------------------------------------------

    def energies(self) -> dict[str, float]:
        """Kinetic (translational, rotational), elastic (normal, tangential) and bonded energies
        and their total [J]."""
        self._ensure_forces()
        e = self._engine.energies()
        return {k: float(self.units.to_si(v, U.ENERGY)) for k, v in e.items()}

    def contacts(self) -> dict[str, np.ndarray]:
        """Overlapping pairs of the last force evaluation: i, j, overlap [m], normal_force [N],
        branch (K,3) [m], force on i (K,3) [N], spring ξ (K,3) [m]."""
        self._ensure_forces()
        c = self._engine.contacts()
        si = self.units.to_si_in_place
        return {
            "i": c["i"],
            "j": c["j"],
            "overlap": si(c["overlap"], U.LENGTH),
            "normal_force": si(c["normal_force"], U.FORCE),
            "branch": si(c["branch"], U.LENGTH),
            "force": si(c["force"], U.FORCE),
            "spring": si(c["spring"], U.LENGTH),
        }

    def contact_sums(self, particle_volumes: np.ndarray | None = None) -> dict:
        """What a measurement sums over the contacts, taken in the engine without exporting them
        (thesis §5.2): ``count``; ``branch_force`` Σ l ⊗ f (3×3) [N·m] (V σ, eq. 5.4);
        ``fabric`` Σ (V_i + V_j) n ⊗ n (3×3) [m³] (V F, eq. 5.6) with ``particle_volumes``
        [m³] (default: :func:`graindem.portable.sphere_volumes` of the radii);
        ``max_overlap``, ``mean_overlap`` [m]; ``mean_normal_force`` and
        ``mean_abs_normal_force`` [N]; ``contact_numbers`` per particle. Each equals, bit for
        bit, what numpy gives from :meth:`contacts` by the formulas of :mod:`graindem.measure`.
        """
        self._ensure_forces()
        if particle_volumes is None:
            particle_volumes = sphere_volumes(self.radius)
        u = self.units
        return self._engine.contact_sums(u.scale(U.LENGTH), u.scale(U.FORCE),
                                         np.ascontiguousarray(particle_volumes, dtype=float))

    def rattlers(self, min_contacts: int) -> tuple[np.ndarray, int]:
        """The rattlers of the current contacts — particles left with fewer than
        ``min_contacts`` when such particles and their contacts are removed recursively — as a
        boolean array, and the number of contacts between the others."""
        if isinstance(min_contacts, bool) or not isinstance(min_contacts, int | np.integer) \
                or min_contacts < 0:
            raise ValueError(f"min_contacts: = {min_contacts!r} must be an integer >= 0")
        self._ensure_forces()
        # No particle has more than n contacts, so any larger threshold removes them all alike.
        return self._engine.rattlers(min(int(min_contacts), self.n + 1))

    def stress(self, *, kinetic: bool = False) -> np.ndarray | None:
        """Stress tensor σ = (1/V) Σ_c l ⊗ f [Pa] (eq. 5.4), compression positive; with
        ``kinetic`` the fluctuation part (1/V) Σ m v ⊗ v is added. None in open space."""
        self._ensure_forces()
        s = self._engine.contact_stress()
        if s is None:
            return None
        if kinetic:
            s = s + self._engine.kinetic_stress()
        return self._si(s, U.PRESSURE)

    def pressure(self) -> float | None:
        """P = tr σ / 3 [Pa] (eq. 5.5)."""
        s = self.stress()
        return None if s is None else float(np.trace(s) / 3.0)

    def volume_fraction(self) -> float | None:
        """ν = Σ V_i / V (eq. 5.1)."""
        return self._engine.volume_fraction()

    def momentum(self) -> np.ndarray:
        """Σ m v of mobile particles [kg·m/s]."""
        return self._si(np.array(self._engine.momentum()), U.MOMENTUM)

    def min_contact_time(self) -> float | None:
        """Shortest contact duration among the material pairs present [s] (eq. 3.4 / 3.9)."""
        t = self._engine.min_contact_time()
        return self._si(t, U.TIME)

    @property
    def neighbor_builds(self) -> int:
        """Neighbour-list builds so far."""
        return self._engine.neighbor_builds
