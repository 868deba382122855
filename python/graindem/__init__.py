"""graindem: discrete element simulations of dense sphere packings, for their elastic moduli.

A Rust engine (contact laws, tangential history, periodic deformable box, velocity Verlet,
parallel force loops) driven from Python in SI units.
"""

from graindem._graindem import __version__, core_round_trip_ns
from graindem.materials import (
    BACKGROUND_DAMPING,
    GLASS,
    LINEAR_GLASS,
    RUBBER_1,
    RUBBER_2,
    RUBBER_3,
    THESIS_TIME_STEP,
    Material,
    effective_modulus,
    pair_parameters,
)
from graindem.simulation import Bond, InstabilityError, Simulation
from graindem.units import SI, THESIS, UnitSystem

__all__ = [
    "BACKGROUND_DAMPING",
    "GLASS",
    "LINEAR_GLASS",
    "RUBBER_1",
    "RUBBER_2",
    "RUBBER_3",
    "SI",
    "THESIS",
    "THESIS_TIME_STEP",
    "Bond",
    "InstabilityError",
    "Material",
    "Simulation",
    "UnitSystem",
    "__version__",
    "core_round_trip_ns",
    "effective_modulus",
    "pair_parameters",
]
