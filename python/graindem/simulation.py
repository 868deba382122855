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
>>> sim.run(2000)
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
from graindem.materials import Material, pair_parameters
from graindem.units import THESIS, UnitSystem

InstabilityError = _graindem.InstabilityError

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
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: cannot be read as an array of floats ({e})") from None
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name}: has shape {a.shape}, expected (N, 3)")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name}: has {a.shape[0]} rows, expected {n} (one per particle)")
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        i, k = bad[0]
        raise ValueError(f"{name}[{i}][{k}]: = {a[i, k]} must be finite")
    return np.ascontiguousarray(a)


def _scalars(name: str, value, n: int | None, *, positive: bool) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: cannot be read as an array of floats ({e})") from None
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


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or value <= 0:
        raise ValueError(f"{name}: = {value!r} must be a finite number > 0")
    return float(value)


def _non_negative(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or value < 0:
        raise ValueError(f"{name}: = {value!r} must be a finite number >= 0")
    return float(value)


@dataclass(frozen=True)
class Bond:
    """A spring between particles ``i`` and ``j`` (thesis chapter 2): stiffness [N/m], rest
    length [m], dashpot [kg/s]."""

    i: int
    j: int
    stiffness: float
    rest_length: float
    damping: float = 0.0


def _box_matrix(box) -> np.ndarray | None:
    if box is None:
        return None
    a = np.array(box, dtype=np.float64)
    if a.shape == (3,):
        a = np.diag(a)
    if a.shape != (3, 3):
        raise ValueError(f"box: has shape {a.shape}, expected (3,) edge lengths or (3, 3)")
    if not np.all(np.isfinite(a)):
        raise ValueError("box: must be finite")
    if not np.linalg.det(a) > 0:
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
        gravity: [m/s²].
        box: None (open space), three edge lengths, or a (3, 3) matrix whose columns are the box
            vectors [m]: a periodic box.
        skin: neighbour-list skin [m]; default 0.1 ⟨r⟩... (0.1 × mean radius).
        bonds: springs between particles.
        units: engine unit system; default the thesis's mm/µg/µs.
        threads: worker threads (0: all cores).
        max_overlap_fraction: a run stops with :class:`InstabilityError` when an overlap exceeds
            this fraction of the smaller radius.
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
        gravity=(0.0, 0.0, 0.0),
        box=None,
        skin: float | None = None,
        bonds: Sequence[Bond] = (),
        units: UnitSystem = THESIS,
        threads: int = 0,
        max_overlap_fraction: float = 0.5,
    ) -> None:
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
        materials = list(materials)
        if not materials:
            raise ValueError("materials: needs at least one Material")
        for k, m in enumerate(materials):
            if not isinstance(m, Material):
                raise ValueError(f"materials[{k}]: = {m!r} is not a Material")
        if material is None:
            mat = np.zeros(n, dtype=np.uint32)
        else:
            raw = np.asarray(material)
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
            m_si = rho * 4.0 / 3.0 * np.pi * r**3
        else:
            m_si = _scalars("mass", mass, n, positive=True)
        fx = np.zeros(n, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool)
        if fx.shape != (n,):
            raise ValueError(f"fixed: has shape {fx.shape}, expected ({n},)")
        dt = _positive("dt", dt)
        background_damping = _non_negative("background_damping", background_damping)
        max_overlap_fraction = _positive("max_overlap_fraction", max_overlap_fraction)
        if law not in ("linear", "hertz", None):
            raise ValueError(f"law: = {law!r} is not 'linear', 'hertz' or None")
        if tangential is None:
            tangential = "linear" if any(m.friction > 0 for m in materials) else "none"
        if tangential not in ("none", "linear", "mindlin"):
            raise ValueError(f"tangential: = {tangential!r} is not 'none', 'linear' or 'mindlin'")
        if attraction not in ("allowed", "clamped"):
            raise ValueError(f"attraction: = {attraction!r} is not 'allowed' or 'clamped'")
        g = np.asarray(gravity, dtype=np.float64)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity: = {gravity!r} must be three finite numbers")
        h = _box_matrix(box)
        if skin is None:
            skin = 0.1 * float(np.mean(r))
        skin = _non_negative("skin", skin)
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
            raise ValueError(f"threads: = {threads!r} must be an integer >= 0")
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
        self.bonds = tuple(bonds)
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
            rotational_damping=0.0,
            gravity=list(u.to_engine(g, U.ACCELERATION)),
            box_matrix=None if h is None else u.to_engine(h, U.LENGTH),
            skin=u.to_engine(skin, U.LENGTH),
            bonds=bond_arrays,
            max_overlap_fraction=max_overlap_fraction,
            threads=threads,
        )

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
        bonds = list(bonds)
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

    # ---- stepping ----------------------------------------------------------------------------

    def run(self, steps: int, *, chunk: int = 2000) -> None:
        """Advances ``steps`` steps (GIL released; Ctrl-C is honoured between chunks)."""
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 0:
            raise ValueError(f"steps: = {steps!r} must be an integer >= 0")
        self._engine.run(int(steps), int(chunk))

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
        self._engine.dt = self.units.to_engine(_positive("dt", value), U.TIME)

    @property
    def background_damping(self) -> float:
        """γ_b [kg/s]."""
        return self._si(self._engine.background_damping, U.DAMPING)

    @background_damping.setter
    def background_damping(self, value: float) -> None:
        self._engine.background_damping = self.units.to_engine(
            _non_negative("background_damping", value), U.DAMPING)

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
        self._engine.ensure_forces()
        return self._si(self._engine.force, U.FORCE)

    @property
    def torque(self) -> np.ndarray:
        """(N, 3) torques of the last evaluation [N·m]."""
        self._engine.ensure_forces()
        return self._si(self._engine.torque, U.TORQUE)

    @property
    def radius(self) -> np.ndarray:
        return self._si(self._engine.radius, U.LENGTH)

    @property
    def mass(self) -> np.ndarray:
        return self._si(self._engine.mass, U.MASS)

    @property
    def material(self) -> np.ndarray:
        return self._engine.material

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
        a = np.array(value, dtype=np.float64)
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
        self._engine.ensure_forces()
        e = self._engine.energies()
        return {k: float(self.units.to_si(v, U.ENERGY)) for k, v in e.items()}

    def contacts(self) -> dict[str, np.ndarray]:
        """Overlapping pairs of the last force evaluation: i, j, overlap [m], normal_force [N],
        branch (K,3) [m], force on i (K,3) [N], spring ξ (K,3) [m]."""
        self._engine.ensure_forces()
        c = self._engine.contacts()
        u = self.units
        return {
            "i": c["i"],
            "j": c["j"],
            "overlap": u.to_si(c["overlap"], U.LENGTH),
            "normal_force": u.to_si(c["normal_force"], U.FORCE),
            "branch": u.to_si(c["branch"], U.LENGTH),
            "force": u.to_si(c["force"], U.FORCE),
            "spring": u.to_si(c["spring"], U.LENGTH),
        }

    def stress(self, *, kinetic: bool = False) -> np.ndarray | None:
        """Stress tensor σ = (1/V) Σ_c l ⊗ f [Pa] (eq. 5.4), compression positive; with
        ``kinetic`` the fluctuation part (1/V) Σ m v ⊗ v is added. None in open space."""
        self._engine.ensure_forces()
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
