"""One sample of a study: the parameters of one task of a sweep, and its key.

The sweep axes of a :class:`~graindem.studies.config.Study` (friction μ, rubber fraction, rubber
stiffness, seed) span a Cartesian product; each point is a :class:`Sample`: one prepared packing
(§5.3.1) on which the states listed by the study (volume fractions or pressures along the
decompression branch) are probed (§5.3.2). A sample holds everything its result depends on,
already resolved — the materials with the point's friction and rubber put in, their fractions,
the packing, the phases, the probe — so the function that computes it is a pure function of the
sample, and :attr:`Sample.key`, a hash of those parameters, names its result file.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
from dataclasses import dataclass
from typing import Any

from graindem.materials import Material
from graindem.studies.config import PRESETS, ContactLaw, Packing, Preparation, Probe, Study

KEY_VERSION = 6
"""Bumped whenever the meaning of a sample's parameters or of its results changes, so old
results are not reused (3: frictional rattlers are spheres with fewer than 2 contacts, and the
linear-response probe relaxes by :func:`graindem.protocols.fire.settle`; 4: pairs with μ_s = 0
carry no tangential spring in the linear response; 5: the dynamic probe finishes a relaxation
that missed its criterion by FIRE, and its rows count the FIRE iterations; 6: it hands a
relaxation to FIRE as soon as it stalls, and gives up a stalled unjammed one)."""

PARAMETER_COLUMNS = ("friction", "rubber_fraction", "rubber_stiffness", "seed")
"""The sweep axes, in the order the final table is sorted by."""


@dataclass(frozen=True)
class Sample:
    """The resolved parameters of one sample.

    Attributes:
        study: the study's name (a label: not part of the key).
        contact: contact law and time step.
        materials: the materials present, friction and rubber already applied.
        fractions: share of each material (by ``composition_by``), aligned with ``materials``.
        composition_by: 'volume' or 'count'.
        packing: N, ⟨r⟩, W.
        preparation: the initial gas fraction and the phases.
        probe: probe settings.
        state_variable: 'volume_fraction' or 'pressure'.
        states: the probed states, in the study's order.
        seed: seed of the random gas.
        friction: the swept μ, or ``None`` when the materials keep their own.
        rubber_fraction: the rubber's share, or ``None`` without a rubber.
        rubber_stiffness: the name of the material standing in for the rubber, or ``None``.
        rubber_shear_modulus: G [Pa] of the rubber (after that substitution), or ``None``
            without a rubber or for a rubber without G (linear law).
    """

    study: str
    contact: ContactLaw
    materials: tuple[Material, ...]
    fractions: tuple[float, ...]
    composition_by: str
    packing: Packing
    preparation: Preparation
    probe: Probe
    state_variable: str
    states: tuple[float, ...]
    seed: int
    friction: float | None = None
    rubber_fraction: float | None = None
    rubber_stiffness: str | None = None
    rubber_shear_modulus: float | None = None

    def parameters(self) -> dict[str, Any]:
        """The sweep coordinates of this sample (the columns :data:`PARAMETER_COLUMNS`)."""
        return {name: getattr(self, name) for name in PARAMETER_COLUMNS}

    def canonical(self) -> dict[str, Any]:
        """Everything the result depends on, as plain JSON-ready data. Labels are left out: the
        study's name, and the sweep coordinates, which are already written into the materials
        and their fractions (so a rubber's stiffness at rubber fraction 0 changes nothing)."""
        d = dataclasses.asdict(self)
        for label in ("study", "friction", "rubber_fraction", "rubber_stiffness",
                      "rubber_shear_modulus"):
            d.pop(label)
        d["key_version"] = KEY_VERSION
        return d

    @functools.cached_property
    def key(self) -> str:
        """Hex SHA-256 of :meth:`canonical` (sorted-key JSON; floats by their shortest exact
        repr), first 20 characters."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"),
                          allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def sort_key(self) -> tuple:
        """Order of samples in the final table: by the parameters, ``None`` first."""
        return tuple((v is not None, v if v is not None else 0)
                     for v in self.parameters().values())


def samples(study: Study) -> list[Sample]:
    """The Cartesian product of the study's sweep axes, one :class:`Sample` per point, in
    parameter order (friction, rubber fraction, rubber stiffness, seed)."""
    s = study.sweep
    frictions = s.friction or (None,)
    rubber = study.composition.rubber
    if rubber is not None:
        fractions = s.rubber_fraction or (study.composition.fraction(rubber),)
    else:
        fractions = (None,)
    stiffness = s.rubber_stiffness or (None,)
    out = [_sample(study, mu, phi, stiff, seed)
           for mu, phi, stiff, seed in itertools.product(frictions, fractions, stiffness, s.seeds)]
    return sorted(out, key=Sample.sort_key)


def _sample(study: Study, mu: float | None, phi: float | None, stiff: str | None,
            seed: int) -> Sample:
    c = study.composition
    names = [m.name for m in study.materials]
    share = dict(c.fractions) if c.fractions else {names[0]: 1.0}
    if c.rubber is not None and study.sweep.rubber_fraction:
        rest = sum(f for n, f in share.items() if n != c.rubber)
        share = {n: f * (1.0 - phi) / rest for n, f in share.items() if n != c.rubber}
        share[c.rubber] = phi
    rubber = None
    if c.rubber is not None:
        rubber = study.material(c.rubber)
        if stiff is not None:
            source = study.material(stiff) if stiff in names else PRESETS[stiff]
            rubber = source.replace(name=c.rubber)
    materials, fractions = [], []
    for m in study.materials:
        f = share.get(m.name, 0.0)
        if f <= 0.0:
            continue
        if m.name == c.rubber:
            m = rubber
        if mu is not None:
            m = m.replace(friction=mu, friction_dynamic=mu)
        materials.append(m)
        fractions.append(f)
    return Sample(
        study=study.name,
        contact=study.contact,
        materials=tuple(materials),
        fractions=tuple(fractions),
        composition_by=c.by,
        packing=study.packing,
        preparation=study.prepare,
        probe=study.probe,
        state_variable=study.sweep.state_variable,
        states=study.sweep.states,
        seed=seed,
        friction=mu,
        rubber_fraction=phi,
        rubber_stiffness=stiff,
        rubber_shear_modulus=None if rubber is None else rubber.shear_modulus,
    )
