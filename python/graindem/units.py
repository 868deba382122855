"""Unit systems: SI values in, engine values out, and back.

The engine has no units of its own. The thesis (chapter 4, Table 4.1) runs it in millimetres,
micrograms and microseconds, so that every number of a glass-bead packing is near one; that
is :data:`THESIS`, the default. A quantity of dimension M^a L^b T^c in SI becomes, in engine units,
``value * SP`` with ``SP = (kg/m_u)^a (m/l_u)^b (s/t_u)^c`` (eq. 4.1): SP_m = 1e9, SP_x = 1e3,
SP_t = 1e6, hence SP_k = 1e-3, SP_γ = 1e3, SP_ρ = 1, SP_v = 1e-3.

The Kuwabara–Kono viscosity is the one quantity whose unit differs from the thesis's table: see
:data:`HERTZ_VISCOSITY` and :func:`hertz_viscosity_from_thesis`.

>>> round(THESIS.to_engine(1e8, STIFFNESS), 6)   # Table 5.1: k = 1e8 kg/s² ↔ 1e5 (to round-off)
100000.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Dimension = tuple[float, float, float]
"""Exponents (mass, length, time) of a quantity."""

MASS: Dimension = (1, 0, 0)
LENGTH: Dimension = (0, 1, 0)
TIME: Dimension = (0, 0, 1)
DENSITY: Dimension = (1, -3, 0)
VELOCITY: Dimension = (0, 1, -1)
ANGULAR_VELOCITY: Dimension = (0, 0, -1)
ACCELERATION: Dimension = (0, 1, -2)
FORCE: Dimension = (1, 1, -2)
TORQUE: Dimension = (1, 2, -2)
ENERGY: Dimension = (1, 2, -2)
STIFFNESS: Dimension = (1, 0, -2)
"""Linear spring stiffness k [kg/s²]."""
DAMPING: Dimension = (1, 0, -1)
"""Linear viscosity γ [kg/s]."""
ROTATIONAL_DAMPING: Dimension = (1, 2, -1)
"""Rotational viscosity γ_rot [kg·m²/s] of a torque −γ_rot ω."""
HERTZ_VISCOSITY: Dimension = (1, -1, -1)
"""Kuwabara–Kono viscosity η_H [kg/(m·s)] of γ_H = η_H sqrt(d_eff) in
f = k_H δ^{3/2} + γ_H δ^{1/2} δ̇ (eq. 3.12): the dimension that makes the force a force in every
unit system."""
THESIS_HERTZ_VISCOSITY: Dimension = (1, -0.5, -1)
"""The unit the thesis's tables print η_H in, kg/(√m·s) (Table 4.1, SP = 10^1.5). It treats
sqrt(d_eff) as a pure number of millimetres, so it is only right in the thesis's own units."""
PRESSURE: Dimension = (1, -1, -2)
"""Stress, pressure and elastic moduli, also E* [Pa]."""
MOMENTUM: Dimension = (1, 1, -1)
MINDLIN: Dimension = (1, -1, -2)
"""The Mindlin tangential factor (k_t = factor · sqrt(R δ)) has the unit of a modulus."""
INERTIA: Dimension = (1, 2, 0)


_DIMENSIONS = {
    "mass": MASS, "length": LENGTH, "time": TIME, "density": DENSITY, "velocity": VELOCITY,
    "angular velocity": ANGULAR_VELOCITY, "acceleration": ACCELERATION, "force": FORCE,
    "torque and energy": TORQUE, "stiffness": STIFFNESS, "damping": DAMPING,
    "rotational damping": ROTATIONAL_DAMPING,
    "Hertz viscosity": HERTZ_VISCOSITY, "thesis Hertz viscosity": THESIS_HERTZ_VISCOSITY,
    "pressure": PRESSURE, "momentum": MOMENTUM,
    "Mindlin factor": MINDLIN, "inertia": INERTIA,
}
"""Every dimension the package converts: a unit system must give each a finite, non-zero
scale, or a conversion would overflow or divide by zero."""


@dataclass(frozen=True)
class UnitSystem:
    """Engine units given by the SI size of their mass, length and time units."""

    mass: float = 1.0
    length: float = 1.0
    time: float = 1.0

    def __post_init__(self) -> None:
        for name in ("mass", "length", "time"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 < v < 1.7976931348623157e308):
                raise ValueError(f"UnitSystem.{name}: = {v!r} must be a finite number > 0")
        for label, dim in _DIMENSIONS.items():
            s = self.scale(dim)
            if not 0 < s < math.inf:
                raise ValueError(
                    f"UnitSystem: mass = {self.mass!r}, length = {self.length!r}, time = "
                    f"{self.time!r} make the scale of {label} {s}, outside the float range")

    def scale(self, dim: Dimension) -> float:
        """The factor SP that turns an SI value of dimension ``dim`` into engine units."""
        a, b, c = dim
        try:
            return (1.0 / self.mass) ** a * (1.0 / self.length) ** b * (1.0 / self.time) ** c
        except OverflowError:  # a power beyond the float range: the scale is 0 or inf
            log = -(a * math.log(self.mass) + b * math.log(self.length) + c * math.log(self.time))
            return math.inf if log > 0 else 0.0

    def to_engine(self, value, dim: Dimension):
        """SI → engine units (scalars or numpy arrays). A value that leaves the float range
        becomes ±inf, as a Python float does, without numpy's warning: the engine's input
        checks then refuse it by the name of its field."""
        with np.errstate(over="ignore"):
            return value * self.scale(dim)

    def to_si(self, value, dim: Dimension):
        """Engine units → SI (overflow as in :meth:`to_engine`)."""
        with np.errstate(over="ignore"):
            return value / self.scale(dim)

    def to_si_in_place(self, array: np.ndarray, dim: Dimension) -> np.ndarray:
        """:meth:`to_si` of a float array that nothing else holds, written over it: the same
        bits without a second array (an export of 10⁴ contacts spends more on fresh pages
        than on the division)."""
        with np.errstate(over="ignore"):
            array /= self.scale(dim)
        return array


def hertz_viscosity_from_thesis(value: float) -> float:
    """η_H in kg/(m·s) from a thesis table value in kg/(√m·s): value / sqrt(1 mm).

    >>> round(hertz_viscosity_from_thesis(221.35))   # Table 5.2, glass: the code value 7000
    7000
    """
    return value / math.sqrt(1e-3)


SI = UnitSystem()
"""The identity: engine values are SI values (or any consistent dimensionless set)."""

THESIS = UnitSystem(mass=1e-9, length=1e-3, time=1e-6)
"""µg, mm, µs: the scaling of the thesis, chapter 4."""
