"""Study files: TOML and Python give the same frozen study; every bad entry is refused with a
message that starts with its key path; ``quick`` shrinks a study; the samples of a study are the
Cartesian product of its axes with friction and rubber put into the materials."""

from __future__ import annotations

import copy
import dataclasses

import pytest

from graindem import GLASS, LINEAR_GLASS, RUBBER_1, RUBBER_3
from graindem.protocols.prepare import LINEAR_OVERLAP_LIMIT
from graindem.simulation import MAX_OVERLAP_FRACTION
from graindem.studies import ConfigError, Study, quick, samples
from graindem.studies.config import Axes, Phase, linear_response_available

MIXTURE_TOML = """
name = "glass-rubber"
description = "Hertz glass with rubber, Tables 6.1-6.2"

[materials]
glass = "glass"
rubber = { preset = "rubber_1", friction = 0.3 }

[contact]
law = "hertz"
tangential = "linear"

[packing]
particles = 4800
mean_radius = 2e-3
polydispersity = 3

[composition]
fractions = { glass = 1.0 }
rubber = "rubber"
by = "volume"

[prepare]
volume_fraction = 0.3
[[prepare.phases]]
name = "randomize"
steps = 20000
[[prepare.phases]]
name = "compress"
steps = 20000
volume_fraction = 0.5
[[prepare.phases]]
name = "relax"
steps = 20000
[[prepare.phases]]
name = "compress"
steps = 20000
volume_fraction = 0.75
[[prepare.phases]]
name = "decompress"
steps = 20000
volume_fraction = 0.55

[probe]
method = "dynamic"
amplitude = 1e-6
modes = ["isotropic", "pure_shear"]
relaxation = { criterion = "kinetic", threshold = 1e-8, max_steps = 100000 }

[sweep]
friction = [0.0, 0.3]
rubber_fraction = [0.0, 0.1, 0.2, 0.3, 0.5]
rubber_stiffness = ["rubber", "rubber_3"]
volume_fraction = [0.75, 0.7, 0.65, 0.6]
seeds = [1, 2, 3]

[quick]
particles = 300
step_factor = 0.05
"""


@pytest.fixture
def mixture() -> Study:
    return Study.from_toml(MIXTURE_TOML)


def test_toml_study_resolves_presets_and_overrides(mixture):
    assert mixture.name == "glass-rubber"
    glass, rubber = mixture.materials
    assert glass == GLASS.replace(name="glass")
    assert rubber == RUBBER_1.replace(name="rubber", friction=0.3)
    assert mixture.contact.law == "hertz"
    assert mixture.packing.particles == 4800 and mixture.packing.mean_radius == 2e-3
    assert [p.volume_fraction for p in mixture.prepare.phases] == [None, 0.5, None, 0.75, 0.55]
    assert mixture.prepare.branch == (0.55, 0.75)
    assert mixture.probe.relaxation.max_steps == 100000
    assert mixture.sweep.state_variable == "volume_fraction"
    assert mixture.sweep.seeds == (1, 2, 3)


def test_python_construction_equals_toml(mixture):
    built = Study(
        name="glass-rubber",
        description="Hertz glass with rubber, Tables 6.1-6.2",
        materials={"glass": GLASS, "rubber": RUBBER_1.replace(friction=0.3)},
        contact={"law": "hertz", "tangential": "linear"},
        packing={"particles": 4800, "mean_radius": 2e-3, "polydispersity": 3},
        composition={"fractions": {"glass": 1.0}, "rubber": "rubber"},
        prepare={"phases": [Phase("randomize", 20000), Phase("compress", 20000, 0.5),
                            Phase("relax", 20000), Phase("compress", 20000, 0.75),
                            Phase("decompress", 20000, 0.55)]},
        probe={"relaxation": {"threshold": 1e-8, "max_steps": 100000}},
        sweep=Axes(friction=[0, 0.3], rubber_fraction=[0, 0.1, 0.2, 0.3, 0.5],
                   rubber_stiffness=["rubber", "rubber_3"],
                   volume_fraction=[0.75, 0.7, 0.65, 0.6], seeds=[1, 2, 3]),
        quick={"particles": 300, "step_factor": 0.05},
    )
    assert built == mixture
    assert Study.from_dict(mixture.to_dict()) == mixture
    with pytest.raises(dataclasses.FrozenInstanceError):
        mixture.name = "other"


def test_defaults_are_the_thesis_linear_protocol():
    s = Study(name="f", materials={"glass": "linear_glass"}, sweep={"volume_fraction": [0.7]})
    assert s.materials == (LINEAR_GLASS.replace(name="glass"),)
    assert [(p.steps, p.volume_fraction) for p in s.prepare.phases] == [
        (4000, None), (4000, 0.5), (4000, None), (4000, 0.82), (4000, 0.5)]  # §5.3.1
    assert s.prepare.volume_fraction == 0.3
    assert s.contact.time_step == 1e-8 and s.contact.background_damping == 0.1  # Table 5.1
    assert s.probe.relaxation.threshold == 1e-8
    assert s.probe.relaxation.fallback == "fire"


def test_the_overlap_guard_defaults_to_the_preparation_s_for_the_law():
    """0.8 of the smaller radius for the linear law (its compression to ν = 0.82 reaches half a
    radius), the engine's 0.5 for Hertz; a value given is kept, and the default resolved so that
    the study file and the sample keys say what was used."""
    linear = Study(name="f", materials={"glass": "linear_glass"},
                   sweep={"volume_fraction": [0.7]})
    hertz = Study(name="h", materials={"glass": "glass"}, contact={"law": "hertz"},
                  sweep={"volume_fraction": [0.7]})
    assert linear.contact.max_overlap_fraction == LINEAR_OVERLAP_LIMIT == 0.8
    assert hertz.contact.max_overlap_fraction == MAX_OVERLAP_FRACTION == 0.5
    assert linear.to_dict()["contact"]["max_overlap_fraction"] == 0.8
    given = Study(name="f", materials={"glass": "linear_glass"},
                  contact={"max_overlap_fraction": 0.5}, sweep={"volume_fraction": [0.7]})
    assert given.contact.max_overlap_fraction == 0.5
    assert samples(given)[0].key != samples(linear)[0].key


def _toml_dict() -> dict:
    import tomllib

    return tomllib.loads(MIXTURE_TOML)


def _set(d: dict, path: str, value) -> dict:
    d = copy.deepcopy(d)
    *heads, last = path.split(".")
    node = d
    for h in heads:
        node = node[h]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value
    return d


_DELETE = object()

BAD = [
    ("sweep.friction", [0.0, 0.1, -0.1], "study.sweep.friction[2]: = -0.1 must be >= 0"),
    ("sweep.friction", [0.0, "x"], "study.sweep.friction[1]: = 'x' must be a number"),
    ("sweep.friction", 0.3, "study.sweep.friction: = 0.3 must be a list"),
    ("sweep.friction", [0.1, 0.1], "study.sweep.friction[1]: = 0.1 is repeated"),
    ("sweep.seeds", [1, -2], "study.sweep.seeds[1]: = -2 must be >= 0"),
    ("sweep.seeds", [1.5], "study.sweep.seeds[0]: = 1.5 must be an integer"),
    ("sweep.rubber_fraction", [0.5, 1.5], "study.sweep.rubber_fraction[1]: = 1.5 must be <= 1"),
    ("sweep.volume_fraction", [0.7, 0.9],
     "study.sweep.volume_fraction[1]: = 0.9 lies outside the decompression branch [0.55, 0.75]"),
    ("sweep.pressure", [1e5], "study.sweep.volume_fraction: give the probed states as exactly "
                              "one of volume_fraction, pressure"),
    ("sweep.rubber_stiffness", ["rubber_9"],
     "study.sweep.rubber_stiffness[0]: = 'rubber_9' is neither a study material"),
    ("sweep.speed", [1], "study.sweep.speed: is not a valid key; valid keys: friction, "
                         "volume_fraction, pressure, rubber_fraction, rubber_stiffness, seeds"),
    ("contact.law", "hooke", "study.contact.law: = 'hooke' is not one of 'linear', 'hertz'"),
    ("contact.time_step", 0, "study.contact.time_step: = 0 must be > 0"),
    ("contact.tangential", "none", "study.contact.tangential: = 'none' cannot carry"),
    ("packing.particles", 1, "study.packing.particles: = 1 must be >= 2"),
    ("packing.polydispersity", 0.5, "study.packing.polydispersity: = 0.5 must be >= 1"),
    ("packing.mean_radius", float("nan"), "study.packing.mean_radius: = nan must be finite"),
    ("packing.mean_radius", 10**400,
     "study.packing.mean_radius: is an integer beyond the range of a float"),
    ("packing.size", 3, "study.packing.size: is not a valid key; valid keys: particles, "
                        "mean_radius, polydispersity"),
    ("composition.by", "mass", "study.composition.by: = 'mass' is not one of 'volume', 'count'"),
    ("composition.fractions", {"glass": 1.0, "sand": 0.0},
     "study.composition.fractions.sand: names no material; the materials are glass, rubber"),
    ("composition.fractions", {"glass": 0.5, "rubber": 0.5},
     "study.composition.fractions.rubber: is set by sweep.rubber_fraction; leave it out"),
    ("composition.rubber", "sand", "study.composition.rubber: = 'sand' names no material"),
    ("materials.rubber", {"preset": "rubber_1", "friction": -1},
     "study.materials.rubber.friction: = -1 must be >= 0"),
    ("materials.rubber", {"preset": "rubber_1", "colour": "black"},
     "study.materials.rubber.colour: is not a valid key; valid keys: preset, density"),
    ("materials.rubber", {"preset": "rubber_7"},
     "study.materials.rubber.preset: = 'rubber_7' is not a preset; the presets are "
     "linear_glass, glass, rubber_1, rubber_2, rubber_3"),
    ("materials.rubber", {"shear_modulus": 5e7, "poisson": 0.5},
     "study.materials.rubber.density: is required"),
    ("materials.rubber", {"density": 1270, "shear_modulus": 5e7, "poisson": 0.7},
     "study.materials.rubber.poisson: = 0.7 must lie in (-1, 0.5]"),
    ("materials.rubber", {"density": 1270, "stiffness": 1e5},
     "study.materials.rubber.shear_modulus: the Hertz law needs shear_modulus and poisson"),
    ("materials.rubber", 3, "study.materials.rubber: = 3 must be a preset name or a table"),
    ("prepare.volume_fraction", 0.6, "study.prepare.volume_fraction: = 0.6 must be < 0.5"),
    ("prepare.phases", [], "study.prepare.phases: needs at least one phase"),
    ("prepare.phases", [{"name": "compress", "steps": 10, "volume_fraction": 1.2}],
     "study.prepare.phases[0].volume_fraction: = 1.2 must be < 1"),
    ("prepare.phases", [{"name": "compress", "volume_fraction": 0.2}],
     "study.prepare.phases[0].steps: is required"),
    ("prepare.phases", [{"name": "c", "steps": 10, "volume_fraction": 0.8},
                        {"name": "d", "steps": 10, "volume_fraction": 0.8}],
     "study.prepare.phases[1].volume_fraction: = 0.8 must be below the preceding ν = 0.8"),
    ("prepare.phases", [{"name": "c", "steps": 10, "volumefraction": 0.8}],
     "study.prepare.phases[0].volumefraction: is not a valid key; valid keys: name, steps, "
     "volume_fraction"),
    ("probe.method", "static", "study.probe.method: = 'static' is not one of 'dynamic', "
                               "'linear_response'"),
    ("probe.amplitude", -1e-6, "study.probe.amplitude: = -1e-06 must be > 0"),
    ("probe.modes", ["isotropic", "torsion"], "study.probe.modes[1]: = 'torsion' is not one of"),
    ("probe.modes", [], "study.probe.modes: needs at least one of"),
    ("probe.relaxation", {"criterion": "kinetic", "threshold": 0},
     "study.probe.relaxation.threshold: = 0 must be > 0"),
    ("probe.relaxation", {"criterion": "speed"},
     "study.probe.relaxation.criterion: = 'speed' is not one of"),
    ("probe.relaxation", {"fallback": "later"},
     "study.probe.relaxation.fallback: = 'later' is not one of 'fire', 'none'"),
    ("quick.step_factor", 2, "study.quick.step_factor: = 2 must be <= 1"),
    ("quick.relaxation_factor", 0, "study.quick.relaxation_factor: = 0 must be > 0"),
    ("name", "", "study.name: must not be empty"),
    ("name", _DELETE, "study.name: is required"),
    ("sweep", _DELETE, "study.sweep: is required"),
    ("title", "x", "study.title: is not a valid key; valid keys: name, materials, sweep, "
                   "contact, packing, composition, prepare, probe, quick, description"),
]


@pytest.mark.parametrize(("path", "value", "message"), BAD, ids=[b[0] + str(i)
                                                                   for i, b in enumerate(BAD)])
def test_bad_entry_is_refused_naming_its_key(path, value, message):
    with pytest.raises(ConfigError) as info:
        Study.from_dict(_set(_toml_dict(), path, value))
    assert str(info.value).startswith(message), str(info.value)
    assert isinstance(info.value, ValueError)


def test_rubber_axes_need_a_rubber():
    with pytest.raises(ConfigError, match=r"^study\.sweep\.rubber_fraction: needs "
                                          r"composition\.rubber"):
        Study.from_dict({"name": "g", "materials": {"glass": "glass"},
                         "contact": {"law": "hertz"},
                         "sweep": {"rubber_fraction": [0.1], "volume_fraction": [0.6]}})
    with pytest.raises(ConfigError, match=r"^study\.composition\.fractions: is needed with "
                                          "several materials"):
        Study.from_dict({"name": "g", "materials": {"glass": "glass", "r": "rubber_1"},
                         "contact": {"law": "hertz"}, "sweep": {"volume_fraction": [0.6]}})
    with pytest.raises(ConfigError, match=r"^study\.composition\.fractions: sum to 0\.9, not 1"):
        Study.from_dict({"name": "g", "materials": {"glass": "glass", "r": "rubber_1"},
                         "contact": {"law": "hertz"},
                         "composition": {"fractions": {"glass": 0.5, "r": 0.4}},
                         "sweep": {"volume_fraction": [0.6]}})


def test_python_errors_name_the_class_and_field():
    with pytest.raises(ConfigError, match=r"^Axes\.friction\[0\]: = -1 must be >= 0"):
        Axes(friction=[-1], volume_fraction=[0.6])
    with pytest.raises(ConfigError, match=r"^Study\.sweep\.seeds\[0\]: = -1 must be >= 0"):
        Study(name="f", materials={"g": "linear_glass"},
              sweep={"seeds": [-1], "volume_fraction": [0.6]})
    with pytest.raises(ConfigError, match=r"^Study\.materials\.g\.stiffness: the linear law"):
        Study(name="f", materials={"g": "glass"}, sweep={"volume_fraction": [0.6]})


def test_malformed_toml_names_the_file_and_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\n[materials\nglass = "glass"\n')
    with pytest.raises(ValueError, match=rf"^{path}: is not valid TOML: .*line 2"):
        Study.load(path)
    with pytest.raises(ValueError, match=r"^missing\.toml: cannot be read"):
        Study.load("missing.toml")
    path.write_text(MIXTURE_TOML.replace("friction = [0.0, 0.3]", "friction = [0.0, -0.3]"))
    with pytest.raises(ValueError, match=r"^study\.sweep\.friction\[1\]: = -0.3 must be >= 0"):
        Study.load(path)


def test_quick_shrinks_sizes_steps_and_axes(mixture):
    q = quick(mixture)
    assert q.packing.particles == 300
    assert [p.steps for p in q.prepare.phases] == [1000] * 5  # 20000 × 0.05
    assert q.probe.relaxation.max_steps == 5000
    assert q.sweep.friction == (0.0, 0.3)
    assert q.sweep.rubber_fraction == (0.0, 0.5)  # first and last of five
    assert q.sweep.rubber_stiffness == ("rubber", "rubber_3")
    assert q.sweep.volume_fraction == (0.75, 0.65, 0.6)  # three of four, ends kept
    assert q.sweep.seeds == (1,)
    assert (q.materials, q.contact, q.composition) == \
        (mixture.materials, mixture.contact, mixture.composition)
    assert q.probe.amplitude == mixture.probe.amplitude
    assert len(samples(q)) == 2 * 2 * 2 * 1 < len(samples(mixture))


def test_quick_caps_relaxations_by_their_own_factor_when_given(mixture):
    """The cap on each relaxation shrinks by ``step_factor`` unless ``relaxation_factor`` is
    given; the preparation's phases shrink by ``step_factor`` either way."""
    assert mixture.quick.relaxation_factor == mixture.quick.step_factor == 0.05
    kept = dataclasses.replace(mixture, quick=dataclasses.replace(mixture.quick,
                                                                  relaxation_factor=1.0))
    q = quick(kept)
    assert q.probe.relaxation.max_steps == mixture.probe.relaxation.max_steps == 100_000
    assert [p.steps for p in q.prepare.phases] == [1000] * 5
    assert Study.from_dict(kept.to_dict()) == kept


def test_samples_are_the_product_of_the_axes(mixture):
    ss = samples(mixture)
    assert len(ss) == 2 * 5 * 2 * 3
    # the key is the physics: without rubber (fraction 0) its stiffness is no parameter
    assert len({s.key for s in ss}) == len(ss) - 2 * 1 * 1 * 3
    first = ss[0]
    assert (first.friction, first.rubber_fraction, first.rubber_stiffness, first.seed) == \
        (0.0, 0.0, "rubber", 1)
    assert first.states == (0.75, 0.7, 0.65, 0.6)
    # no rubber at all: the rubber material is left out
    assert [m.name for m in first.materials] == ["glass"] and first.fractions == (1.0,)
    mix = next(s for s in ss if s.friction == 0.3 and s.rubber_fraction == 0.2
               and s.rubber_stiffness == "rubber_3")
    glass, rubber = mix.materials
    assert mix.fractions == pytest.approx((0.8, 0.2))
    assert rubber == RUBBER_3.replace(name="rubber", friction=0.3, friction_dynamic=0.3)
    assert mix.rubber_shear_modulus == RUBBER_3.shear_modulus == 1.5e8  # Table 6.2
    assert first.rubber_shear_modulus == RUBBER_1.shear_modulus  # recorded even at fraction 0
    assert glass.friction == glass.friction_dynamic == 0.3  # μ also during preparation


def test_sample_key_depends_on_physics_not_on_labels(mixture):
    key = samples(mixture)[5].key
    assert samples(dataclasses.replace(mixture, name="renamed", description="x"))[5].key == key
    changed = dataclasses.replace(mixture, probe=dataclasses.replace(mixture.probe,
                                                                     amplitude=1e-5))
    assert samples(changed)[5].key != key
    assert samples(Study.from_toml(MIXTURE_TOML))[5].key == key  # stable across parses


@pytest.mark.skipif(linear_response_available(),
                    reason="graindem.protocols.linear_response is installed")
def test_linear_response_is_refused_without_its_module():
    with pytest.raises(ConfigError, match=r"^study\.probe\.method: = 'linear_response' needs "
                                          r"graindem\.protocols\.linear_response"):
        Study.from_dict(_set(_toml_dict(), "probe.method", "linear_response"))


@pytest.mark.skipif(not linear_response_available(),
                    reason="graindem.protocols.linear_response is not installed")
def test_linear_response_is_accepted_with_its_module():
    study = Study.from_dict(_set(_toml_dict(), "probe.method", "linear_response"))
    assert study.probe.method == "linear_response"
