"""Study definitions: what a researcher writes in one TOML file, as frozen dataclasses.

A study is the thesis's numerical experiment written down once: materials (§5.3, Tables 5.1, 5.2
and 6.2), the contact law (§3.2), the composition of a glass–rubber mixture (Table 6.1), the
preparation phases of §5.3.1 (gas at ν = 0.3 → compression to 0.5 → relaxation → compression to
ν_max → decompression), the strain probe of §5.3.2 (amplitude, method, relaxation criterion) and
the sweep axes (friction μ, probed states ν or P, rubber fraction, rubber stiffness, seeds), with
the sample size N. Every quantity is SI.

The file's top level is the study; the error messages call it ``study``::

    name = "friction"
    [materials]
    glass = "linear_glass"                 # a preset, or a table (below)
    [contact]
    law = "linear"
    [packing]
    particles = 9261
    [[prepare.phases]]                     # default: the five phases of §5.3.1
    name = "compress"
    steps = 4000
    volume_fraction = 0.75
    [[prepare.phases]]
    name = "decompress"                    # the last phase decompresses: states are probed on it
    steps = 4000
    volume_fraction = 0.6
    [sweep]
    friction = [0.0, 0.1, 1.0]
    volume_fraction = [0.72, 0.68, 0.64]

A material is a preset name (:data:`PRESETS`) or a table: either ``preset = "glass"`` with some
fields overridden, or a full SI record with the fields of :class:`graindem.Material`.

Every class here can be built from Python as well (``Study(name="f", materials={"glass":
"linear_glass"}, sweep={"friction": [0, 0.5], "volume_fraction": [0.7]})``); dicts stand for
nested tables. Bad input raises
:class:`ConfigError` (a ``ValueError``) whose message starts with the key path, e.g.
``study.sweep.friction[2]: = -0.1 must be >= 0``; an unknown key is refused with the list of
valid ones.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import tomllib
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from graindem.materials import (
    BACKGROUND_DAMPING,
    GLASS,
    LINEAR_GLASS,
    RUBBER_1,
    RUBBER_2,
    RUBBER_3,
    THESIS_TIME_STEP,
    Material,
)
from graindem.packing import THESIS_VELOCITY
from graindem.protocols.prepare import LINEAR_OVERLAP_LIMIT
from graindem.protocols.probe import FALLBACKS as PROBE_FALLBACKS
from graindem.protocols.probe import INCREMENT_CRITERIA, MODES
from graindem.protocols.relax import CRITERIA as RELAX_CRITERIA
from graindem.protocols.target_pressure import PATHS as PRESSURE_PATHS
from graindem.simulation import MAX_OVERLAP_FRACTION

PRESETS: dict[str, Material] = {
    "linear_glass": LINEAR_GLASS,
    "glass": GLASS,
    "rubber_1": RUBBER_1,
    "rubber_2": RUBBER_2,
    "rubber_3": RUBBER_3,
}
"""Materials a study may name: Table 5.1 (``linear_glass``), Table 5.2 (``glass``) and the three
rubbers of Table 6.2."""

LAWS = ("linear", "hertz")
TANGENTIAL_LAWS = ("none", "linear", "mindlin")
ATTRACTION = ("allowed", "clamped")
PROBE_METHODS = ("dynamic", "linear_response")
PROBE_MODES = MODES
COMPOSITION_BASES = ("volume", "count")
_MATERIAL_FIELDS = tuple(f.name for f in fields(Material) if f.name != "name")


class ConfigError(ValueError):
    """A bad study entry: ``key`` is its path (``sweep.friction[2]``) below ``owner``, the class
    that refused it (``Study``) or nothing when the key path is complete (``study.sweep...``)."""

    def __init__(self, key: str, reason: str, owner: str = "") -> None:
        self.key = key
        self.reason = reason
        self.owner = owner
        super().__init__(f"{_join(owner, key)}: {reason}")

    def under(self, owner: str) -> ConfigError:
        """The same error, reported by ``owner``."""
        return ConfigError(self.key, self.reason, owner)


def _join(owner: str, key: str) -> str:
    if not owner:
        return key
    if not key:
        return owner
    return owner + key if key.startswith("[") else f"{owner}.{key}"


# ---- value checks: each returns the normalised value or raises ConfigError(key, ...) ----------

def _number(key: str, v: Any, *, ge: float | None = None, gt: float | None = None,
            le: float | None = None, lt: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(key, f"= {v!r} must be a number")
    try:
        x = float(v)
    except OverflowError:
        raise ConfigError(key, "is an integer beyond the range of a float") from None
    if not math.isfinite(x):
        raise ConfigError(key, f"= {v!r} must be finite")
    for bound, ok, op in ((ge, lambda b: x >= b, ">="), (gt, lambda b: x > b, ">"),
                          (le, lambda b: x <= b, "<="), (lt, lambda b: x < b, "<")):
        if bound is not None and not ok(bound):
            raise ConfigError(key, f"= {v!r} must be {op} {bound:g}")
    return x


def _integer(key: str, v: Any, *, ge: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(key, f"= {v!r} must be an integer")
    if v < ge:
        raise ConfigError(key, f"= {v!r} must be >= {ge}")
    return int(v)


def _text(key: str, v: Any, choices: Sequence[str] | None = None) -> str:
    if not isinstance(v, str):
        raise ConfigError(key, f"= {v!r} must be a string")
    if choices is not None and v not in choices:
        raise ConfigError(key, f"= {v!r} is not one of {', '.join(map(repr, choices))}")
    return v


def _items(key: str, v: Any, check: Callable[[str, Any], Any], *, unique: bool = False) -> tuple:
    if isinstance(v, str | bytes | Mapping) or not isinstance(v, Sequence):
        raise ConfigError(key, f"= {v!r} must be a list")
    out = tuple(check(f"{key}[{i}]", x) for i, x in enumerate(v))
    if unique:
        for i, x in enumerate(out):
            if x in out[:i]:
                raise ConfigError(f"{key}[{i}]", f"= {x!r} is repeated")
    return out


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


class _Node(ABC):
    """Base of the study's dataclasses: ``_check`` normalises the fields and raises
    :class:`ConfigError` with keys relative to the object; the class name is the owner."""

    def __post_init__(self) -> None:
        try:
            self._check()
        except ConfigError as e:
            raise e.under(type(self).__name__) from None

    @abstractmethod
    def _check(self) -> None:
        """Normalises and validates the fields."""


# ---- the parts of a study -----------------------------------------------------------------

@dataclass(frozen=True)
class ContactLaw(_Node):
    """Contact law and integration settings (thesis §3.2, Tables 5.1, 5.2).

    Attributes:
        law: normal force, 'linear' (eq. 3.3) or 'hertz' (eq. 3.12).
        tangential: 'none', 'linear' (constant k_t, §3.2.4) or 'mindlin' (k_t ∝ sqrt(R δ)).
        attraction: 'allowed' (the thesis's dashpot may pull) or 'clamped' (f_n ≥ 0).
        background_damping: γ_b [kg/s] on the velocity relative to the affine field (§3.2.5).
        time_step: Δt [s] (Tables 5.1, 5.2, 6.2: 1e-8 s, about t_c/50 of two linear-glass
            spheres, §5.3.1).
        max_overlap_fraction: a run stops (the sample fails) when an overlap exceeds this
            fraction of the smaller radius (the guard of :class:`~graindem.Simulation`). By
            default that of the preparation for the law: 0.8 for the linear law
            (:data:`~graindem.protocols.prepare.LINEAR_OVERLAP_LIMIT`: at ν = 0.82 with
            k = 1e8 N/m, Table 5.1, a small sphere of a W = 3 packing overlaps by about half
            its radius), 0.5 for Hertz (the engine's).
    """

    law: str = "linear"
    tangential: str = "linear"
    attraction: str = "allowed"
    background_damping: float = BACKGROUND_DAMPING
    time_step: float = THESIS_TIME_STEP
    max_overlap_fraction: float | None = None

    def _check(self) -> None:
        _text("law", self.law, LAWS)
        _text("tangential", self.tangential, TANGENTIAL_LAWS)
        _text("attraction", self.attraction, ATTRACTION)
        _set(self, "background_damping",
             _number("background_damping", self.background_damping, ge=0))
        _set(self, "time_step", _number("time_step", self.time_step, gt=0))
        limit = self.max_overlap_fraction
        if limit is None:
            limit = LINEAR_OVERLAP_LIMIT if self.law == "linear" else MAX_OVERLAP_FRACTION
        _set(self, "max_overlap_fraction", _number("max_overlap_fraction", limit, gt=0, le=1))


@dataclass(frozen=True)
class Packing(_Node):
    """The sample: N spheres with radii uniform in [r_min, r_max], W = r_max/r_min (§5.1).

    Attributes:
        particles: N.
        mean_radius: ⟨r⟩ = (r_min + r_max)/2 [m].
        polydispersity: W ≥ 1.
    """

    particles: int = 4096
    mean_radius: float = 1e-3
    polydispersity: float = 3.0

    def _check(self) -> None:
        _integer("particles", self.particles, ge=2)
        _set(self, "mean_radius", _number("mean_radius", self.mean_radius, gt=0))
        _set(self, "polydispersity", _number("polydispersity", self.polydispersity, ge=1))


@dataclass(frozen=True)
class Composition(_Node):
    """Material fractions of the mixture (Table 6.1).

    Attributes:
        fractions: material name → fraction; they sum to 1 unless ``sweep.rubber_fraction`` sets
            the rubber's share, in which case the others split the remainder in these
            proportions. Empty for a single-material study.
        by: 'volume' (fraction of the solid volume) or 'count' (fraction of the particles).
        rubber: the material that the sweep axes ``rubber_fraction`` and ``rubber_stiffness``
            act on.
    """

    fractions: Mapping[str, float] | tuple[tuple[str, float], ...] = ()
    by: str = "volume"
    rubber: str | None = None

    def _check(self) -> None:
        raw = self.fractions
        if isinstance(raw, Mapping):
            raw = tuple(raw.items())
        pairs = _items("fractions", raw, lambda k, p: _pair(k, p))
        _set(self, "fractions",
             tuple((n, _number(f"fractions.{n}", f, ge=0, le=1)) for n, f in pairs))
        _text("by", self.by, COMPOSITION_BASES)
        if self.rubber is not None:
            _text("rubber", self.rubber)

    def fraction(self, name: str) -> float:
        """The fraction of material ``name`` (0 when absent)."""
        return dict(self.fractions).get(name, 0.0)


def linear_response_available() -> bool:
    """Whether the linear-response probe (:mod:`graindem.protocols.linear_response`) is
    installed."""
    return importlib.util.find_spec("graindem.protocols.linear_response") is not None


def _pair(key: str, p: Any) -> tuple[str, Any]:
    if not (isinstance(p, tuple | list) and len(p) == 2 and isinstance(p[0], str)):
        raise ConfigError(key, f"= {p!r} must be a (material name, fraction) pair")
    return p[0], p[1]


@dataclass(frozen=True)
class Phase(_Node):
    """One preparation phase (§5.3.1): ``steps`` time steps during which the volume fraction goes
    linearly (in box strain) to ``volume_fraction``, or stays fixed when that is ``None``
    (randomisation, relaxation).
    """

    name: str
    steps: int
    volume_fraction: float | None = None

    def _check(self) -> None:
        _text("name", self.name)
        _integer("steps", self.steps, ge=1)
        if self.volume_fraction is not None:
            _set(self, "volume_fraction",
                 _number("volume_fraction", self.volume_fraction, gt=0, lt=1))


THESIS_PHASES = (
    Phase("randomize", 4000),
    Phase("compress", 4000, 0.5),
    Phase("relax", 4000),
    Phase("compress", 4000, 0.82),
    Phase("decompress", 4000, 0.5),
)
"""The preparation of §5.3.1 (Fig. 5.2), 4000 steps a phase (the linear law; 20000 for Hertz,
§5.4.2)."""


@dataclass(frozen=True)
class Preparation(_Node):
    """Preparation (§5.3.1): a random gas at ``volume_fraction`` with random velocities, then the
    phases in order. The last phase must be a decompression: the probed states are taken on it.

    Attributes:
        volume_fraction: ν of the initial gas (0.3 in the thesis); below 0.5.
        velocity: v₀ [m/s], gas velocity components uniform in [−v₀, v₀] (appendix A.5).
        phases: the phases; default :data:`THESIS_PHASES`.
        record_every: steps between rows of the preparation's time series.
    """

    volume_fraction: float = 0.3
    velocity: float = THESIS_VELOCITY
    phases: tuple[Phase, ...] = THESIS_PHASES
    record_every: int = 100

    def _check(self) -> None:
        _set(self, "volume_fraction",
             _number("volume_fraction", self.volume_fraction, gt=0, lt=0.5))
        _set(self, "velocity", _number("velocity", self.velocity, ge=0))
        _integer("record_every", self.record_every, ge=1)
        phases = _items("phases", self.phases, _phase)
        if not phases:
            raise ConfigError("phases", "needs at least one phase")
        _set(self, "phases", phases)
        nu = _volume_fraction_after(self.volume_fraction, phases[:-1])
        last = phases[-1]
        if last.volume_fraction is None or not last.volume_fraction < nu:
            raise ConfigError(
                f"phases[{len(phases) - 1}].volume_fraction",
                f"= {last.volume_fraction!r} must be below the preceding ν = {nu:g}: the last "
                "phase is the decompression on which the states are probed")

    @property
    def branch(self) -> tuple[float, float]:
        """(ν_low, ν_high) of the decompression branch."""
        high = _volume_fraction_after(self.volume_fraction, self.phases[:-1])
        return (self.phases[-1].volume_fraction, high)


def _volume_fraction_after(start: float, phases: Sequence[Phase]) -> float:
    nu = start
    for p in phases:
        nu = p.volume_fraction if p.volume_fraction is not None else nu
    return nu


def _phase(key: str, p: Any) -> Phase:
    if isinstance(p, Mapping):
        return from_table(Phase, p, key)
    if not isinstance(p, Phase):
        raise ConfigError(key, f"= {p!r} must be a Phase or a table")
    return p


@dataclass(frozen=True)
class Relaxation(_Node):
    """When a state counts as static (§5.3.2), see :mod:`graindem.protocols.relax` and
    :func:`graindem.protocols.probe.probe`.

    Attributes:
        criterion: 'kinetic' ((E_kin/N)/(E_el/M)) or 'force' (max |F_i| / ⟨|f_n|⟩).
        threshold: bound of the first relaxation, against the packing (default 1e-8 kinetic,
            1e-4 force).
        increment_threshold: bound of the relaxations around each increment, against the
            increment's own work and contact-force change (default 1e-6 kinetic, 1e-3 force).
        damping: background damping γ_b [kg/s] while relaxing; ``None`` picks a fixed fraction
            of the contact frequency (:func:`graindem.protocols.relax.relaxation_damping`).
        max_steps: step limit of each relaxation (time steps; FIRE iterations for the
            linear-response probe's relaxation and for each trial of the search for a state
            given by pressure).
        fallback: dynamic probe: 'fire' (default) finishes a damped relaxation that stalled
            or is still short of its criterion after ``max_steps`` by FIRE, then checks it
            again; 'none' leaves it unrelaxed, at ``max_steps``
            (:func:`graindem.protocols.probe.probe`).
        check_every: steps between checks.
        pressure_tolerance: states given by pressure: the relative tolerance |P − P*|/P* of
            the static state (:func:`graindem.protocols.target_pressure.reach_pressure`).
        pressure_path: states given by pressure: 'loading' (reached from below by compression,
            the targets in rising order) or 'unloading' (from above by decompression, in
            falling order).
    """

    criterion: str = "kinetic"
    threshold: float | None = None
    increment_threshold: float | None = None
    damping: float | None = None
    max_steps: int = 200_000
    fallback: str = "fire"
    check_every: int = 500
    pressure_tolerance: float = 0.01
    pressure_path: str = "loading"

    def _check(self) -> None:
        _text("criterion", self.criterion, tuple(RELAX_CRITERIA))
        for name, defaults in (("threshold", RELAX_CRITERIA),
                               ("increment_threshold", INCREMENT_CRITERIA)):
            value = getattr(self, name)
            value = defaults[self.criterion] if value is None else value
            _set(self, name, _number(name, value, gt=0))
        if self.damping is not None:
            _set(self, "damping", _number("damping", self.damping, ge=0))
        _integer("max_steps", self.max_steps, ge=1)
        _text("fallback", self.fallback, PROBE_FALLBACKS)
        _integer("check_every", self.check_every, ge=1)
        _set(self, "pressure_tolerance",
             _number("pressure_tolerance", self.pressure_tolerance, gt=0, lt=1))
        _text("pressure_path", self.pressure_path, PRESSURE_PATHS)


@dataclass(frozen=True)
class Probe(_Node):
    """The elastic probe (§5.3.2–5.3.3, eqs. 5.11–5.12), see :mod:`graindem.protocols.probe`.

    Attributes:
        method: 'dynamic' (apply δε with both signs, relax, read δσ) or 'linear_response'
            (relax the state with FIRE, then the moduli from the contact network's stiffness
            matrix, :mod:`graindem.protocols.linear_response`: the limit a → 0 of the dynamic
            probe, without its relaxation of each increment).
        amplitude: strain increment a, in (0, 0.1) (the elastic plateau lies below ≈1e-4,
            Fig. 5.3); dynamic only.
        modes: 'isotropic' (B) and/or 'pure_shear' (G); dynamic only (the linear response
            gives the whole tangent stiffness at once).
        ramp_steps: 0 applies each dynamic increment at once (an affine map, then relaxation);
            more spreads it over that many steps.
        ftol: linear response only: the FIRE tolerance of the relaxed state,
            max_i max(|F_i|, |T_i|/r_i) / ⟨|f_c|⟩ < ftol
            (:func:`graindem.protocols.fire.settle`), in (0, 1); its iterations are capped
            at ``relaxation.max_steps``.
        relaxation: the relaxation criteria (of the dynamic probe, and of the search for
            states given by pressure).
    """

    method: str = "dynamic"
    amplitude: float = 1e-6
    modes: tuple[str, ...] = PROBE_MODES
    ramp_steps: int = 0
    ftol: float = 1e-9
    relaxation: Relaxation = field(default_factory=Relaxation)

    def _check(self) -> None:
        _text("method", self.method, PROBE_METHODS)
        if self.method == "linear_response" and not linear_response_available():
            raise ConfigError("method", "= 'linear_response' needs "
                                        "graindem.protocols.linear_response, which this "
                                        "installation lacks; use 'dynamic'")
        _set(self, "amplitude", _number("amplitude", self.amplitude, gt=0, lt=0.1))
        modes = _items("modes", self.modes, lambda k, m: _text(k, m, PROBE_MODES), unique=True)
        if not modes:
            raise ConfigError("modes", "needs at least one of 'isotropic', 'pure_shear'")
        _set(self, "modes", modes)
        _integer("ramp_steps", self.ramp_steps, ge=0)
        _set(self, "ftol", _number("ftol", self.ftol, gt=0, lt=1))
        _set(self, "relaxation", _node(Relaxation, "relaxation", self.relaxation))


@dataclass(frozen=True)
class Axes(_Node):
    """The sweep axes. Their Cartesian product gives one sample (one preparation) per point;
    on each sample the states listed in ``volume_fraction`` or ``pressure`` are probed along the
    decompression branch, one row each.

    Attributes:
        friction: μ given to every material (static and dynamic; also during preparation,
            §5.3.1). Empty: the materials' own friction.
        volume_fraction: probed states by ν.
        pressure: probed states by P [Pa] (exclusive with ``volume_fraction``).
        rubber_fraction: share of ``composition.rubber``.
        rubber_stiffness: materials (study materials or presets) that stand in for
            ``composition.rubber``, e.g. the rubbers 1–3 of Table 6.2.
        seeds: random seeds of the initial gas.
    """

    friction: tuple[float, ...] = ()
    volume_fraction: tuple[float, ...] = ()
    pressure: tuple[float, ...] = ()
    rubber_fraction: tuple[float, ...] = ()
    rubber_stiffness: tuple[str, ...] = ()
    seeds: tuple[int, ...] = (0,)

    def _check(self) -> None:
        def axis(name: str, check: Callable[[str, Any], Any]) -> None:
            _set(self, name, _items(name, getattr(self, name), check, unique=True))

        axis("friction", lambda k, v: _number(k, v, ge=0))
        axis("volume_fraction", lambda k, v: _number(k, v, gt=0, lt=1))
        axis("pressure", lambda k, v: _number(k, v, gt=0))
        axis("rubber_fraction", lambda k, v: _number(k, v, ge=0, le=1))
        axis("rubber_stiffness", _text)
        axis("seeds", lambda k, v: _integer(k, v, ge=0))
        if not self.seeds:
            raise ConfigError("seeds", "needs at least one seed")
        if bool(self.volume_fraction) == bool(self.pressure):
            raise ConfigError("volume_fraction",
                              "give the probed states as exactly one of volume_fraction, pressure")

    @property
    def state_variable(self) -> str:
        """'volume_fraction' or 'pressure'."""
        return "volume_fraction" if self.volume_fraction else "pressure"

    @property
    def states(self) -> tuple[float, ...]:
        return self.volume_fraction or self.pressure


@dataclass(frozen=True)
class Quick(_Node):
    """What :meth:`Study.quick` keeps: at most ``particles`` spheres, ``step_factor`` of every
    step count of the preparation (and of the probe's ramp), ``relaxation_factor`` of the
    probe's cap on each relaxation (``step_factor`` unless given), ``points`` values per swept
    axis (first and last kept), ``seeds`` seeds and ``states`` probed states.

    A relaxation that converges ends before its cap, so a smaller cap saves time only on
    states that do not relax within it, and those rows are then marked ``relaxed`` false, not
    valid measurements. Frictional packings relax slowly: the quick friction sweep keeps the
    full cap (``examples/friction_sweep.toml``)."""

    particles: int = 256
    step_factor: float = 0.1
    relaxation_factor: float | None = None
    points: int = 2
    seeds: int = 1
    states: int = 3

    def _check(self) -> None:
        _integer("particles", self.particles, ge=2)
        _set(self, "step_factor", _number("step_factor", self.step_factor, gt=0, le=1))
        factor = self.step_factor if self.relaxation_factor is None else self.relaxation_factor
        _set(self, "relaxation_factor", _number("relaxation_factor", factor, gt=0, le=1))
        for name in ("points", "seeds", "states"):
            _integer(name, getattr(self, name), ge=1)


# ---- the study ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Study(_Node):
    """A complete numerical experiment: materials, contact law, packing, composition,
    preparation, probe and sweep axes. See the module docstring for the TOML form.

    ``materials`` is a tuple of :class:`~graindem.Material` whose names are the study's labels;
    from Python it may also be a mapping label → Material or preset name.
    """

    name: str
    materials: tuple[Material, ...] | Mapping[str, Any]
    sweep: Axes
    contact: ContactLaw = field(default_factory=ContactLaw)
    packing: Packing = field(default_factory=Packing)
    composition: Composition = field(default_factory=Composition)
    prepare: Preparation = field(default_factory=Preparation)
    probe: Probe = field(default_factory=Probe)
    quick: Quick = field(default_factory=Quick)
    description: str = ""

    def _check(self) -> None:
        _text("name", self.name)
        if not self.name.strip():
            raise ConfigError("name", "must not be empty")
        _text("description", self.description)
        _set(self, "materials", _materials("materials", self.materials))
        for name, cls in (("contact", ContactLaw), ("packing", Packing),
                          ("composition", Composition), ("prepare", Preparation),
                          ("probe", Probe), ("sweep", Axes), ("quick", Quick)):
            _set(self, name, _node(cls, name, getattr(self, name)))
        self._check_composition()
        self._check_axes()

    # -- cross-checks between sections

    def material(self, name: str) -> Material:
        """The study material labelled ``name``."""
        return {m.name: m for m in self.materials}[name]

    def _check_composition(self) -> None:
        c, names = self.composition, [m.name for m in self.materials]
        for n, _ in c.fractions:
            if n not in names:
                raise ConfigError(f"composition.fractions.{n}",
                                  f"names no material; the materials are {', '.join(names)}")
        if c.rubber is not None and c.rubber not in names:
            raise ConfigError("composition.rubber",
                              f"= {c.rubber!r} names no material; the materials are "
                              f"{', '.join(names)}")
        if not c.fractions:
            if len(names) > 1:
                raise ConfigError("composition.fractions",
                                  f"is needed with several materials ({', '.join(names)})")
            return
        swept = bool(self.sweep.rubber_fraction)
        if swept:
            if c.rubber in dict(c.fractions):
                raise ConfigError(f"composition.fractions.{c.rubber}",
                                  "is set by sweep.rubber_fraction; leave it out")
            if sum(f for _, f in c.fractions) <= 0:
                raise ConfigError("composition.fractions",
                                  "the non-rubber fractions must not all be 0")
        else:
            total = sum(f for _, f in c.fractions)
            if abs(total - 1.0) > 1e-9:
                raise ConfigError("composition.fractions", f"sum to {total:g}, not 1")

    def _check_axes(self) -> None:
        s, c = self.sweep, self.composition
        for axis in ("rubber_fraction", "rubber_stiffness"):
            if getattr(s, axis) and c.rubber is None:
                raise ConfigError(f"sweep.{axis}",
                                  "needs composition.rubber to name the rubber material")
        names = [m.name for m in self.materials]
        for i, r in enumerate(s.rubber_stiffness):
            if r not in names and r not in PRESETS:
                raise ConfigError(f"sweep.rubber_stiffness[{i}]",
                                  f"= {r!r} is neither a study material ({', '.join(names)}) "
                                  f"nor a preset ({', '.join(PRESETS)})")
        if any(mu > 0 for mu in s.friction) and self.contact.tangential == "none":
            raise ConfigError("contact.tangential",
                              "= 'none' cannot carry the friction of sweep.friction")
        for m in self.materials:
            _law_ready(m, self.contact.law, f"materials.{m.name}")
        for i, r in enumerate(s.rubber_stiffness):
            m = self.material(r) if r in names else PRESETS[r]
            _law_ready(m, self.contact.law, f"sweep.rubber_stiffness[{i}]")
        low, high = self.prepare.branch
        for i, nu in enumerate(s.volume_fraction):
            if not low <= nu <= high:
                raise ConfigError(f"sweep.volume_fraction[{i}]",
                                  f"= {nu!r} lies outside the decompression branch "
                                  f"[{low:g}, {high:g}]")

    # -- transforms and I/O

    def with_quick(self) -> Study:
        """A small version for a first look: see :class:`Quick`. Materials, law, composition,
        amplitude and the first/last value of each axis are kept."""
        q = self.quick

        def steps(n: int, factor: float = q.step_factor) -> int:
            return max(1, math.ceil(n * factor))

        phases = tuple(dataclasses.replace(p, steps=steps(p.steps)) for p in self.prepare.phases)
        r = self.probe.relaxation
        cap = steps(r.max_steps, q.relaxation_factor)
        relax = dataclasses.replace(r, max_steps=cap, check_every=min(r.check_every, cap))
        record = min(self.prepare.record_every, min(p.steps for p in phases))
        s = self.sweep
        axes = dataclasses.replace(
            s,
            friction=_spread(s.friction, q.points),
            rubber_fraction=_spread(s.rubber_fraction, q.points),
            rubber_stiffness=_spread(s.rubber_stiffness, q.points),
            volume_fraction=_spread(s.volume_fraction, q.states),
            pressure=_spread(s.pressure, q.states),
            seeds=s.seeds[: q.seeds],
        )
        return dataclasses.replace(
            self,
            packing=dataclasses.replace(self.packing,
                                        particles=min(self.packing.particles, q.particles)),
            prepare=dataclasses.replace(self.prepare, phases=phases, record_every=record),
            probe=dataclasses.replace(
                self.probe, relaxation=relax,
                ramp_steps=steps(self.probe.ramp_steps) if self.probe.ramp_steps else 0),
            sweep=axes,
        )

    def to_dict(self) -> dict[str, Any]:
        """The study as plain tables (TOML-compatible: no ``None``); ``from_dict`` inverts it."""
        return _to_table(self)

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], path: str = "study") -> Study:
        """Build from parsed TOML (or any nested mapping); errors name ``path.key``."""
        return from_table(cls, table, path)

    @classmethod
    def from_toml(cls, text: str, source: str = "study") -> Study:
        """Parse TOML text; a syntax error is a ``ValueError`` naming ``source`` and the line."""
        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{source}: is not valid TOML: {e}") from None
        return cls.from_dict(table)

    @classmethod
    def load(cls, path: str | Path) -> Study:
        """Read a study file."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise ValueError(f"{path}: cannot be read ({e})") from None
        return cls.from_toml(text, source=str(path))


def quick(study: Study) -> Study:
    """:meth:`Study.with_quick`."""
    return study.with_quick()


def _spread(values: tuple, n: int) -> tuple:
    """At most ``n`` of ``values``, evenly spaced, keeping the first and (for n ≥ 2) the last."""
    if len(values) <= n:
        return values
    if n == 1:
        return values[:1]
    idx = sorted({round(k * (len(values) - 1) / (n - 1)) for k in range(n)})
    return tuple(values[i] for i in idx)


# ---- materials ----------------------------------------------------------------------------

def _materials(key: str, value: Any) -> tuple[Material, ...]:
    if isinstance(value, Mapping):
        out = tuple(resolve_material(str(k), v, f"{key}.{k}") for k, v in value.items())
    elif isinstance(value, Sequence) and not isinstance(value, str | bytes):
        out = tuple(_material_item(f"{key}[{i}]", m) for i, m in enumerate(value))
    else:
        raise ConfigError(key, f"= {value!r} must be a table of materials")
    if not out:
        raise ConfigError(key, "needs at least one material")
    names = [m.name for m in out]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise ConfigError(f"{key}[{i}]", f"repeats the name {n!r}")
    return out


def _material_item(key: str, m: Any) -> Material:
    if isinstance(m, Material):
        return m
    if isinstance(m, str):
        return resolve_material(m, m, key)
    raise ConfigError(key, f"= {m!r} must be a Material or a preset name")


def resolve_material(label: str, spec: Any, key: str) -> Material:
    """The material labelled ``label`` from a preset name, a Material, or a table (``preset``
    plus overrides, or a full SI record)."""
    if isinstance(spec, Material):
        return spec if spec.name == label else spec.replace(name=label)
    if isinstance(spec, str):
        if spec not in PRESETS:
            raise ConfigError(key, f"= {spec!r} is not a preset; the presets are "
                                   f"{', '.join(PRESETS)}")
        return PRESETS[spec].replace(name=label)
    if not isinstance(spec, Mapping):
        raise ConfigError(key, f"= {spec!r} must be a preset name or a table")
    valid = ("preset", *_MATERIAL_FIELDS)
    _refuse_unknown(spec, valid, key)
    fields_ = {k: v for k, v in spec.items() if k != "preset"}
    try:
        if "preset" in spec:
            preset = _text(f"{key}.preset", spec["preset"])
            return resolve_material(label, preset, f"{key}.preset").replace(**fields_)
        if "density" not in spec:
            raise ConfigError(f"{key}.density", "is required (or name a preset)")
        return Material(name=label, **fields_)
    except ConfigError:
        raise
    except ValueError as e:
        # Material's own message reads "Material('label').field: reason": re-anchor it at key
        msg, prefix = str(e), f"Material({label!r})."
        if msg.startswith(prefix) and ": " in msg:
            sub, reason = msg[len(prefix):].split(": ", 1)
            raise ConfigError(f"{key}.{sub}", reason) from None
        raise ConfigError(key, msg) from None


def _law_ready(m: Material, law: str, key: str) -> None:
    """The fields the contact law reads must be there (§3.2.1 linear: k; §3.2.2 Hertz: G, ν)."""
    if law == "hertz" and (m.shear_modulus is None or m.poisson is None):
        raise ConfigError(f"{key}.shear_modulus", "the Hertz law needs shear_modulus and poisson")
    if law == "linear" and m.stiffness is None:
        raise ConfigError(f"{key}.stiffness", "the linear law needs stiffness")


# ---- tables ↔ dataclasses -----------------------------------------------------------------

def _refuse_unknown(table: Mapping[str, Any], valid: Sequence[str], path: str) -> None:
    for k in table:
        if k not in valid:
            raise ConfigError(_join(path, str(k)),
                              f"is not a valid key; valid keys: {', '.join(valid)}")


def from_table(cls: type, table: Any, path: str) -> Any:
    """Build dataclass ``cls`` from a mapping; unknown keys are refused, errors name ``path``."""
    if isinstance(table, cls):
        return table
    if not isinstance(table, Mapping):
        raise ConfigError(path, f"= {table!r} must be a table")
    names = [f.name for f in fields(cls)]
    _refuse_unknown(table, names, path)
    kwargs = dict(table)
    try:
        return cls(**kwargs)
    except ConfigError as e:
        raise ConfigError(_join(path, e.key), e.reason) from None
    except TypeError as e:   # a required key is missing
        missing = [f.name for f in fields(cls) if f.name not in table
                   and f.default is dataclasses.MISSING
                   and f.default_factory is dataclasses.MISSING]
        if missing:
            raise ConfigError(_join(path, missing[0]), "is required") from None
        raise ConfigError(path, str(e)) from None


def _node(cls: type, key: str, value: Any) -> Any:
    return from_table(cls, value, key)


def _to_table(obj: Any) -> Any:
    if isinstance(obj, Study):
        out = {f.name: _to_table(getattr(obj, f.name)) for f in fields(obj)
               if f.name != "materials"}
        out["materials"] = {m.name: {k: v for k, v in dataclasses.asdict(m).items()
                                     if k != "name" and v is not None}
                            for m in obj.materials}
        return out
    if isinstance(obj, Composition):
        out = {"fractions": dict(obj.fractions), "by": obj.by}
        return out | ({"rubber": obj.rubber} if obj.rubber is not None else {})
    if dataclasses.is_dataclass(obj):
        return {f.name: _to_table(getattr(obj, f.name)) for f in fields(obj)
                if getattr(obj, f.name) is not None}
    if isinstance(obj, tuple):
        return [_to_table(x) for x in obj]
    return obj
