"""Bad input is refused with a ``ValueError`` naming the field, at both layers.

The contract (design §6): the Python ``Simulation`` and the native ``graindem._graindem.Engine``
each check every value and raise ``ValueError`` whose message starts with the offending field
(``radius[1]: = 0 must be ...``). The Rust core never panics on user input; a panic crossing
PyO3 would surface as ``pyo3_runtime.PanicException``, a ``BaseException`` that is not a
``ValueError``. Every case below is run through ``refused``, which catches ``BaseException`` so
that such an escape fails the test instead of aborting the run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from graindem import GLASS, LINEAR_GLASS, Bond, Material, Simulation, _graindem

NAN, INF = math.nan, math.inf


def refused(call, field: str) -> str:
    """Runs ``call``; it must raise ``ValueError`` whose message starts with ``field``."""
    try:
        call()
    except BaseException as e:  # noqa: BLE001 - a PanicException is a BaseException
        assert type(e).__name__ != "PanicException", f"the engine panicked: {e}"
        assert isinstance(e, ValueError), f"{type(e).__name__}: {e}"
        assert str(e).startswith(field), f"{e!s} does not name {field!r}"
        return str(e)
    raise AssertionError(f"{field}: the bad value was accepted")


# ---- the Python front ------------------------------------------------------------------------

def scene(**changes) -> dict:
    """Arguments of a valid two-sphere scene (SI), with ``changes`` applied."""
    args = dict(radius=[1e-3, 1e-3], position=[[0, 0, 0], [3e-3, 0, 0]],
                velocity=[[1, 0, 0], [-1, 0, 0]], materials=[LINEAR_GLASS], law="linear",
                dt=1e-8, threads=1)
    args.update(changes)
    return args


def test_the_valid_scene_is_accepted():
    Simulation(**scene()).run(10)


SIMULATION_CASES = {
    "zero radius": (dict(radius=[1e-3, 0.0]), "radius[1]"),
    "negative radius": (dict(radius=[-1e-3, 1e-3]), "radius[0]"),
    "NaN radius": (dict(radius=[NAN, 1e-3]), "radius[0]"),
    "infinite radius": (dict(radius=[1e-3, INF]), "radius[1]"),
    "zero mass": (dict(mass=[1e-6, 0.0]), "mass[1]"),
    "negative mass": (dict(mass=[-1e-6, 1e-6]), "mass[0]"),
    "NaN mass": (dict(mass=[1e-6, NAN]), "mass[1]"),
    "NaN position": (dict(position=[[0, 0, 0], [3e-3, 0, NAN]]), "position[1][2]"),
    "infinite velocity": (dict(velocity=[[INF, 0, 0], [0, 0, 0]]), "velocity[0][0]"),
    "NaN angular velocity": (dict(angular_velocity=[[0, 0, 0], [0, NAN, 0]]),
                             "angular_velocity[1][1]"),
    "too many positions": (dict(position=[[0, 0, 0], [3e-3, 0, 0], [6e-3, 0, 0]]), "position"),
    "too few velocities": (dict(velocity=[[1, 0, 0]]), "velocity"),
    "positions of two components": (dict(position=[[0, 0], [3e-3, 0]]), "position"),
    "too many masses": (dict(mass=[1e-6] * 3), "mass"),
    "too few material ids": (dict(material=[0]), "material"),
    "too few fixed flags": (dict(fixed=[False]), "fixed"),
    "no particle": (dict(radius=[], position=np.zeros((0, 3)), velocity=None), "radius"),
    "unknown material id": (dict(material=[0, 1]), "material[1]"),
    "negative material id": (dict(material=[-1, 0]), "material[0]"),
    "zero dt": (dict(dt=0.0), "dt"),
    "negative dt": (dict(dt=-1e-8), "dt"),
    "NaN dt": (dict(dt=NAN), "dt"),
    "dt above the stability limit": (dict(dt=1e-6), "dt"),
    "unknown law": (dict(law="hooke"), "law"),
    "unknown tangential law": (dict(tangential="coulomb"), "tangential"),
    "unknown attraction": (dict(attraction="sticky"), "attraction"),
    "unknown integrator": (dict(integrator="leapfrog"), "integrator"),
    "box of two edges": (dict(box=[1.0, 1.0]), "box"),
    "flat box": (dict(box=[[1, 0, 0], [0, 1, 0], [0, 0, 0]]), "box"),
    "left-handed box": (dict(box=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), "box"),
    "NaN box": (dict(box=[1.0, NAN, 1.0]), "box"),
    "box narrower than twice the interaction range": (dict(box=[4e-3, 4e-3, 4e-3]), "box"),
    "negative background damping": (dict(background_damping=-0.1), "background_damping"),
    "NaN rotational damping": (dict(rotational_damping=NAN), "rotational_damping"),
    "negative skin": (dict(skin=-1e-4), "skin"),
    "NaN gravity": (dict(gravity=[0, 0, NAN]), "gravity"),
    "negative threads": (dict(threads=-1), "threads"),
    "zero overlap limit": (dict(max_overlap_fraction=0.0), "max_overlap_fraction"),
    "no material": (dict(materials=[]), "materials"),
    "not a material": (dict(materials=["glass"]), "materials[0]"),
    "bond to a missing particle": (dict(bonds=[Bond(0, 2, 1.0, 3e-3)]), "bonds[0].j"),
    "bond of zero stiffness": (dict(bonds=[Bond(0, 1, 0.0, 3e-3)]), "bonds[0].stiffness"),
    "bond of negative length": (dict(bonds=[Bond(0, 1, 1.0, -1.0)]), "bonds[0].rest_length"),
    "Hertz law without elastic constants": (dict(law="hertz"), "Material('glass (Table 5.1)')"),
    "linear law without a stiffness": (dict(materials=[GLASS]), "Material('glass').stiffness"),
}


@pytest.mark.parametrize("changes, field", SIMULATION_CASES.values(), ids=SIMULATION_CASES)
def test_simulation_refuses_bad_input_by_name(changes, field):
    refused(lambda: Simulation(**scene(**changes)), field)


MATERIAL_CASES = {
    "negative friction": (dict(friction=-0.1), "Material('m').friction"),
    "dynamic friction above static": (dict(friction=0.3, friction_dynamic=0.5),
                                      "Material('m').friction_dynamic"),
    "negative dynamic friction": (dict(friction_dynamic=-0.1), "Material('m').friction_dynamic"),
    "zero density": (dict(density=0.0), "Material('m').density"),
    "NaN stiffness": (dict(stiffness=NAN), "Material('m').stiffness"),
    "negative damping": (dict(damping=-1.0), "Material('m').damping"),
    "negative shear modulus": (dict(shear_modulus=-1e9), "Material('m').shear_modulus"),
    "Poisson ratio above 1/2": (dict(poisson=0.7), "Material('m').poisson"),
}


@pytest.mark.parametrize("changes, field", MATERIAL_CASES.values(), ids=MATERIAL_CASES)
def test_material_refuses_bad_values_by_name(changes, field):
    args = dict(name="m", density=2000.0, stiffness=1e8, friction=0.5)
    args.update(changes)
    refused(lambda: Material(**args), field)


def test_setters_and_runs_refuse_bad_values_by_name():
    sim = Simulation(**scene())

    def assign(name, value):
        return lambda: setattr(sim, name, value)

    refused(assign("dt", 0.0), "dt")
    refused(assign("dt", -1.0), "dt")
    refused(assign("background_damping", -1.0), "background_damping")
    refused(assign("rotational_damping", -1.0), "rotational_damping")
    refused(assign("position", [[0, 0, 0], [NAN, 0, 0]]), "position[1][0]")
    refused(assign("position", [[0, 0, 0]]), "position")
    refused(assign("velocity", [[0, 0, INF], [0, 0, 0]]), "velocity[0][2]")
    refused(assign("angular_velocity", np.zeros((3, 3))), "angular_velocity")
    refused(assign("velocity_gradient", np.zeros((3, 3))), "velocity_gradient")
    refused(lambda: sim.deform_box_to(np.eye(3)), "box")
    refused(lambda: sim.run(-1), "steps")
    refused(lambda: sim.run_for(-1.0), "duration")
    sim.run(10)  # still usable after the refusals


# ---- the native engine -----------------------------------------------------------------------

def engine_args(**changes) -> dict:
    """Keyword arguments of a valid native Engine (engine units), with ``changes`` applied."""
    one = np.ones((1, 1))
    zero = np.zeros((1, 1))
    args = dict(
        position=np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]),
        velocity=np.zeros((2, 3)),
        angular_velocity=np.zeros((2, 3)),
        radius=np.array([1.0, 1.0]),
        mass=np.array([8.0, 8.0]),
        material=np.array([0, 0], dtype=np.uint32),
        fixed=np.array([False, False]),
        pair_params=dict(stiffness=1e5 * one, damping=10 * one, tangential_stiffness=2e4 * one,
                         tangential_damping=zero.copy(), friction_static=0.5 * one,
                         friction_dynamic=0.5 * one),
        normal="linear", tangential="linear", attraction="allowed", dt=1e-3,
        integrator="velocity_verlet", background_damping=0.0, rotational_damping=0.0,
        gravity=[0.0, 0.0, 0.0], box_matrix=None, skin=0.1, bonds=None,
        max_overlap_fraction=0.5, threads=1,
    )
    args.update(changes)
    return args


def pair(**changes) -> dict:
    p = engine_args()["pair_params"]
    p.update({k: np.array([[v]]) for k, v in changes.items()})
    return p


def bonds(**changes) -> dict:
    b = dict(i=np.array([0], dtype=np.uint32), j=np.array([1], dtype=np.uint32),
             stiffness=np.array([1.0]), rest_length=np.array([3.0]), damping=np.array([0.0]))
    b.update(changes)
    return b


def test_the_valid_engine_is_accepted():
    _graindem.Engine(**engine_args()).run(10)


ENGINE_CASES = {
    "zero radius": (dict(radius=np.array([1.0, 0.0])), "radius[1]"),
    "negative radius": (dict(radius=np.array([-1.0, 1.0])), "radius[0]"),
    "infinite radius": (dict(radius=np.array([INF, 1.0])), "radius[0]"),
    "zero mass": (dict(mass=np.array([0.0, 8.0])), "mass[0]"),
    "negative mass": (dict(mass=np.array([8.0, -8.0])), "mass[1]"),
    "NaN position": (dict(position=np.array([[NAN, 0, 0], [3.0, 0, 0]])), "position[0][0]"),
    "infinite angular velocity": (dict(angular_velocity=np.array([[0, 0, 0], [0, 0, -INF]])),
                                  "angular_velocity[1][2]"),
    "velocity rows mismatch": (dict(velocity=np.zeros((3, 3))), "velocity"),
    "mass length mismatch": (dict(mass=np.array([8.0])), "mass"),
    "fixed length mismatch": (dict(fixed=np.array([False, False, True])), "fixed"),
    "positions of two components": (dict(position=np.zeros((2, 2))), "position"),
    "positions as a flat array": (dict(position=np.zeros(6)), "position"),
    "single-precision radii": (dict(radius=np.ones(2, dtype=np.float32)), "radius"),
    "material ids of the wrong type": (dict(material=np.array([0, 0])), "material"),
    "unknown material id": (dict(material=np.array([0, 3], dtype=np.uint32)), "material[1]"),
    "zero dt": (dict(dt=0.0), "dt"),
    "negative dt": (dict(dt=-1e-3), "dt"),
    "NaN dt": (dict(dt=NAN), "dt"),
    "negative friction": (dict(pair_params=pair(friction_static=-0.1)), "friction_static[0][0]"),
    "dynamic friction above static": (dict(pair_params=pair(friction_dynamic=0.9)),
                                      "friction_dynamic[0][0]"),
    "zero stiffness": (dict(pair_params=pair(stiffness=0.0)), "stiffness[0][0]"),
    "NaN damping": (dict(pair_params=pair(damping=NAN)), "damping[0][0]"),
    "pair tables of different shapes": (
        dict(pair_params={**pair(), "damping": np.zeros((2, 2))}), "damping"),
    "pair table missing a field": (
        dict(pair_params={k: v for k, v in pair().items() if k != "friction_dynamic"}),
        "friction_dynamic"),
    "empty pair table": (dict(pair_params={k: np.zeros((0, 0)) for k in pair()}), "pair_table"),
    "unknown normal law": (dict(normal="hooke"), "normal"),
    "unknown tangential law": (dict(tangential="coulomb"), "tangential"),
    "unknown attraction": (dict(attraction="sticky"), "attraction"),
    "unknown integrator": (dict(integrator="leapfrog"), "integrator"),
    "singular box": (dict(box_matrix=np.zeros((3, 3))), "box"),
    "NaN box": (dict(box_matrix=np.diag([50.0, NAN, 50.0])), "box"),
    "box of the wrong shape": (dict(box_matrix=np.eye(2)), "box"),
    "box too small": (dict(box_matrix=np.eye(3) * 4.0), "box"),
    "negative background damping": (dict(background_damping=-1.0), "background_damping"),
    "NaN rotational damping": (dict(rotational_damping=NAN), "rotational_damping"),
    "infinite gravity": (dict(gravity=[0.0, -INF, 0.0]), "gravity[1]"),
    "gravity of two components": (dict(gravity=[0.0, 0.0]), "gravity"),
    "negative skin": (dict(skin=-0.1), "skin"),
    "zero overlap limit": (dict(max_overlap_fraction=0.0), "max_overlap_fraction"),
    "absurd thread count": (dict(threads=10**6), "threads"),
    "bond to a missing particle": (dict(bonds=bonds(j=np.array([5], dtype=np.uint32))),
                                   "bonds[0]"),
    "bond of negative stiffness": (dict(bonds=bonds(stiffness=np.array([-1.0]))),
                                   "bonds[0].stiffness"),
    "bond arrays of different lengths": (dict(bonds=bonds(damping=np.zeros(2))),
                                         "bonds.damping"),
}


@pytest.mark.parametrize("changes, field", ENGINE_CASES.values(), ids=ENGINE_CASES)
def test_native_engine_refuses_bad_input_by_name(changes, field):
    refused(lambda: _graindem.Engine(**engine_args(**changes)), field)


def test_native_engine_methods_refuse_bad_values_by_name():
    e = _graindem.Engine(**engine_args())
    refused(lambda: e.set_positions(np.zeros((3, 3))), "position")
    refused(lambda: e.set_positions(np.array([[0, 0, 0], [NAN, 0, 0]])), "position[1][0]")
    refused(lambda: e.set_velocities(np.array([[0, 0, INF], [0, 0, 0.0]])), "velocity[0][2]")
    refused(lambda: e.set_angular_velocities(np.zeros((2, 2))), "angular_velocity")
    refused(lambda: e.set_velocity_gradient(np.zeros((3, 3))), "velocity_gradient")
    refused(lambda: e.deform_box_to(np.eye(3) * 50.0), "box")
    refused(lambda: setattr(e, "dt", 0.0), "dt")
    refused(lambda: setattr(e, "background_damping", -1.0), "background_damping")
    refused(lambda: setattr(e, "rotational_damping", NAN), "rotational_damping")
    state = e.export_state()
    refused(lambda: e.import_state({k: v for k, v in state.items() if k != "velocity"}),
            "velocity")
    refused(lambda: e.import_state({**state, "position": np.zeros((5, 3))}), "position")
    refused(lambda: e.import_state({**state, "time": NAN}), "time")
    e.run(10)  # still usable after the refusals
