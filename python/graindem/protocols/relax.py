"""Relaxation to a static packing (thesis §5.3.2: "a sufficient relaxation is applied that allows
particles to achieve a static configuration in mechanical equilibrium").

The box is held fixed (L = 0) and the packing dissipates its kinetic energy through the contact
dashpots and the background damping, until one of two criteria holds, checked every
``check_every`` steps:

- ``'kinetic'``: the kinetic energy per particle over the elastic energy per contact,
  (E_kin/N) / (E_el/M), falls below ``threshold`` (default 1e-8) at two checks in a row, the
  first after at least one chunk of steps (a state just strained affinely is at rest but not in
  equilibrium; two checks guard against the turning point of one slow oscillation). E_kin leaves
  out the spin of particles that touch nothing, which no damping removes
  (:attr:`~graindem.measure.Measurement.dissipating_kinetic_energy`);
- ``'force'``: the largest unbalanced force over the mean normal contact force,
  max_i |F_i| / ⟨|f_n|⟩, falls below ``threshold`` (default 1e-4).

Both are dimensionless and independent of the stiffness scale. The first measures how much energy
is still in motion; the second how far from equilibrium the worst particle is. A packing without
contacts has no elastic energy, so the kinetic ratio is infinite until it is at rest. The result
says which criterion was used, its final value and whether it was met within ``max_steps``.

``reference_energy`` and ``reference_force`` replace E_el and ⟨|f_n|⟩ in the two ratios: the
strain probe (:mod:`graindem.protocols.probe`) measures the residual motion against the energy
and the force changes of its small increment rather than against the whole pre-stressed packing.

``stall_steps`` > 0 stops a relaxation that no longer progresses: one whose criterion, over the
last ``stall_steps`` steps, never fell below half (:data:`STALL_FACTOR`) of its least value
before them. :func:`stall_window` derives the window from the damping: the time in which the drag
would take an underdamped vibration's kinetic energy down by e⁻⁵⁰. Two kinds of state stall, and
neither is helped by waiting (measured in ``docs/decisions.md``): next to jamming, motion along
nearly floppy directions of the network, which the drag turns into a creep (the kinetic ratio
fell 5.8e-4 → 4.8e-4 in 2e5 steps on an N = 9261 state); below jamming, a gas whose energies
have frozen at round-off (the ratio constant to every digit for 10⁵ steps on N = 512 states).
The report says whether it stalled.

``damping`` sets the background damping γ_b for the relaxation only, and ``rotational_damping`` a
torque −γ_rot ω on every particle (the simulation's own values are put back afterwards;
:func:`spin_damping` gives the spins the translations' rate). The thesis's γ_b = 0.1 kg/s (Table
5.1) damps the slowest modes of a packing — the ones that carry its non-affine relaxation — at
γ_b/(2m̄) ≈ 5e3 s⁻¹ for ⟨r⟩ = 1 mm glass, thousands of steps per e-fold. :func:`relaxation_damping`
derives a faster value from the packing itself: a damping rate γ_b/(2m̄) of 1 % of the mean contact
frequency ω_c = sqrt(⟨k_n⟩ / ⟨m_ij⟩), still far below critical damping of a contact (2 m̄ ω_c) and
low enough that the slowest modes of a 1000-particle packing stay underdamped. Measured on such a
packing (N = 1000, W = 3, Table 5.1, ν = 0.70, P* = 0.018): the kinetic ratio falls 100× per 4000
steps at that damping (γ_b ≈ 0.9 kg/s) against 10× per 7000 steps at 0.1 kg/s, and twice or four
times more damping overdamps the slow modes and relaxes more slowly again. For frictionless contacts
in the elastic regime the static state reached does not depend on the damping; with friction it may,
a little, since the tangential springs remember the path.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from graindem.measure import Balance, Measurement, balance, contact_stiffness, measure
from graindem.simulation import Simulation

CRITERIA = {"kinetic": 1e-8, "force": 1e-4}
"""The criteria and their default thresholds."""
STALL_FACTOR = 0.5
"""A relaxation progresses while its criterion falls below this fraction of its earlier least
value within each window of ``stall_steps`` steps (module doc). Traced on every relaxation of
23 probes (N = 512, μ = 0–0.5, ν = 0.80 down to below jamming, ``docs/decisions.md``): at 0.5
none that converged within its cap would have been stopped; at 0.1 one was, after a plateau of
6e4 steps that ended by itself."""
STALL_EFOLDS = 50.0
"""The window of :func:`stall_window` in e-folds of an underdamped vibration's kinetic energy."""


@dataclass(frozen=True)
class RelaxReport:
    """The outcome of :func:`relax`.

    Attributes:
        criterion: 'kinetic' or 'force'.
        threshold: the bound the criterion's value had to fall below.
        value: the criterion's value at the end.
        converged: whether ``value < threshold`` was reached.
        steps: steps taken.
        stalled: whether it stopped unconverged before ``max_steps`` for want of progress.
        measurement: the state at the end.
    """

    criterion: str
    threshold: float
    value: float
    converged: bool
    steps: int
    measurement: Measurement
    stalled: bool = False


DAMPING_RATE_FRACTION = 0.01
"""γ_b/(2m̄) as a fraction of the mean contact frequency ω_c, see :func:`relaxation_damping`."""


def criterion_value(m: Measurement | Balance, n: int, criterion: str, *,
                    reference_energy: float | None = None,
                    reference_force: float | None = None) -> float:
    """The value of ``criterion`` for measurement ``m`` of ``n`` particles: (E_kin/N)/(E/M) with
    E = ``reference_energy`` or E_el, or max|F_i|/f with f = ``reference_force`` or ⟨|f_n|⟩."""
    if criterion == "kinetic":
        energy = m.elastic_energy if reference_energy is None else reference_energy
        if m.contact_count == 0 or energy <= 0:
            return 0.0 if m.dissipating_kinetic_energy == 0 else float("inf")
        return (m.dissipating_kinetic_energy / n) / (energy / m.contact_count)
    if criterion == "force":
        if reference_force is None:
            return m.unbalanced_force_ratio
        if reference_force <= 0:
            return 0.0 if m.max_unbalanced_force == 0 else float("inf")
        return m.max_unbalanced_force / reference_force
    raise ValueError(f"criterion: = {criterion!r} is not one of {sorted(CRITERIA)}")


def relaxation_damping(sim: Simulation, fraction: float = DAMPING_RATE_FRACTION) -> float:
    """γ_b [kg/s] whose damping rate γ_b/(2m̄) is ``fraction`` of the mean contact frequency
    ω_c = sqrt(⟨k_n⟩/⟨m_ij⟩) of the current contacts; the simulation's own γ_b when there are
    none."""
    k = contact_stiffness(sim)
    if len(k) == 0:
        return sim.background_damping
    c = sim.contacts()
    m = sim.mass
    mi, mj = m[c["i"]], m[c["j"]]
    omega = float(np.sqrt(k.mean() / np.mean(mi * mj / (mi + mj))))
    return 2.0 * float(m.mean()) * fraction * omega


def stall_window(sim: Simulation, damping: float, efolds: float = STALL_EFOLDS) -> int:
    """The steps in which a background damping γ_b = ``damping`` [kg/s] takes the kinetic
    energy of an underdamped vibration of a sphere of mean mass m̄ down by e^-``efolds``: its
    amplitude decays at γ_b/(2m̄), the energy at γ_b/m̄, so the window is efolds m̄/(γ_b Δt)
    (rounded up). 0 (no window) without damping or particles."""
    if sim.n == 0 or not damping > 0:
        return 0
    return math.ceil(efolds * float(np.mean(sim.mass)) / (float(damping) * sim.dt))


class _Progress:
    """Whether a criterion still progresses: its least value over the last ``window`` steps
    against :data:`STALL_FACTOR` times its least value before them (``window`` = 0: never
    stalls). The window's values are kept in a deque of increasing values, so each check
    costs O(1) on average."""

    def __init__(self, window: int) -> None:
        self.window = window
        self.first: int | None = None
        self.before = math.inf
        self.recent: deque[tuple[int, float]] = deque()  # values increase front to back
        self.passed: deque[tuple[int, float]] = deque()  # every value still in the window

    def stalled(self, steps: int, value: float) -> bool:
        """Adds the value at ``steps`` and says whether the criterion stalled."""
        if self.window <= 0:
            return False
        if self.first is None:
            self.first = steps
        while self.recent and self.recent[-1][1] >= value:
            self.recent.pop()
        self.recent.append((steps, value))
        self.passed.append((steps, value))
        start = steps - self.window
        while self.passed[0][0] <= start:
            self.before = min(self.before, self.passed.popleft()[1])
        while self.recent[0][0] <= start:
            self.recent.popleft()
        return steps - self.first >= self.window and self.recent[0][1] > STALL_FACTOR * self.before


def spin_damping(sim: Simulation, damping: float) -> float:
    """γ_rot = γ_b Ī/m̄ [kg·m²/s]: the rotational damping whose rate γ_rot/(2Ī) on a sphere
    of mean inertia Ī is the rate γ_b/(2m̄) of the background damping ``damping`` on one of
    mean mass m̄.

    The background damping of the dynamics (§3.2.5) acts on translation alone. With friction
    that leaves the spins of touching spheres to the tangential dashpots, which gear-like
    rolling barely engages, and they hold most of the residual kinetic energy: in the friction
    sweep's N = 512, μ = 1, ν = 0.68 state 100 times the translational part, decaying 3× per
    2·10⁴ steps, so that relaxing to the probe's criterion took 6.8·10⁵ steps and one of five
    relaxations stopped unrelaxed at its cap of 2·10⁵. Damping the spins at the rate of the
    translations relaxes the same state in 7·10⁴ steps (``docs/decisions.md``). Zero without
    friction (:attr:`Simulation.frictional`): nothing then exerts a torque."""
    if sim.n == 0 or not sim.frictional:
        return 0.0
    inertia = sim.inertia
    return float(damping) * float(np.mean(inertia)) / float(np.mean(sim.mass))


def relax(
    sim: Simulation,
    *,
    criterion: str = "kinetic",
    threshold: float | None = None,
    max_steps: int = 200_000,
    check_every: int = 500,
    min_steps: int = 0,
    damping: float | None = None,
    rotational_damping: float | None = None,
    reference_energy: float | None = None,
    reference_force: float | None = None,
    stall_steps: int = 0,
) -> RelaxReport:
    """Runs ``sim`` at a fixed box until ``criterion`` falls below ``threshold`` (checked every
    ``check_every`` steps, after at least ``min_steps``), ``max_steps`` have passed, or, with
    ``stall_steps`` > 0, the criterion made no progress in that many steps (module doc); with
    ``damping`` γ_b [kg/s] and ``rotational_damping`` γ_rot [kg·m²/s] (e.g.
    :func:`spin_damping`) during the relaxation."""
    if criterion not in CRITERIA:
        raise ValueError(f"criterion: = {criterion!r} is not one of {sorted(CRITERIA)}")
    threshold = CRITERIA[criterion] if threshold is None else threshold
    if not (isinstance(threshold, int | float) and np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold: = {threshold!r} must be a finite number > 0")
    for name, v in (("max_steps", max_steps), ("check_every", check_every),
                    ("min_steps", min_steps), ("stall_steps", stall_steps)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
            raise ValueError(f"{name}: = {v!r} must be an integer >= 0")
    if check_every == 0:
        raise ValueError("check_every: must be > 0")
    if sim.box is None:
        raise ValueError("sim: relaxation needs a periodic box")
    own_damping = sim.background_damping, sim.rotational_damping
    if damping is not None:
        sim.background_damping = damping
    if rotational_damping is not None:
        sim.rotational_damping = rotational_damping
    sim.velocity_gradient = np.zeros((3, 3))
    # Just after an affine step the velocities are zero but the forces are not: the kinetic
    # criterion counts only after a first chunk, and must hold at two checks in a row.
    needed = 2 if criterion == "kinetic" else 1
    first = check_every if criterion == "kinetic" else 0
    steps = 0
    passes = 0
    progress = _Progress(stall_steps)
    try:
        while True:
            value = criterion_value(balance(sim), sim.n, criterion,
                                    reference_energy=reference_energy,
                                    reference_force=reference_force)
            passes = passes + 1 if value < threshold and steps >= first else 0
            stalled = steps >= first and progress.stalled(steps, value)
            converged = passes >= needed and steps >= min_steps
            if converged or stalled or steps >= max_steps:
                return RelaxReport(criterion, float(threshold), float(value),
                                   bool(value < threshold), steps, measure(sim),
                                   stalled and not converged)
            n = min(check_every, max_steps - steps)
            sim.run(n)
            steps += n
    finally:
        sim.background_damping, sim.rotational_damping = own_damping
