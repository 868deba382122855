"""Elastic moduli by linear response: the limit a strain probe approaches, in one sparse solve.

A relaxed packing answers a small affine strain δε of its periodic box with the affine motion of
every sphere plus a non-affine relaxation that restores force balance. To first order that
relaxation solves H q = g(δε), where H is the stiffness (Hessian) of the contact network — normal
springs k_n (linear law k, eq. 3.3; Hertz (3/2) k_H δ^{1/2}, eq. 3.12), the geometric terms of the
pre-existing contact forces, and with friction the tangential springs of sticking contacts with
the rotations of the spheres (a pair with μ_s = 0 slides under any increment and carries no
tangential spring; without a pair of μ_s > 0 the response is the frictionless one,
:attr:`graindem.Simulation.frictional`) — and g the forces the affine motion leaves
unbalanced. The stress change σ = (1/V) Σ l ⊗ f (eq. 5.4, compression positive) then gives
the tangent stiffness C of the cell, δσ = C δε, with the strain also compression positive, Voigt
order xx, yy, zz, yz, xz, xy and engineering shear strains. The engine's ``graindem::response``
module gives the formulas.

Reported moduli:

- ``bulk`` B = δP/δε_v under isotropic strain (eq. 5.11 with ε_v = tr δε) = Σ_{I,J≤3} C_IJ / 9;
- ``shear_xy`` G_xy = δ(σxx − σyy)/(2 δ(εxx − εyy)) under pure shear δε_xx = −δε_yy
  (eq. 5.12) = (C_11 + C_22 − C_12 − C_21)/4;
- ``shear``, the isotropic (Voigt) average of C;

and beside each its affine (Voigt, uniform-strain) estimate on the same contacts, which is what
C would be if the spheres followed the box (Kruyt & Rothenburg's estimate in tensor form).

Rattlers (fewer than 4 contacts without friction, fewer than 2 with it,
:func:`graindem.measure.rattler_threshold`, removed recursively) are
left out and listed in ``removed``. The state should be relaxed first
(:func:`graindem.protocols.fire.minimize`); it is not changed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from graindem import units as U
from graindem.simulation import Simulation


@dataclass(frozen=True, eq=False)
class ElasticTensor:
    """The tangent stiffness of a relaxed packing.

    Attributes:
        method: 'linear_response'.
        stiffness: (6, 6) C in Voigt notation [Pa].
        affine_stiffness: (6, 6) the affine estimate [Pa].
        bulk, shear, shear_xy: B, isotropic G and pure-shear G_xy of ``stiffness`` [Pa].
        bulk_affine, shear_affine, shear_xy_affine: the same for ``affine_stiffness`` [Pa].
        stress: (3, 3) σ of the retained contacts [Pa]; ``pressure`` its trace / 3.
        removed: indices of the rattlers left out.
        contacts: contacts of the retained network.
        at_coulomb_limit: of which at |f_t| = μ_s f_n > 0 (kept as sticking springs: the
            elastic branch; pairs with μ_s = 0 are not counted, they carry no spring).
        solver: 'cg' (symmetric H) or 'gmres' (tangential pre-forces make H non-symmetric).
        asymmetry: max |H − Hᵀ| / max |H|.
        iterations, residuals: matrix–vector products and final relative residual per solve.
        normal_residuals: |P Hᵀ r| / (‖H‖_F |r|) per solve, zero when the solution solves the
            least-squares problem: the part of the load that remains then lies outside the range
            of H (a floppy mode the rattler removal left, such as a frictional sphere with two
            contacts turning about the line through them) and carries no stress.
        converged: whether all six solves reached ``rtol`` in either residual.
        wall_time: seconds spent.
    """

    method: str
    stiffness: np.ndarray
    affine_stiffness: np.ndarray
    bulk: float
    shear: float
    shear_xy: float
    bulk_affine: float
    shear_affine: float
    shear_xy_affine: float
    stress: np.ndarray
    removed: np.ndarray
    contacts: int
    at_coulomb_limit: int
    solver: str
    asymmetry: float
    iterations: np.ndarray
    residuals: np.ndarray
    normal_residuals: np.ndarray
    converged: bool
    wall_time: float

    @property
    def pressure(self) -> float:
        """P = tr σ / 3 [Pa]."""
        return float(np.trace(self.stress) / 3.0)


def elastic_tensor(sim: Simulation, *, rtol: float = 1e-10, max_iter: int = 0) -> ElasticTensor:
    """The tangent stiffness of the current (relaxed) state of ``sim`` by linear response.

    Args:
        sim: a periodic simulation with a contact law and no fixed particles or bonds.
        rtol: relative residual |g − H q|/|g| at which each of the six solves stops.
        max_iter: largest number of matrix–vector products per solve (0: 20 per degree of
            freedom, at least 50 000).
    """
    if not isinstance(sim, Simulation):
        raise ValueError(f"sim: = {sim!r} is not a graindem.Simulation")
    if isinstance(rtol, bool) or not isinstance(rtol, int | float) or not math.isfinite(rtol) \
            or not 0 < rtol < 1:
        raise ValueError(f"rtol: = {rtol!r} must be a number in (0, 1)")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 0:
        raise ValueError(f"max_iter: = {max_iter!r} must be an integer >= 0")
    start = time.perf_counter()
    r = sim._engine.elastic_response(rtol=float(rtol), max_iter=max_iter)
    wall = time.perf_counter() - start

    def pa(x):
        return sim.units.to_si(x, U.PRESSURE)

    return ElasticTensor(
        method="linear_response",
        stiffness=pa(r["stiffness"]),
        affine_stiffness=pa(r["affine_stiffness"]),
        bulk=float(pa(r["bulk"])),
        shear=float(pa(r["shear"])),
        shear_xy=float(pa(r["shear_xy"])),
        bulk_affine=float(pa(r["bulk_affine"])),
        shear_affine=float(pa(r["shear_affine"])),
        shear_xy_affine=float(pa(r["shear_xy_affine"])),
        stress=pa(r["stress"]),
        removed=r["removed"],
        contacts=r["contacts"],
        at_coulomb_limit=r["at_coulomb_limit"],
        solver=r["solver"],
        asymmetry=r["asymmetry"],
        iterations=r["iterations"],
        residuals=r["residuals"],
        normal_residuals=r["normal_residuals"],
        converged=r["converged"],
        wall_time=wall,
    )
