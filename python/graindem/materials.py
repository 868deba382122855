"""Materials and the mixing of their contact parameters into per-pair tables.

A :class:`Material` is a frozen SI record: density and elastic constants of the solid, and the
contact parameters the thesis tabulates for it (Tables 5.1, 5.2, 6.2). A pair of materials gets
its parameters from :func:`pair_parameters`:

- effective Young's modulus E* of the Hertz law, eq. 3.7 of the thesis:
  E* = 2G/(3(1−ν)) for one species, E* = [3/2 ((1−ν_i)/(2G_i) + (1−ν_j)/(2G_j))]⁻¹ otherwise;
- springs in series for the stiffnesses of unlike materials, k_ij = 2 k_i k_j/(k_i + k_j) (linear
  k and tangential k_t), and the same harmonic mean for the viscosities γ, η_H and γ_t (the
  thesis does not state a rule for unlike pairs; this one gives back the single-material value
  for like pairs and is dominated by the softer partner, as a series connection is);
- friction μ_ij = min(μ_i, μ_j).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


def _finite(value: int | float) -> bool:
    """True for a finite float, or an integer that converts to one."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _check(name: str, value: float | None, *, positive: bool = False, optional: bool = False):
    if value is None:
        if optional:
            return
        raise ValueError(f"{name}: is required")
    if not isinstance(value, int | float) or isinstance(value, bool) or not _finite(value):
        raise ValueError(f"{name}: = {value!r} must be a finite number")
    if positive and value <= 0:
        raise ValueError(f"{name}: = {value!r} must be > 0")
    if not positive and value < 0:
        raise ValueError(f"{name}: = {value!r} must be >= 0")


@dataclass(frozen=True)
class Material:
    """A solid and its contact parameters, in SI units.

    Attributes:
        name: label used in tables.
        density: ρ [kg/m³].
        shear_modulus: G [Pa] (Hertz law).
        poisson: ν, in (−1, 0.5] (Hertz law).
        stiffness: linear normal stiffness k [N/m] (linear law).
        damping: linear normal viscosity γ [kg/s].
        hertz_viscosity: Kuwabara–Kono η_H [kg/(m·s)] (Hertz law, γ_H = η_H sqrt(d_eff));
            a thesis table value in kg/(√m·s) converts with
            :func:`graindem.units.hertz_viscosity_from_thesis`.
        tangential_stiffness: k_t [N/m]; with the Mindlin tangential law the factor kt [Pa] of
            k_t = kt·sqrt(R_eff δ).
        tangential_damping: γ_t [kg/s].
        friction: Coulomb μ_s ≥ 0.
        friction_dynamic: μ_d ≤ μ_s (defaults to μ_s).
    """

    name: str
    density: float
    shear_modulus: float | None = None
    poisson: float | None = None
    stiffness: float | None = None
    damping: float = 0.0
    hertz_viscosity: float = 0.0
    tangential_stiffness: float = 0.0
    tangential_damping: float = 0.0
    friction: float = 0.0
    friction_dynamic: float | None = field(default=None)

    def __post_init__(self) -> None:
        p = f"Material({self.name!r})"
        _check(f"{p}.density", self.density, positive=True)
        _check(f"{p}.shear_modulus", self.shear_modulus, positive=True, optional=True)
        if self.poisson is not None:
            if not isinstance(self.poisson, int | float) or not (-1.0 < self.poisson <= 0.5):
                raise ValueError(f"{p}.poisson: = {self.poisson!r} must lie in (-1, 0.5]")
        _check(f"{p}.stiffness", self.stiffness, positive=True, optional=True)
        for name in ("damping", "hertz_viscosity", "tangential_stiffness", "tangential_damping",
                     "friction"):
            _check(f"{p}.{name}", getattr(self, name))
        _check(f"{p}.friction_dynamic", self.friction_dynamic, optional=True)
        if self.friction_dynamic is not None and self.friction_dynamic > self.friction:
            raise ValueError(
                f"{p}.friction_dynamic: = {self.friction_dynamic} must not exceed "
                f"friction = {self.friction}"
            )

    @property
    def youngs_modulus(self) -> float:
        """E = 2G(1 + ν) [Pa]."""
        self._require_elastic()
        return 2.0 * self.shear_modulus * (1.0 + self.poisson)

    @property
    def effective_modulus(self) -> float:
        """E* of a like pair, eq. 3.7: 2G/(3(1 − ν)) [Pa]."""
        return effective_modulus(self, self)

    def replace(self, **changes) -> Material:
        """A copy with some fields changed."""
        from dataclasses import replace

        return replace(self, **changes)

    def _require_elastic(self) -> None:
        if self.shear_modulus is None or self.poisson is None:
            raise ValueError(
                f"Material({self.name!r}).shear_modulus: the Hertz law needs shear_modulus and "
                "poisson"
            )


def effective_modulus(a: Material, b: Material) -> float:
    """E* of eq. 3.7 [Pa]: [3/2 ((1−ν_a)/(2G_a) + (1−ν_b)/(2G_b))]⁻¹."""
    a._require_elastic()
    b._require_elastic()
    # (1 − ν)/G/2 rather than (1 − ν)/(2G): 2G overflows for G near the float maximum
    compliance = (1 - a.poisson) / a.shear_modulus / 2 + (1 - b.poisson) / b.shear_modulus / 2
    return 1.0 / (1.5 * compliance)


def _series(x: float, y: float) -> float:
    return 0.0 if x + y == 0 else 2.0 * x * y / (x + y)


def pair_parameters(a: Material, b: Material, law: str) -> dict[str, float]:
    """SI contact parameters of the pair (a, b) for ``law`` ('linear' or 'hertz')."""
    if law == "linear":
        for m in (a, b):
            if m.stiffness is None:
                raise ValueError(f"Material({m.name!r}).stiffness: the linear law needs it")
        stiffness = _series(a.stiffness, b.stiffness)
        damping = _series(a.damping, b.damping)
    elif law == "hertz":
        stiffness = effective_modulus(a, b)
        damping = _series(a.hertz_viscosity, b.hertz_viscosity)
    else:
        raise ValueError(f"law: = {law!r} is not 'linear' or 'hertz'")
    mu = min(a.friction, b.friction)
    mu_d = min(
        a.friction if a.friction_dynamic is None else a.friction_dynamic,
        b.friction if b.friction_dynamic is None else b.friction_dynamic,
    )
    return {
        "stiffness": stiffness,
        "damping": damping,
        "tangential_stiffness": _series(a.tangential_stiffness, b.tangential_stiffness),
        "tangential_damping": _series(a.tangential_damping, b.tangential_damping),
        "friction_static": mu,
        "friction_dynamic": min(mu_d, mu),
    }


# ---- presets from the thesis's tables -------------------------------------------------------

LINEAR_GLASS = Material(
    name="glass (Table 5.1)",
    density=2000.0,
    stiffness=1e8,
    damping=1.0,
    tangential_stiffness=2e7,
    tangential_damping=0.2,
)
"""Table 5.1: linear-law particles, k = 1e8 N/m, k_t = 2e7 N/m, γ = 1 kg/s, γ_t = 0.2 kg/s."""

GLASS = Material(
    name="glass",
    density=2540.0,
    shear_modulus=29e9,
    poisson=0.2,
    hertz_viscosity=7000.0,
    tangential_stiffness=1e7,
    tangential_damping=1.4,
)
"""Table 5.2: glass, G = 29 GPa, ν = 0.2 (E* = 2.4167e10 Pa), k_t = 1e7 N/m, and η_H = 7000
kg/(m·s), which the table prints as 221.35 kg/(√m·s) (see `units.THESIS_HERTZ_VISCOSITY`)."""


def _rubber(k: int, g: float, eta: float, kt: float, gt: float) -> Material:
    return Material(
        name=f"rubber {k}",
        density=1270.0,
        shear_modulus=g,
        poisson=0.5,
        hertz_viscosity=eta,
        tangential_stiffness=kt,
        tangential_damping=gt,
    )


RUBBER_1 = _rubber(1, 5e7, 900.0, 25e3, 0.18)
"""Table 6.2, rubber 1: G = 5e7 Pa, ν = 0.5 (E* = 6.6667e7 Pa), η_H = 900 kg/(m·s) (printed
28.46 kg/(√m·s))."""
RUBBER_2 = _rubber(2, 10e7, 1400.0, 50e3, 0.28)
"""Table 6.2, rubber 2: G = 1e8 Pa (E* = 1.3333e8 Pa), η_H = 1400 kg/(m·s) (printed 44.27)."""
RUBBER_3 = _rubber(3, 15e7, 1700.0, 75e3, 0.34)
"""Table 6.2, rubber 3: G = 1.5e8 Pa (E* = 2e8 Pa), η_H = 1700 kg/(m·s) (printed 53.76)."""

BACKGROUND_DAMPING = 0.1
"""γ_b = 0.1 kg/s of Tables 5.1, 5.2 and 6.2."""
THESIS_TIME_STEP = 1e-8
"""Δt = 1e-8 s of Tables 5.1, 5.2 and 6.2."""
