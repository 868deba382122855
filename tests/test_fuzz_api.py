"""Property-based tests of the input contract of `graindem.Simulation` and of the native
`graindem._graindem.Engine`.

The contract: every call either succeeds or raises ``ValueError`` whose message starts with the
name of the offending field (``radius[3]: = -1 must be ...``), or, while stepping, the documented
``InstabilityError``. Nothing else escapes: no ``TypeError``, no ``OverflowError``, and never a
``pyo3_runtime.PanicException`` (a ``BaseException``, which is why the checks catch
``BaseException``). A call that succeeds leaves a finite state: positions, velocities, angular
velocities, forces and torques are finite and no energy is NaN.

Scenes have 1 to 50 spheres with random radii, positions, velocities, materials, laws, boxes,
time steps, integrators and bonds; one test puts exactly one field at or beyond its valid range
and checks that the error names that field, another draws every field from valid, extreme and
invalid values at once. The runs are short (a few steps) so that the file takes well under a
minute; ``GRAINDEM_FUZZ_EXAMPLES`` scales the number of examples up for a longer search.
"""

from __future__ import annotations

import functools
import math
import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from graindem import (
    GLASS,
    LINEAR_GLASS,
    RUBBER_1,
    SI,
    Bond,
    InstabilityError,
    Material,
    Simulation,
    UnitSystem,
    _graindem,
    effective_modulus,
)

EXAMPLES = int(os.environ.get("GRAINDEM_FUZZ_EXAMPLES", "300"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=os.environ.get("GRAINDEM_FUZZ_RANDOM") is None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much],
)
RUN_STEPS = 25

# Every name an error message may start with: the arguments of Simulation and Engine, their
# engine-side parts (the pair tables, bond arrays, restart keys) and the classes that validate
# their own fields.
KNOWN_FIELDS = {
    "radius", "position", "velocity", "angular_velocity", "materials", "material", "mass",
    "fixed", "law", "tangential", "attraction", "integrator", "dt", "background_damping",
    "rotational_damping", "gravity", "box", "skin", "bonds", "units", "threads",
    "max_overlap_fraction", "steps", "chunk", "duration", "velocity_gradient", "normal",
    "pair_params", "pair_table", "stiffness", "damping", "tangential_stiffness",
    "tangential_damping", "friction_static", "friction_dynamic", "Material", "UnitSystem",
    "state", "force", "torque", "time", "step", "spring", "spring_i", "spring_j", "springs",
    "contacts", "contact_i", "contact_j", "contact_force", "contact_torque_i",
    "contact_torque_j", "contact_normal_force", "contact_overlap", "neighbor_reference",
    "neighbor_reference_box", "forces_valid", "slip_pending",
}
_ROOT = re.compile(r"^([A-Za-z_]+)")


def field_of(message: str) -> str:
    """The field a ValueError names: the identifier its message starts with."""
    m = _ROOT.match(message)
    return m.group(1) if m else ""


def attempt(call, field: str | None = None):
    """Runs ``call()``; returns its result, or the ValueError / InstabilityError it raised.

    Any other exception fails the test. A ValueError must start with a known field name, and
    with ``field`` when given."""
    try:
        return call()
    except InstabilityError as e:
        assert "unstable at step" in str(e), str(e)
        return e
    except ValueError as e:
        msg = str(e)
        assert field_of(msg) in KNOWN_FIELDS, f"the message names no known field: {msg!r}"
        if field is not None:
            assert field in msg.split(":")[0], f"expected the field {field!r} in {msg!r}"
        return e
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:  # noqa: BLE001 - a PanicException is a BaseException
        pytest.fail(f"{type(e).__module__}.{type(e).__name__} escaped: {e}")


def failed(result) -> bool:
    return isinstance(result, ValueError | InstabilityError)


def assert_finite(sim) -> None:
    """The state of ``sim`` (a Simulation or an Engine) holds no NaN or infinity."""
    for name in ("position", "velocity", "angular_velocity", "force", "torque"):
        a = np.asarray(getattr(sim, name))
        assert np.isfinite(a).all(), f"{name} is not finite: {a}"
    energies = sim.energies()
    assert not any(math.isnan(v) for v in energies.values()), energies


def run_and_check(sim, steps: int = RUN_STEPS) -> None:
    """Steps ``sim``; a run that succeeds must leave a finite state and finite measurements."""
    if failed(attempt(lambda: sim.run(steps))):
        return
    if failed(attempt(sim.energies)):
        return
    assert_finite(sim)
    if isinstance(sim, Simulation):
        s = attempt(sim.stress)
        if s is not None and not failed(s):
            assert not np.isnan(s).any(), s
        assert np.isfinite(sim.momentum()).all()


# ---- scenes ---------------------------------------------------------------------------------

MATERIAL_CHOICES = {
    "linear": [LINEAR_GLASS, LINEAR_GLASS.replace(friction=0.5, name="rough"),
               LINEAR_GLASS.replace(stiffness=1e5, damping=0.0, name="soft")],
    "hertz": [GLASS, RUBBER_1, GLASS.replace(friction=0.3, name="rough glass")],
}


@st.composite
def scenes(draw) -> dict:
    """A valid scene in SI units: 1..50 spheres, dilute enough that most scenes can run."""
    n = draw(st.integers(1, 50))
    law = draw(st.sampled_from(["linear", "hertz", None]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    r_mean = draw(st.sampled_from([1e-5, 1e-4, 1e-3, 1e-2]))
    radius = r_mean * rng.uniform(0.5, 1.5, n)
    pool = MATERIAL_CHOICES[law or "linear"]
    materials = draw(st.lists(st.sampled_from(pool), min_size=1, max_size=3))
    kw = {
        "radius": radius,
        "materials": materials,
        "material": rng.integers(0, len(materials), n),
        "law": law,
        "dt": 1e-8,
        "integrator": draw(st.sampled_from(
            ["velocity_verlet", "velocity_verlet_predicted", "symplectic_euler"])),
        "tangential": draw(st.sampled_from([None, "none", "linear", "mindlin"])),
        "attraction": draw(st.sampled_from(["allowed", "clamped"])),
        "background_damping": draw(st.sampled_from([0.0, 0.1, 10.0])),
        "gravity": draw(st.sampled_from([(0, 0, 0), (0, 0, -9.81)])),
        "threads": draw(st.sampled_from([0, 1, 2])),
    }
    skin = 0.1 * r_mean
    reach = 2 * radius.max() + skin
    fraction = draw(st.sampled_from([0.01, 0.1, 0.4]))
    edge = max(2.2 * 2 * reach, (n * 4 / 3 * np.pi * r_mean**3 / fraction) ** (1 / 3))
    kw["position"] = rng.uniform(0, edge, (n, 3))
    if draw(st.booleans()):
        kw["box"] = [edge, edge, edge]
    v_scale = draw(st.sampled_from([0.0, 1e-3, 1.0, 10.0]))
    kw["velocity"] = rng.normal(0, v_scale, (n, 3))
    if draw(st.booleans()):
        kw["angular_velocity"] = rng.normal(0, v_scale / r_mean, (n, 3))
    if draw(st.booleans()):
        kw["fixed"] = rng.random(n) < 0.2
    if n >= 2 and draw(st.booleans()):
        kw["bonds"] = [Bond(int(i), int((i + 1) % n), 1e3, float(radius[i] * 2), 0.01)
                       for i in rng.choice(n, size=min(n, 3), replace=False)]
    # Δt as a fraction of the scene's stability limit; beyond it only with allow_unstable_dt.
    fraction = draw(st.sampled_from([0.01, 0.1, 0.5, 0.9, 2.0, 10.0, 1e3]))
    probe = Simulation(**kw, allow_unstable_dt=True)
    limit = probe.stability_limit()
    if limit is not None:
        kw["dt"] = fraction * limit["dt_max"]
        kw["allow_unstable_dt"] = fraction > 1
    return kw


# ---- values at and beyond the valid range, per field ------------------------------------------
# Each entry maps n (the particle count) to a value that the field must refuse.

NAN, INF = float("nan"), float("inf")


def _per_particle_vectors() -> list:
    return [
        lambda n: np.full((n, 3), NAN),
        lambda n: np.full((n, 3), INF),
        lambda n: np.full((n, 3), -INF),
        lambda n: np.zeros((n + 1, 3)),
        lambda n: np.zeros((n, 2)),
        lambda n: np.zeros((n, 3, 1)),
        lambda n: np.zeros(3 * n),
        lambda n: [[0.0, 0.0]] + [[0.0, 0.0, 0.0]] * (n - 1),
        lambda n: [["a", 0, 0]] * n,
        lambda n: np.zeros((n, 3), dtype=complex) + 1j,
        lambda n: "abc",
        lambda n: {"x": 1},
        lambda n: [[1e309, 0.0, 0.0]] * n,
    ]


def _positive_scalar() -> list:
    return [lambda n, v=v: v for v in (0.0, -1.0, -0.0, NAN, INF, -INF, "1e-8", None, [1e-8], True,
                                  1j, 10**400)]


def _non_negative_scalar() -> list:
    return [lambda n, v=v: v for v in (-1.0, -1e-300, NAN, INF, -INF, "0.1", [0.1], False, 1j)]


BAD: dict[str, list] = {
    "radius": [
        lambda n: np.full(n, NAN), lambda n: np.zeros(n), lambda n: -np.ones(n),
        lambda n: np.full(n, INF), lambda n: np.full(n, 1e300), lambda n: np.full(n, 1e-300),
        lambda n: np.ones((n, 1)), lambda n: ["a"] * n, lambda n: [1.0, [1.0]] * n,
        lambda n: [], lambda n: 1e-3, lambda n: None,
    ],
    "position": _per_particle_vectors(),
    "velocity": _per_particle_vectors(),
    "angular_velocity": _per_particle_vectors(),
    "mass": [lambda n: np.full(n, NAN), lambda n: np.zeros(n), lambda n: -np.ones(n),
             lambda n: np.full(n, INF), lambda n: np.ones(n + 1), lambda n: ["m"] * n,
             lambda n: np.ones((n, 2))],
    "material": [lambda n: np.full(n, 7), lambda n: np.full(n, -1), lambda n: np.zeros(n),
                 lambda n: ["a"] * n, lambda n: np.zeros(n + 1, int),
                 lambda n: [[0]] * n, lambda n: [0, [0]] * n, lambda n: np.full(n, 2**40)],
    "materials": [lambda n: [], lambda n: [5], lambda n: 5, lambda n: None,
                  lambda n: "glass", lambda n: [LINEAR_GLASS, "glass"]],
    "fixed": [lambda n: np.zeros(n + 1, bool), lambda n: [2] * n, lambda n: ["a"] * n,
              lambda n: [[True]] * n, lambda n: [{}] * n, lambda n: "abc",
              lambda n: [True, [True]] * n],
    "dt": _positive_scalar(),
    "max_overlap_fraction": _positive_scalar(),
    "background_damping": _non_negative_scalar() + [lambda n: None],
    "skin": _non_negative_scalar(),
    "law": [lambda n, v=v: v for v in ("LINEAR", "", 5, ["linear"], b"linear", "hooke",
                                  np.array(["linear", "hertz"]))],
    "tangential": [lambda n, v=v: v for v in ("coulomb", "", 0, ["none"], b"none")],
    "attraction": [lambda n, v=v: v for v in ("repulsive", None, 1, ["allowed"])],
    "integrator": [lambda n, v=v: v for v in ("rk4", "", 5, None, ["velocity_verlet"])],
    "gravity": [lambda n, v=v: v for v in ((0, 0), (NAN, 0, 0), (INF, 0, 0), "abc", None,
                                      [[0, 0, 0]], (0, 0, "a"), [0, [0], 0])],
    "box": [lambda n, v=v: v for v in ((0, 1, 1), (-1, 1, 1), (NAN, 1, 1), (INF, 1, 1), (1, 1),
                                  "abc", [[1, 0], [0, 1]], np.zeros((3, 3)),
                                  [[1, 0, 0], [0, 1, 0], [0, 0, -1]], (1e-9, 1e-9, 1e-9),
                                  (1e300, 1e300, 1e300), [[1, 2], [3]], (1e-300,) * 3)],
    "threads": [lambda n, v=v: v for v in (-1, 1025, 10**6, 2**70, 1.5, "2", True, None)],
    "units": [lambda n, v=v: v for v in ("SI", 5, None, "thesis")],
    "bonds": [
        lambda n: [Bond(0, n, 1.0, 1e-3)], lambda n: [Bond(-1, 0, 1.0, 1e-3)],
        lambda n: [Bond(0, 0, 1.0, 1e-3)], lambda n: [Bond(0, 1 % n, -1.0, 1e-3)],
        lambda n: [Bond(0, 1 % n, NAN, 1e-3)], lambda n: [Bond(0, 1 % n, 1.0, -1.0)],
        lambda n: [Bond(0, 1 % n, 1.0, INF)], lambda n: [Bond(0, 1 % n, 1.0, 1e-3, -1.0)],
        lambda n: [Bond(0.0, 1 % n, 1.0, 1e-3)], lambda n: [Bond(0, 1 % n, "k", 1e-3)],
        lambda n: [(0, 1, 1.0, 1e-3)], lambda n: 5, lambda n: [None],
        lambda n: [Bond(True, 1 % n, 1.0, 1e-3)],
    ],
}
# A skin too large for the box is reported as the box being too small (the message gives the
# range 2 r_max + skin it must exceed).
ALSO_NAMED = {"skin": ("box", "skin")}


@FUZZ
@given(scene=scenes(), data=st.data())
def test_one_field_beyond_its_range_is_refused_by_name(scene, data):
    field = data.draw(st.sampled_from(sorted(BAD)), label="field")
    make = data.draw(st.sampled_from(BAD[field]), label="value")
    n = len(scene["radius"])
    kw = dict(scene)
    if field == "bonds" and n < 2:
        kw["radius"] = np.append(kw["radius"], kw["radius"][0])
        kw["position"] = np.vstack([kw["position"], kw["position"][0] + 0.5])
        for k in ("velocity", "angular_velocity"):
            if k in kw:
                kw[k] = np.vstack([kw[k], np.zeros(3)])
        kw["material"] = np.append(kw["material"], 0)
        kw.pop("fixed", None)
        n = 2
    kw[field] = make(n)
    if field == "box" and kw["law"] is None:
        kw["law"] = "linear"  # without contacts any box is wide enough
    result = attempt(lambda: Simulation(**kw))
    assert isinstance(result, ValueError), f"{field}={kw[field]!r} was accepted"
    names = ALSO_NAMED.get(field, (field,))
    head = str(result).split(":")[0]
    assert any(name in head for name in names), f"{field}: {result}"


# Values that are valid but extreme: the scene must build and run, or stop with a named error.
EXTREME = {
    "dt": [1e-300, 1e-30, 1e-3, 1.0, 1e30, 1e300],
    "velocity": [lambda n: np.full((n, 3), 1e300), lambda n: np.full((n, 3), 1e150),
                 lambda n: np.full((n, 3), -1e10)],
    "angular_velocity": [lambda n: np.full((n, 3), 1e300), lambda n: np.full((n, 3), 1e12)],
    "mass": [lambda n: np.full(n, 1e-300), lambda n: np.full(n, 1e300),
             lambda n: np.full(n, 5e-324)],
    "gravity": [(0, 0, 1e300), (1e30, -1e30, 0), (0, 0, -1e-300)],
    "background_damping": [1e300, 1e30, 5e-324],
    "max_overlap_fraction": [5e-324, 1e-12, 1e300],
    "skin": [0.0, 1e-300, 1e300],
    "position": [lambda n: np.full((n, 3), 1e300), lambda n: np.zeros((n, 3)),
                 lambda n: np.arange(3 * n, dtype=float).reshape(n, 3) * 1e-300],
    "materials": [[LINEAR_GLASS.replace(stiffness=1e300, name="stiff")],
                  [LINEAR_GLASS.replace(stiffness=1e-300, name="limp")],
                  [LINEAR_GLASS.replace(damping=1e300, name="viscous")],
                  [LINEAR_GLASS.replace(friction=1e300, tangential_stiffness=1e300, name="t")],
                  [GLASS.replace(shear_modulus=1e-300, name="g0")],
                  [GLASS.replace(poisson=-0.999999, name="auxetic")]],
    "units": [SI, UnitSystem(mass=1e-100, length=1e-50, time=1e50),
              UnitSystem(mass=1e50, length=1e-50, time=1e50)],
}


@FUZZ
@given(scene=scenes(), data=st.data())
def test_extreme_valid_values_run_or_stop_with_a_named_error(scene, data):
    field = data.draw(st.sampled_from(sorted(EXTREME)), label="field")
    value = data.draw(st.sampled_from(EXTREME[field]), label="value")
    n = len(scene["radius"])
    kw = dict(scene)
    kw[field] = value(n) if callable(value) else value
    if field == "materials":
        kw["material"] = np.zeros(n, int)
    sim = attempt(lambda: Simulation(**kw))
    if failed(sim):
        return
    run_and_check(sim)


# ---- everything at once -----------------------------------------------------------------------

def _any_value(field: str):
    """Valid, extreme or invalid values of ``field``, as functions of n."""
    values = list(BAD.get(field, []))
    values += [v if callable(v) else (lambda n, v=v: v) for v in EXTREME.get(field, [])]
    return st.sampled_from(values)


@FUZZ
@given(scene=scenes(), data=st.data())
def test_any_mix_of_values_never_escapes_the_contract(scene, data):
    n = len(scene["radius"])
    kw = dict(scene)
    for field in sorted(set(BAD) | set(EXTREME)):
        if data.draw(st.integers(0, 9), label=f"touch {field}") == 0:
            kw[field] = data.draw(_any_value(field), label=field)(n)
    sim = attempt(lambda: Simulation(**kw))
    if failed(sim):
        return
    run_and_check(sim)


# ---- calls on a built simulation ---------------------------------------------------------------

CALL_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.sampled_from(["1", "", None, True, [1.0], (1, 2, 3), 1j, b"x", {}]),
)


def _matrices(n_rows: st.SearchStrategy) -> st.SearchStrategy:
    return st.one_of(
        n_rows.flatmap(lambda n: st.lists(
            st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3),
            min_size=n, max_size=n)),
        CALL_VALUES,
        st.sampled_from([np.eye(3) * 1e300, -np.eye(3), np.zeros((3, 3)), np.eye(4),
                         np.full((3, 3), NAN), [[1, 0, 0], [0, 1]]]),
    )


SIM_CALLS = {
    "dt": lambda sim, v: setattr(sim, "dt", v),
    "background_damping": lambda sim, v: setattr(sim, "background_damping", v),
    "position": lambda sim, v: setattr(sim, "position", v),
    "velocity": lambda sim, v: setattr(sim, "velocity", v),
    "angular_velocity": lambda sim, v: setattr(sim, "angular_velocity", v),
    "velocity_gradient": lambda sim, v: setattr(sim, "velocity_gradient", v),
    "box": lambda sim, v: sim.deform_box_to(v),
    "steps": lambda sim, v: sim.run(v),
    "chunk": lambda sim, v: sim.run(RUN_STEPS, chunk=v),
    "duration": lambda sim, v: sim.run_for(v),
}
RUNS = ("steps", "chunk", "duration")


def _call_values(field: str, n: int, dt: float) -> st.SearchStrategy:
    if field in ("position", "velocity", "angular_velocity"):
        return _matrices(st.sampled_from([n, n + 1, max(n - 1, 0)]))
    if field in ("velocity_gradient", "box"):
        return _matrices(st.just(3))
    if field == "steps":
        return st.one_of(st.integers(-5, RUN_STEPS), CALL_VALUES.filter(
            lambda v: not isinstance(v, int) or isinstance(v, bool) or v < 0))
    if field == "duration":
        return st.one_of(st.floats(-1.0, 30 * dt), st.sampled_from([NAN, INF, -INF, "1", None]))
    return CALL_VALUES


@FUZZ
@given(scene=scenes(), data=st.data())
def test_setters_and_runs_with_any_argument(scene, data):
    sim = attempt(lambda: Simulation(**scene))
    if failed(sim):
        return
    for _ in range(3):
        field = data.draw(st.sampled_from(sorted(SIM_CALLS)), label="call")
        value = data.draw(_call_values(field, sim.n, scene["dt"]), label="value")
        result = attempt(functools.partial(SIM_CALLS[field], sim, value),
                         field=None if field in RUNS else field)
        if failed(result):
            if field in RUNS:
                return  # a failed run leaves the state of the failing step
            continue
        if failed(attempt(sim.energies)):
            return
        assert_finite(sim)


# ---- the native Engine, directly ---------------------------------------------------------------

PAIR_KEYS = ("stiffness", "damping", "tangential_stiffness", "tangential_damping",
             "friction_static", "friction_dynamic")


def engine_kwargs(scene: dict) -> dict:
    """The native arguments of a scene, in SI (the engine is unit-agnostic)."""
    n = len(scene["radius"])
    r = np.asarray(scene["radius"], float)
    m = len(scene["materials"])
    law = scene["law"]
    friction = 0.3
    tables = {
        "stiffness": np.full((m, m), 1e8 if law != "hertz" else 2.4e10),
        "damping": np.full((m, m), 1.0),
        "tangential_stiffness": np.full((m, m), 2e7),
        "tangential_damping": np.full((m, m), 0.2),
        "friction_static": np.full((m, m), friction),
        "friction_dynamic": np.full((m, m), friction),
    }
    bonds = None
    if n >= 2:
        bonds = {"i": np.array([0], np.uint32), "j": np.array([1], np.uint32),
                 "stiffness": np.array([1e3]), "rest_length": np.array([2 * r[0]]),
                 "damping": np.array([0.0])}
    box = scene.get("box")
    return {
        "position": np.asarray(scene["position"], float),
        "velocity": np.asarray(scene["velocity"], float),
        "angular_velocity": np.zeros((n, 3)),
        "radius": r,
        "mass": 2500.0 * 4 / 3 * np.pi * r**3,
        "material": np.asarray(scene["material"]).astype(np.uint32),
        "fixed": np.zeros(n, bool),
        "pair_params": tables,
        "normal": law,
        "tangential": scene["tangential"] or "none",
        "attraction": scene["attraction"],
        "dt": scene["dt"],
        "integrator": scene["integrator"],
        "background_damping": scene["background_damping"],
        "rotational_damping": 0.0,
        "gravity": list(scene["gravity"]),
        "box_matrix": None if box is None else np.diag(np.asarray(box, float)),
        "skin": 0.1 * float(r.mean()),
        "bonds": bonds,
        "max_overlap_fraction": 0.5,
        "threads": scene["threads"],
    }


def _engine_bad(field: str, kw: dict):
    """Strategies of invalid native values of ``field`` (kw gives the shapes)."""
    n = len(kw["radius"])
    if field in ("position", "velocity", "angular_velocity"):
        return st.sampled_from([np.full((n, 3), NAN), np.zeros((n + 1, 3)), np.zeros((n, 2)),
                                np.zeros((n, 3), np.float32), [[0.0, 0.0, 0.0]] * n,
                                np.zeros((n, 3), complex), "abc", None, np.zeros(3 * n),
                                np.full((n, 3), -INF)])
    if field in ("radius", "mass"):
        return st.sampled_from([np.full(n, NAN), np.zeros(n), -np.ones(n), np.full(n, INF),
                                np.ones(n + 1), np.ones(n, np.float32), [1.0] * n, "r",
                                np.ones((n, 1)), None])
    if field == "material":
        return st.sampled_from([np.full(n, 99, np.uint32), np.zeros(n, np.int64),
                                np.zeros(n + 1, np.uint32), [0] * n, "m", None,
                                np.zeros(n, float)])
    if field == "fixed":
        return st.sampled_from([np.zeros(n, np.uint8), np.zeros(n + 1, bool), [False] * n,
                                None, "f"])
    if field in ("dt", "max_overlap_fraction"):
        return st.sampled_from([0.0, -1.0, NAN, INF, "1", None, [1.0], 1j, 10**400])
    if field in ("background_damping", "rotational_damping", "skin"):
        return st.sampled_from([-1.0, NAN, INF, -INF, "1", None, [1.0]])
    if field in ("normal", "tangential", "attraction", "integrator"):
        return st.sampled_from(["", "unknown", 5, ["linear"], b"linear"]
                               + ([] if field == "normal" else [None]))
    if field == "gravity":
        return st.sampled_from([[0, 0], [NAN, 0, 0], "abc", None, np.zeros(3), 5, [INF] * 3])
    if field == "box_matrix":
        return st.sampled_from([np.zeros((3, 3)), -np.eye(3), np.eye(3) * NAN, np.eye(4),
                                np.eye(3, dtype=np.float32), [[1, 0, 0]] * 3, "box",
                                np.eye(3) * 1e300, np.eye(3) * 1e-9, np.eye(3)[:, [1, 0, 2]]])
    if field == "threads":
        return st.sampled_from([-1, 1025, 2**70, 1.5, "2", None])
    if field == "pair_params":
        m = kw["pair_params"]["stiffness"].shape[0]
        variants = [None, "table", 5, {}]
        for key in PAIR_KEYS:
            for bad in (np.full((m, m), NAN), -np.ones((m, m)), np.ones((m, m + 1)),
                        np.ones((m + 1, m + 1)), np.ones((m, m), np.float32), "x",
                        np.ones(m), None):
                variants.append({**kw["pair_params"], key: bad})
            variants.append({k: v for k, v in kw["pair_params"].items() if k != key})
        if m > 1:
            asym = kw["pair_params"]["stiffness"].copy()
            asym[0, 1] *= 2
            variants.append({**kw["pair_params"], "stiffness": asym})
        variants.append({**kw["pair_params"],
                         "friction_dynamic": kw["pair_params"]["friction_static"] + 1})
        variants.append({k: np.zeros((0, 0)) for k in PAIR_KEYS})
        return st.sampled_from(variants)
    if field == "bonds":
        b = kw["bonds"] or {"i": np.array([0], np.uint32), "j": np.array([0], np.uint32),
                            "stiffness": np.ones(1), "rest_length": np.ones(1),
                            "damping": np.zeros(1)}
        variants = ["bonds", 5, {}]
        for key in b:
            for bad in (None, np.full(1, NAN), -np.ones(1), np.ones(2), "x",
                        np.array([n + 5], np.uint32), np.array([0], np.int64)):
                variants.append({**b, key: bad})
        variants.append({**b, "j": b["i"].copy()})
        return st.sampled_from(variants)
    raise AssertionError(field)


ENGINE_FIELDS = ("position", "velocity", "angular_velocity", "radius", "mass", "material",
                 "fixed", "pair_params", "normal", "tangential", "attraction", "dt",
                 "integrator", "background_damping", "rotational_damping", "gravity",
                 "box_matrix", "skin", "bonds", "max_overlap_fraction", "threads")
# How the engine names a field in its messages.
ENGINE_NAMES = {"box_matrix": ("box",), "pair_params": PAIR_KEYS + ("pair_params", "pair_table"),
                "bonds": ("bonds",)}


@FUZZ
@given(scene=scenes(), data=st.data())
def test_native_engine_refuses_each_bad_field_by_name(scene, data):
    kw = engine_kwargs(scene)
    field = data.draw(st.sampled_from(ENGINE_FIELDS), label="field")
    value = data.draw(_engine_bad(field, kw), label="value")
    kw[field] = value
    result = attempt(lambda: _graindem.Engine(**kw))
    if not failed(result):
        # A few values are valid for the engine (an empty pair of bonds, a lone particle's
        # bonds dict replaced by a valid one): the engine must then run cleanly.
        run_and_check(result)
        return
    names = ENGINE_NAMES.get(field, (field,))
    head = str(result).split(":")[0]
    assert isinstance(result, ValueError), result
    # radius sets the particle count: another array's length mismatch names radius as well
    assert any(name in head for name in names) or (
        field == "radius" and "length of radius" in str(result)), f"{field}: {result}"


@FUZZ
@given(scene=scenes(), data=st.data())
def test_native_engine_methods_and_restart_dicts(scene, data):
    engine = attempt(lambda: _graindem.Engine(**engine_kwargs(scene)))
    if failed(engine):
        return
    if failed(attempt(lambda: engine.run(3))):
        return
    state = engine.export_state()
    what = data.draw(st.sampled_from(["import", "set", "run", "box"]), label="call")
    if what == "import":
        key = data.draw(st.sampled_from(sorted(state)), label="key")
        bad = data.draw(st.one_of(CALL_VALUES, st.sampled_from([
            np.full_like(np.asarray(state[key], float), NAN) if state[key] is not None
            else np.eye(3) * NAN,
            np.zeros((0, 3)), np.zeros(0, np.uint32), np.array([10**6], np.uint32),
            np.eye(3) * 1e-300])), label="bad")
        corrupted = {**state, key: bad}
        if data.draw(st.booleans(), label="drop key"):
            del corrupted[key]
        result = attempt(functools.partial(engine.import_state, corrupted))
    elif what == "set":
        name = data.draw(st.sampled_from(["set_positions", "set_velocities",
                                          "set_angular_velocities", "set_velocity_gradient",
                                          "deform_box_to"]), label="setter")
        value = data.draw(_matrices(st.sampled_from([3, engine.n, engine.n + 1])),
                          label="value")
        if isinstance(value, list):
            try:
                value = np.array(value, float)
            except ValueError:
                pass  # ragged: passed on as a list, which the engine refuses
        result = attempt(functools.partial(getattr(engine, name), value))
    elif what == "run":
        steps = data.draw(CALL_VALUES.filter(lambda v: not isinstance(v, int) or v < 0
                                             or isinstance(v, bool) or v <= RUN_STEPS),
                          label="steps")
        result = attempt(functools.partial(engine.run, steps))
    else:
        result = attempt(functools.partial(engine.import_state, "not a dict"), field="state")
        assert isinstance(result, ValueError)
    if what == "run" and failed(result):
        return  # a failed run leaves the state of the failing step
    if not failed(attempt(engine.ensure_forces)):
        assert_finite(engine)


# ---- materials and unit systems ----------------------------------------------------------------

MATERIAL_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**400), 10**400),
    st.sampled_from([None, "1", True, [1.0], 1j]),
)


@FUZZ
@given(data=st.data())
def test_material_fields_are_validated_by_name(data):
    fields = ("density", "shear_modulus", "poisson", "stiffness", "damping", "hertz_viscosity",
              "tangential_stiffness", "tangential_damping", "friction", "friction_dynamic")
    kw = {"name": "m", "density": 2000.0, "stiffness": 1e8, "shear_modulus": 1e9,
          "poisson": 0.3}
    field = data.draw(st.sampled_from(fields), label="field")
    kw[field] = data.draw(MATERIAL_VALUES, label="value")
    result = attempt(lambda: Material(**kw))
    if failed(result):
        assert f".{field}" in str(result).split(":")[0] or "friction" in str(result), result
        return
    # A material the constructor accepts must build a scene or be refused by name.
    for law in ("linear", "hertz"):
        sim = attempt(lambda law=law: Simulation(
            radius=[1e-3, 1e-3], position=[[0, 0, 0], [1.9e-3, 0, 0]], materials=[result],
            law=law, dt=1e-9, box=[0.02] * 3))
        if not failed(sim):
            run_and_check(sim, 5)


@FUZZ
@given(mass=MATERIAL_VALUES, length=MATERIAL_VALUES, time=MATERIAL_VALUES)
def test_unit_systems_are_validated_by_name(mass, length, time):
    units = attempt(lambda: UnitSystem(mass=mass, length=length, time=time))
    if failed(units):
        assert str(units).startswith("UnitSystem"), units
        return
    sim = attempt(lambda: Simulation(radius=[1e-3], position=[[0, 0, 0]],
                                     materials=[LINEAR_GLASS], dt=1e-8, units=units))
    if not failed(sim):
        run_and_check(sim, 5)


# ---- regressions found by these tests ---------------------------------------------------------

def test_a_box_far_larger_than_the_spheres_builds_a_bounded_cell_grid():
    """A 1 m box of 0.1 µm spheres asked the cell list for ~10^20 cells (a capacity-overflow
    panic); the grid is now capped at about 8 cells per particle."""
    rng = np.random.default_rng(1)
    sim = Simulation(radius=np.full(100, 1e-7), position=rng.random((100, 3)),
                     materials=[LINEAR_GLASS], dt=1e-18, box=[1.0, 1.0, 1.0])
    sim.run(2)
    assert_finite(sim)


def test_coincident_centres_stop_the_run():
    """Two spheres at the same centre have no normal; they used to feel no force at all. Their
    overlap r_i + r_j now trips the overlap limit."""
    sim = Simulation(radius=[1e-3, 1e-3], position=[[0, 0, 0], [0, 0, 0]],
                     materials=[LINEAR_GLASS], dt=1e-8)
    with pytest.raises(InstabilityError, match="overlap reached 2.000"):
        sim.run(1)


def test_a_position_that_overflows_stops_the_run():
    """x + v Δt overflowing while ½ m v² is still finite (a very light particle, a huge Δt)
    used to leave an infinite position that wrapped to NaN."""
    sim = Simulation(radius=[1e-3], position=[[0, 0, 0]], velocity=[[1e150, 0, 0]],
                     mass=[1e-300], materials=[LINEAR_GLASS], dt=1e200, law=None)
    with pytest.raises(InstabilityError, match="position became non-finite"):
        sim.run(1)


def test_a_restart_dict_with_a_non_finite_neighbour_reference_is_refused():
    """A NaN reference position (or box) made the rebuild test always false: contacts were
    silently missed after the restart."""
    sim = Simulation(radius=[1e-3] * 2, position=[[0, 0, 0], [2.1e-3, 0, 0]],
                     materials=[LINEAR_GLASS], dt=1e-8, box=[0.02] * 3)
    for key in ("neighbor_reference", "neighbor_reference_box"):
        state = sim._engine.export_state()
        state[key] = np.full_like(state[key], NAN)
        with pytest.raises(ValueError, match=key):
            sim._engine.import_state(state)


def test_too_many_threads_are_refused_before_any_is_spawned():
    """threads = 10^5 used to hang the process spawning idle workers."""
    with pytest.raises(ValueError, match="threads"):
        Simulation(radius=[1e-3], position=[[0, 0, 0]], materials=[LINEAR_GLASS], dt=1e-8,
                   threads=100_000)
    kw = engine_kwargs({"radius": [1e-3], "position": [[0, 0, 0]], "velocity": [[0, 0, 0]],
                        "material": [0], "materials": [LINEAR_GLASS], "law": "linear",
                        "tangential": "none", "attraction": "allowed", "dt": 1e-8,
                        "integrator": "velocity_verlet", "background_damping": 0.0,
                        "gravity": (0, 0, 0), "threads": 100_000})
    with pytest.raises(ValueError, match="threads"):
        _graindem.Engine(**kw)


def test_a_box_too_small_is_reported_without_units():
    """The engine's length unit is not the caller's: the report gives the width as a fraction
    of twice the range 2·(2 r_max + skin) = 2·(2 mm + 0.1 mm), 3/4.2 here."""
    with pytest.raises(ValueError, match=r"box: is too small: .* it is 0\.7143 of it"):
        Simulation(radius=[1e-3] * 2, position=[[0, 0, 0], [1.5e-3, 0, 0]],
                   materials=[LINEAR_GLASS], dt=1e-8, box=[3e-3] * 3)


def test_a_refused_box_leaves_the_scene_as_it_was():
    """deform_box_to used to map the positions and replace the box before the neighbour list
    found the box too thin, leaving a box no later call could use."""
    sim = Simulation(radius=[1e-3] * 2, position=[[5e-3] * 3, [7.05e-3, 5e-3, 5e-3]],
                     materials=[LINEAR_GLASS], dt=1e-8, box=[0.02] * 3)
    x, h = sim.position, sim.box
    with pytest.raises(ValueError, match="box: is too small"):
        sim.deform_box_to(np.diag([0.02, 0.02, 3e-3]))
    np.testing.assert_array_equal(sim.position, x)
    np.testing.assert_array_equal(sim.box, h)
    sim.run(10)
    assert_finite(sim)


def test_a_bond_force_that_overflows_is_reported():
    """Bond and body forces are added after the pair sums are checked; a bond stretched beyond
    the float range (|l|² overflows, n = l/|l| = 0, 0·∞ = NaN) left NaN forces silently."""
    sim = Simulation(radius=[1e-3] * 2, position=[[0, 0, 0], [1e160, 0, 0]], law=None,
                     materials=[LINEAR_GLASS], dt=1e-8, bonds=[Bond(0, 1, 1.0, 0.0)])
    with pytest.raises(InstabilityError, match="force became non-finite"):
        sim.energies()


def test_a_shear_modulus_near_the_float_maximum_gives_a_finite_modulus():
    """E* = [3/2 Σ (1 − ν)/(2G)]⁻¹ divided by zero when 2G overflowed (ZeroDivisionError)."""
    g = 8.98846567431158e307
    m = GLASS.replace(shear_modulus=g, name="stiff")
    assert effective_modulus(m, m) == pytest.approx(g / (1.5 * (1 - m.poisson)), rel=1e-15)
    sim = attempt(lambda: Simulation(radius=[1e-3], position=[[0, 0, 0]], materials=[m],
                                     law="hertz", dt=1e-9))
    assert isinstance(sim, ValueError) and str(sim).startswith("dt: ")  # far too stiff
