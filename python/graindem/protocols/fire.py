"""Relaxation to mechanical equilibrium at fixed box: FIRE, and background damping beside it.

A strain probe (thesis §5.3.2) needs the packing static before and after each increment. The
thesis gets there with background damping (§3.2.5): ordinary dynamics with a drag −γ_b v, run
until the motion has died out. FIRE (Bitzek et al., PRL 97, 170201, 2006; the "2.0" form of
Guénolé et al., Comput. Mater. Sci. 175, 109584, 2020) reaches the same static state as a
minimiser: undamped dynamics whose velocity is steered towards the force, with a time step that
grows while the power F·v stays positive and a dead stop when it turns negative. The engine's
``graindem::fire`` module documents the iteration.

Both stop on the same criterion, the largest unbalanced force on a particle (torques as |T|/r)
relative to the mean contact force,

    c = max_i max(|F_i|, |T_i|/r_i) / ⟨|f_c|⟩ < ftol,

computed from the elastic forces (dashpots silent), a number free of units and of the pressure.

:func:`settle` is the relaxation the studies use: FIRE with its largest step Δt_max set from
the contact network, half the estimate 2/ω_max of the network's stability limit
(:func:`network_step_cap`), with

    ω_max² = max_i Σ_{c∋i} (k_n + 3.5 k_t)(1/m_i + 1/sqrt(m_i m_j))

(Gershgorin's bound of the mass-weighted stiffness; k_n = df_n/dδ, k_t the tangential spring of the
contact, :func:`graindem.measure.tangential_stiffness`, 3.5 = 1 + m r²/I for the rotation of a
solid sphere), and never below FIRE 2.0's 10 Δt; and restarted on a ladder of tolerances 1e-4,
1e-5, … down to ``ftol`` (each restart sets v = 0, Δt = Δt₀, α = α_start, which takes FIRE out of
the slow oscillation it can settle into near jamming). Rubber contacts allow steps 25 times those
of glass at the glass time step; with the fixed cap of 10 Δt FIRE on pure rubber took 10–100 times
more iterations (N = 256), and a frictional glass–rubber packing of 256 spheres reached 1e-9 in
1.3e4 iterations with the restarts and not in 4e4 without. The cap is an estimate, not a bound:
FIRE's own step control (Δt halves when the power F·v turns negative) absorbs an overshoot.

>>> import numpy as np
>>> from graindem import LINEAR_GLASS, SI, Simulation
>>> from graindem.protocols.fire import minimize
>>> x = [[0.5, 3, 3], [2.5, 3, 3], [4.3, 3, 3]]   # a squeezed chain across a periodic box
>>> sim = Simulation(radius=[1.0] * 3, position=x, materials=[LINEAR_GLASS.replace(density=1.0)],
...                  dt=1e-5, box=[5.7, 6, 6], units=SI)
>>> r = minimize(sim, ftol=1e-9)
>>> r.converged, bool(np.allclose(np.diff(np.sort(sim.position[:, 0])), 1.9))
(True, True)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from graindem import units as U
from graindem.measure import contact_stiffness, tangential_stiffness
from graindem.simulation import Simulation

# FIRE 2.0 defaults (Guénolé et al. 2020, Table 1).
_FIRE_DEFAULTS = {
    "dt_max_factor": 10.0,
    "dt_min_factor": 0.02,
    "n_delay": 20,
    "f_inc": 1.1,
    "f_dec": 0.5,
    "alpha_start": 0.25,
    "f_alpha": 0.99,
    "max_move_fraction": 0.05,
}

ROTATION_FACTOR = 3.5
"""1 + m r²/I of a solid sphere (I = 2 m r²/5): the tangential spring acting on the rotation."""

UNJAMMED_CHECK = 5000
"""FIRE iterations of the first part of a rung of :func:`settle` that watches for unjamming."""


@dataclass(frozen=True)
class RelaxResult:
    """How a relaxation ended.

    Attributes:
        method: 'fire' or 'damped'.
        steps: force evaluations (FIRE iterations or time steps).
        converged: whether ``criterion < ftol``.
        criterion: max unbalanced force / mean contact force at the end.
        ftol: the tolerance asked for.
        max_force: the largest unbalanced force [N].
        mean_contact_force: ⟨|f_c|⟩ [N].
        contacts: number of contacts.
        energy_ratio: kinetic over elastic energy at the end (for FIRE, of its last velocities;
            they are set to zero on return).
        wall_time: seconds spent.
    """

    method: str
    steps: int
    converged: bool
    criterion: float
    ftol: float
    max_force: float
    mean_contact_force: float
    contacts: int
    energy_ratio: float
    wall_time: float


def _check_sim(sim) -> None:
    if not isinstance(sim, Simulation):
        raise ValueError(f"sim: = {sim!r} is not a graindem.Simulation")


def _check_ftol(ftol) -> float:
    if isinstance(ftol, bool) or not isinstance(ftol, int | float) or not math.isfinite(ftol) \
            or ftol <= 0:
        raise ValueError(f"ftol: = {ftol!r} must be a finite number > 0")
    return float(ftol)


def _check_steps(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name}: = {value!r} must be an integer >= 0")
    return value


def residual(sim: Simulation) -> dict[str, float]:
    """The criterion of the current state, without changing it: ``criterion``, ``max_force``
    [N], ``mean_contact_force`` [N], ``contacts``."""
    _check_sim(sim)
    r = sim._engine.static_residual()
    to_si = sim.units.to_si
    return {
        "criterion": r["criterion"],
        "max_force": float(to_si(r["max_force"], U.FORCE)),
        "mean_contact_force": float(to_si(r["mean_contact_force"], U.FORCE)),
        "contacts": r["contacts"],
    }


def minimize(sim: Simulation, ftol: float = 1e-6, max_steps: int = 1_000_000,
             **fire_parameters: float) -> RelaxResult:
    """Brings ``sim`` to mechanical equilibrium with FIRE at fixed box.

    Args:
        sim: the simulation; positions (and tangential springs) change, velocities end at zero,
            simulated time does not advance.
        ftol: tolerance of the criterion (module doc).
        max_steps: largest number of iterations.
        **fire_parameters: FIRE 2.0 constants to override: ``dt_max_factor`` (Δt_max/Δt, 10),
            ``dt_min_factor`` (0.02), ``n_delay`` (20), ``f_inc`` (1.1), ``f_dec`` (0.5),
            ``alpha_start`` (0.25), ``f_alpha`` (0.99), ``max_move_fraction`` (largest move per
            iteration over the smallest radius, 0.05). Δt is ``sim.dt``.
    """
    _check_sim(sim)
    ftol = _check_ftol(ftol)
    max_steps = _check_steps("max_steps", max_steps)
    unknown = set(fire_parameters) - set(_FIRE_DEFAULTS)
    if unknown:
        raise ValueError(f"{sorted(unknown)[0]}: is not a FIRE parameter "
                         f"(known: {', '.join(sorted(_FIRE_DEFAULTS))})")
    params = {**_FIRE_DEFAULTS, **fire_parameters}
    n_delay = params["n_delay"]
    if isinstance(n_delay, bool) or not isinstance(n_delay, int) or n_delay < 0:
        raise ValueError(f"n_delay: = {n_delay!r} must be an integer >= 0")
    start = time.perf_counter()
    r = sim._engine.minimize_fire(ftol=ftol, max_steps=max_steps, **params)
    wall = time.perf_counter() - start
    to_si = sim.units.to_si
    return RelaxResult(
        method="fire",
        steps=r["steps"],
        converged=r["converged"],
        criterion=r["criterion"],
        ftol=ftol,
        max_force=float(to_si(r["max_force"], U.FORCE)),
        mean_contact_force=float(to_si(r["mean_contact_force"], U.FORCE)),
        contacts=r["contacts"],
        energy_ratio=r["energy_ratio"],
        wall_time=wall,
    )


def network_step_cap(sim: Simulation) -> float:
    """Δt_max/Δt for FIRE: half of 2/ω_max (module doc) over Δt, at least FIRE 2.0's 10."""
    least = _FIRE_DEFAULTS["dt_max_factor"]
    c = sim.contacts()
    if len(c["i"]) == 0:
        return least
    i, j = c["i"], c["j"]
    k = contact_stiffness(sim) + ROTATION_FACTOR * tangential_stiffness(sim)
    m = sim.mass
    cross = k / np.sqrt(m[i] * m[j])
    row = np.zeros(len(m))
    np.add.at(row, i, k / m[i] + cross)
    np.add.at(row, j, k / m[j] + cross)
    omega = math.sqrt(float(row.max()))
    return max(least, (1.0 / omega) / sim.dt)


def _ladder(ftol: float) -> list[float]:
    """The tolerances of a relaxation's rungs: 1e-4, 1e-5, … above ``ftol``, then ``ftol``."""
    rungs = [10.0 ** -k for k in range(4, 16) if 10.0 ** -k > ftol]
    return [*rungs, ftol]


def settle(sim: Simulation, ftol: float, max_steps: int, *, unjammed_pressure: float = 0.0,
           step_cap: float = math.inf) -> tuple[RelaxResult, float, int]:
    """FIRE at fixed box to ``ftol`` within ``max_steps`` iterations in all, with Δt_max/Δt
    the least of ``step_cap`` and :func:`network_step_cap`, restarted on the ladder of
    tolerances of the module doc. With ``unjammed_pressure`` > 0 [Pa] a rung runs in parts of
    :data:`UNJAMMED_CHECK` iterations, doubling, and the relaxation stops unconverged after a
    part that leaves P below it. Returns the last FIRE result, the cap used and the iterations
    done in all."""
    cap = min(step_cap, network_step_cap(sim))
    part = UNJAMMED_CHECK if unjammed_pressure > 0 else max_steps
    steps = 0
    for rung in _ladder(ftol):
        while True:
            r = minimize(sim, ftol=rung, max_steps=min(part, max_steps - steps),
                         dt_max_factor=cap)
            steps += r.steps
            if steps >= max_steps or (not r.converged and sim.pressure() < unjammed_pressure):
                return r, cap, steps
            if r.converged:
                break
            part *= 2
    return r, cap, steps


def damped_relaxation(sim: Simulation, ftol: float = 1e-6, max_steps: int = 1_000_000, *,
                      background_damping: float | None = None,
                      check_every: int = 50) -> RelaxResult:
    """Brings ``sim`` to mechanical equilibrium the thesis's way: dynamics with background
    damping γ_b (§3.2.5), checking the criterion every ``check_every`` steps.

    Args:
        sim: the simulation; it runs ``steps`` ordinary time steps.
        ftol: tolerance of the criterion (module doc).
        max_steps: largest number of time steps.
        background_damping: γ_b [kg/s] for the run (restored afterwards); default the
            simulation's own.
        check_every: steps between checks (each check costs about one force evaluation, which
            is not counted in ``steps``).
    """
    _check_sim(sim)
    ftol = _check_ftol(ftol)
    max_steps = _check_steps("max_steps", max_steps)
    check_every = _check_steps("check_every", check_every)
    if check_every == 0:
        raise ValueError("check_every: = 0 must be an integer >= 1")
    saved = sim.background_damping
    if background_damping is not None:
        sim.background_damping = background_damping
    start = time.perf_counter()
    steps = 0
    try:
        r = residual(sim)
        while r["criterion"] >= ftol and steps < max_steps:
            n = min(check_every, max_steps - steps)
            sim.run(n)
            steps += n
            r = residual(sim)
    finally:
        sim.background_damping = saved
    wall = time.perf_counter() - start
    e = sim.energies()
    elastic = e["elastic_normal"] + e["elastic_tangential"] + e["bonded"]
    kinetic = e["kinetic_translational"] + e["kinetic_rotational"]
    return RelaxResult(
        method="damped",
        steps=steps,
        converged=r["criterion"] < ftol,
        criterion=r["criterion"],
        ftol=ftol,
        max_force=r["max_force"],
        mean_contact_force=r["mean_contact_force"],
        contacts=r["contacts"],
        energy_ratio=kinetic / elastic if elastic > 0 else 0.0,
        wall_time=wall,
    )
