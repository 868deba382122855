"""Elastic moduli from small strain probes, thesis §5.3.2–5.3.3 (eqs. 5.8–5.12).

A static packing is strained by a small increment δε and relaxed again; the change of its stress
gives the moduli. Strain is written compression positive, as in the thesis (ε = −E for a box
strain E that is extension positive); stress too (:mod:`graindem.measure`). Two increments:

- isotropic, δε = a I: δε_v = tr δε = 3a and B = δP / δε_v (eq. 5.11; the thesis writes
  B* = δP*/(3 δε_vol) with ε_vol = tr ε / 3 — the same number);
- pure shear in the xy plane, δε_xx = −δε_yy = a: G = δ(σ_xx − σ_yy) / (2 δ(ε_xx − ε_yy))
  = δ(σ_xx − σ_yy) / (4a) (eq. 5.12).

Each is applied with both signs: "loading" (a > 0: compression, or compression along x) and
"unloading" (a < 0), each from the same relaxed state, giving B_load = δP₊/(3a) and
B_unload = δP₋/(−3a) (likewise G), and their mean, the reversible part, B = (P₊ − P₋)/(6a) — a
central difference whose error is second order in a, while loading or unloading alone err at
first order where the response is not linear. Non-dimensional values use k* = k/(2⟨r⟩) for the
linear law (eq. 5.9): B* = B/k*, G* = G/k*, P* = P/k*.

**How an increment is applied (method 'dynamic').** By default the box and every centre are
mapped at once by I − δε (:meth:`Simulation.deform_box_to`, an instantaneous affine
deformation), and the packing then relaxes at fixed box: the affine step is the exact
deformation of a homogeneous medium, and the relaxation that follows is the non-affine response
of the grains, which is what makes a disordered packing softer than its affine (Voigt) estimate.
The stress right after the affine step is kept too (``*_affine``): for a crystal in which every
sphere is a centre of inversion symmetry, the affine map is already an equilibrium and the two
coincide. ``ramp_steps`` > 0 instead applies the increment as a constant strain rate over that
many steps (quasi-static loading), then relaxes.

**When is it static?** First the packing is relaxed by the usual criterion
(:func:`graindem.protocols.relax.relax`: kinetic energy per particle over elastic energy per
contact, or largest unbalanced force over the mean contact force). That is not enough: an
increment of amplitude 1e-6 changes the pressure by 7e-5 of P at ν = 0.7, and a packing static
to 1e-8 of its elastic energy still moves it by a few per cent of that. So the base state is relaxed
further, and each strained state too, with the same criterion measured against the increment
itself — its work W = ½ V |δσ_aff : δε| in place of the elastic energy, and the mean change of
the contact forces k_c |l_c| |n·δε·n| in place of ⟨|f_n|⟩ — until it falls below
``threshold`` (:data:`INCREMENT_CRITERIA`). Relaxations run with the background damping of
:func:`graindem.protocols.relax.relaxation_damping` unless ``damping`` is given, on the spins too
at the same rate (:func:`graindem.protocols.relax.spin_damping`); the probe puts the
simulation's own values back, and leaves it in the relaxed base state. A packing without
contacts, or whose first relaxation leaves no load-bearing network (every sphere a rattler,
C* = 0: below jamming), has zero moduli; they are returned as such, without the further
relaxations, which such a state meets only at rest (in the N = 9261 friction sweep they cost
an unjammed state ~4.3e5 steps).

**Next to the jamming point** damped dynamics can stall. In the N = 9261 friction sweep's
μ = 0.1, ν = 0.64 state (P* = 2e-3) the kinetic ratio of the relaxation against the increment
fell only from 5.8e-4 to 4.8e-4 in 2e5 steps, far above its bound of 1e-6. That is not the
ring-down of a vibration (a mode underdamped at 1 % of ω_c loses its kinetic energy a thousand
times faster) but motion along a nearly floppy direction of the marginal network, which the
drag turns into a slow creep (overdamped, at a rate ~m ω²/γ_b). So with ``fallback = 'fire'``
(the default) a relaxation still short of its criterion after ``max_steps``, or stalled before
(its criterion did not halve in 50 e-folds of the damping,
:func:`graindem.protocols.relax.stall_window`), is finished by FIRE
(:func:`graindem.protocols.fire.settle`, at most ``max_steps`` iterations) to
max_i max(|F_i|, |T_i|/r_i) below the force threshold of the same relaxation (:data:`CRITERIA`,
:data:`INCREMENT_CRITERIA`, or ``threshold`` for ``criterion = 'force'``) times its reference
force, and the damped relaxation then runs again, up to ``max_steps``, to confirm its own
criterion. On that state FIRE took 1.5e4 iterations and the confirmation 1000 steps (ratio
3e-13). A gas below jamming stalls too, its energies frozen at round-off: with no load-bearing
network left it is given up there (zero moduli) rather than at ``max_steps``. A relaxation
that meets its criterion before it stalls never reaches FIRE, so those states keep their bits;
``fallback = 'none'`` keeps the damped relaxation alone, to ``max_steps``. Without friction
the static state an increment relaxes to does not depend on the path; with friction FIRE's
path (undamped, steered by the force) ends in a neighbouring static state, as another damping
would (``docs/decisions.md``). The first relaxation, from the moving snapshot, is another
matter: any other path, FIRE or another damping, may end in another realization (at
N = 9261 one sample's G* spreads by 3–11 % that way, ``docs/results.md``, section (a′)).

Measured with the defaults (N = 1000, W = 3, Table 5.1, frictionless, ν = 0.70, P* = 0.018,
kinetic criterion): B* = 0.4088 and G* = 0.0707 against affine 0.537 and 0.296; loading and
unloading differ by 2e-5 (B) and 3e-4 (G) at a = 1e-6, 3e-4 and 1.3e-3 at a = 1e-5; at ν = 0.8
(P* = 0.086) the plateau reaches 1e-4 and G departs by 5 % at 1e-3 (Fig. 5.3). One probe of
both modes takes ≈ 1e5 steps, most of them in the first relaxation of a snapshot taken during
the decompression.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np
import polars as pl

from graindem.materials import pair_parameters
from graindem.measure import contact_stiffness, measure
from graindem.protocols.base import Phase, restore, run_phase
from graindem.protocols.fire import residual, settle
from graindem.protocols.relax import (
    CRITERIA,
    RelaxReport,
    relax,
    relaxation_damping,
    spin_damping,
    stall_window,
)
from graindem.simulation import Simulation

MODES = ("isotropic", "pure_shear")
"""The increments: isotropic (B, eq. 5.11) and pure shear in xy (G, eq. 5.12)."""
INCREMENT_CRITERIA = {"kinetic": 1e-6, "force": 1e-3}
"""Default thresholds of the relaxation criteria measured against the increment (its work and
its contact-force change) rather than against the packing."""
FALLBACKS = ("fire", "none")
"""What finishes a damped relaxation that stalled or missed its criterion within ``max_steps``:
FIRE to the same relaxation's force criterion and a second damped check, or nothing (module
doc)."""
SCAN_AMPLITUDES = tuple(float(a) for a in np.logspace(-7, -2, 11))
"""Amplitudes of :func:`amplitude_scan`, 1e-7 … 1e-2 (Fig. 5.3)."""


def strain_increment(mode: str, amplitude: float) -> np.ndarray:
    """δε (compression positive) of ``mode`` with signed ``amplitude`` a: a I (isotropic) or
    diag(a, −a, 0) (pure shear). The box map is I − δε."""
    if mode == "isotropic":
        return amplitude * np.eye(3)
    if mode == "pure_shear":
        return np.diag([amplitude, -amplitude, 0.0])
    raise ValueError(f"modes: {mode!r} is not one of {MODES}")


def stiffness_scale(sim: Simulation) -> float | None:
    """k* = k/(2⟨r⟩) [Pa] of eq. 5.9 for the linear law, with k the like-pair stiffness averaged
    over the particles' materials; None for other laws (no stiffness scale)."""
    if sim.law != "linear":
        return None
    counts = np.bincount(sim.material, minlength=len(sim.materials))
    k = sum(c * pair_parameters(m, m, "linear")["stiffness"]
            for c, m in zip(counts, sim.materials, strict=True)) / sim.n
    return float(k / (2.0 * np.mean(sim.radius)))


@dataclass(frozen=True)
class ProbeResult:
    """Moduli of one packing from one probe (SI; moduli and pressure in Pa).

    ``method`` names how they were obtained ('dynamic': strain increment and relaxation);
    other methods fill the same fields. Fields of a mode that was not probed are NaN; the
    non-dimensional ones are None without a stiffness scale. ``relaxed``: every relaxation met
    its criterion; ``relaxation_steps``: the time steps of all damped relaxations;
    ``fire_iterations``: the FIRE iterations of the relaxations it finished (0 when damped
    dynamics sufficed)."""

    method: str
    amplitude: float
    volume_fraction: float
    pressure: float
    coordination: float
    coordination_nonrattler: float
    rattler_fraction: float
    fabric_trace: float
    contact_count: int
    bulk_modulus: float
    bulk_modulus_loading: float
    bulk_modulus_unloading: float
    bulk_modulus_affine: float
    shear_modulus: float
    shear_modulus_loading: float
    shear_modulus_unloading: float
    shear_modulus_affine: float
    stiffness_scale: float | None
    criterion: str
    threshold: float
    relaxed: bool
    relaxation_steps: int
    fire_iterations: int
    damping: float

    def _star(self, value: float) -> float | None:
        return None if self.stiffness_scale is None else value / self.stiffness_scale

    @property
    def bulk_modulus_star(self) -> float | None:
        """B* = B/k* (eq. 5.11)."""
        return self._star(self.bulk_modulus)

    @property
    def shear_modulus_star(self) -> float | None:
        """G* = G/k* (eq. 5.12)."""
        return self._star(self.shear_modulus)

    @property
    def pressure_star(self) -> float | None:
        """P* = P/k* (eq. 5.9)."""
        return self._star(self.pressure)

    def as_row(self) -> dict:
        """The fields and the non-dimensional moduli as one flat dict."""
        row = asdict(self)
        row.update(bulk_modulus_star=self.bulk_modulus_star,
                   shear_modulus_star=self.shear_modulus_star,
                   pressure_star=self.pressure_star)
        return row


def _check_amplitude(amplitude) -> float:
    if isinstance(amplitude, bool) or not isinstance(amplitude, int | float | np.floating) \
            or not 0 < amplitude < 0.1:
        raise ValueError(f"amplitude: = {amplitude!r} must be a number in (0, 0.1)")
    return float(amplitude)


def _check_modes(modes: Sequence[str]) -> tuple[str, ...]:
    modes = tuple(modes)
    if not modes:
        raise ValueError(f"modes: needs at least one of {MODES}")
    for m in modes:
        if m not in MODES:
            raise ValueError(f"modes: {m!r} is not one of {MODES}")
    return modes


def _apply(sim: Simulation, h0: np.ndarray, d_eps: np.ndarray, ramp_steps: int) -> None:
    """Strains the box from h0 by δε (compression positive): at once, or over ``ramp_steps``."""
    if ramp_steps:
        run_phase(sim, Phase("increment", ramp_steps, strain=-d_eps))
    else:
        sim.deform_box_to(np.einsum("ij,jk->ik", np.eye(3) - d_eps, h0))


def _response(mode: str, stress: np.ndarray) -> float:
    """P for the isotropic mode, σ_xx − σ_yy for pure shear."""
    if mode == "isotropic":
        return float(np.trace(stress) / 3.0)
    return float(stress[0, 0] - stress[1, 1])


def _modulus(mode: str, change: float, amplitude: float) -> float:
    """B = δP/(3a) or G = δ(σ_xx − σ_yy)/(4a) for signed amplitude a."""
    return change / ((3.0 if mode == "isotropic" else 4.0) * amplitude)


def _increment_scales(sim: Simulation, base: dict, h0: np.ndarray, s0: np.ndarray,
                      modes: tuple[str, ...], amplitude: float) -> dict[str, tuple]:
    """Per mode: (affine stress of loading and of unloading, work W, contact-force change)."""
    c = sim.contacts()
    k = contact_stiffness(sim)
    length = np.linalg.norm(c["branch"], axis=1)
    n = c["branch"] / length[:, None] if len(length) else np.zeros((0, 3))
    out = {}
    for mode in modes:
        affine = []
        for sign in (1.0, -1.0):
            d_eps = strain_increment(mode, sign * amplitude)
            sim.deform_box_to(np.einsum("ij,jk->ik", np.eye(3) - d_eps, h0))
            affine.append(sim.stress())
            sim._engine.import_state(base)
        d_eps = strain_increment(mode, amplitude)
        work = 0.5 * sim.volume * abs(float(np.sum((affine[0] - s0) * d_eps)))
        stretch = np.abs(np.einsum("ka,ab,kb->k", n, d_eps, n)) * length
        force = float(np.mean(k * stretch)) if len(k) else 0.0
        out[mode] = (affine, work, force)
    return out


@dataclass
class _Tally:
    """The relaxations of one probe so far: all converged, damped steps, FIRE iterations."""

    relaxed: bool = True
    steps: int = 0
    fire_iterations: int = 0

    def add(self, report: RelaxReport, fire_iterations: int, extra_steps: int = 0) -> None:
        self.relaxed &= report.converged
        self.steps += report.steps + extra_steps
        self.fire_iterations += fire_iterations


def _relax(sim: Simulation, fallback: str, force_threshold: float,
           **settings) -> tuple[RelaxReport, int]:
    """:func:`relax` with ``settings``; if it ends short of its criterion (stalled or at
    ``max_steps``) on a state that is still jammed (C* > 0) and ``fallback`` is 'fire', FIRE
    brings it to max_i max(|F_i|, |T_i|/r_i) < ``force_threshold`` × the reference force
    (``settings['reference_force']``, else ⟨|f_n|⟩) and :func:`relax` checks the result
    (without the stall test: up to ``max_steps``). Returns the last report, its steps those
    of both damped runs, and the FIRE iterations."""
    report = relax(sim, **settings)
    if report.converged or fallback == "none" \
            or report.measurement.coordination_nonrattler == 0:
        return report, 0
    reference = settings.get("reference_force")
    if reference is None:
        reference = sim.contact_sums()["mean_abs_normal_force"]
    # FIRE's criterion is max_i max(|F_i|, |T_i|/r_i) over ⟨|f_c|⟩, the whole contact force.
    ftol = force_threshold * reference / residual(sim)["mean_contact_force"]
    _, _, iterations = settle(sim, ftol, settings["max_steps"])
    # The check runs to max_steps: after FIRE a slow convergence is still a convergence.
    check = relax(sim, **{**settings, "stall_steps": 0})
    return replace(check, steps=report.steps + check.steps), iterations


def _force_threshold(criterion: str, threshold: float, defaults: dict[str, float]) -> float:
    """The force criterion's bound of a relaxation: its own for the 'force' criterion, else
    the default of its family (against the packing or against the increment)."""
    return threshold if criterion == "force" else defaults["force"]


def probe(
    target: Simulation | dict,
    amplitude: float = 1e-6,
    *,
    modes: Sequence[str] = MODES,
    criterion: str = "kinetic",
    threshold: float | None = None,
    base_threshold: float | None = None,
    damping: float | None = None,
    max_steps: int = 200_000,
    check_every: int = 500,
    ramp_steps: int = 0,
    fallback: str = "fire",
) -> ProbeResult:
    """Bulk and shear moduli of ``target`` (a Simulation, left in its relaxed base state, or a
    snapshot dict from :func:`graindem.protocols.prepare`) by strain increments of
    ``amplitude``.

    Args:
        amplitude: a > 0, the strain of the increment (δε_v = 3a, δε_xx = −δε_yy = a).
        modes: 'isotropic' and/or 'pure_shear'.
        criterion: relaxation criterion, 'kinetic' or 'force' (:mod:`graindem.protocols.relax`).
        threshold: its bound measured against the increment (default
            :data:`INCREMENT_CRITERIA`).
        base_threshold: its bound for the first relaxation, measured against the packing
            (default :data:`graindem.protocols.relax.CRITERIA`).
        damping: background damping γ_b [kg/s] during relaxations; default
            :func:`~graindem.protocols.relax.relaxation_damping`. The spins are damped at the
            same rate (:func:`~graindem.protocols.relax.spin_damping`).
        max_steps: step limit of each relaxation (and of FIRE's iterations when it finishes
            one).
        check_every: steps between checks of the criterion.
        ramp_steps: 0 applies each increment at once; > 0 over that many steps.
        fallback: 'fire' finishes a relaxation that stalled or missed its criterion within
            ``max_steps`` by FIRE, 'none' leaves it unrelaxed (:data:`FALLBACKS`, module doc).
    """
    a = _check_amplitude(amplitude)
    modes = _check_modes(modes)
    if criterion not in INCREMENT_CRITERIA:
        raise ValueError(f"criterion: = {criterion!r} is not one of {sorted(INCREMENT_CRITERIA)}")
    if fallback not in FALLBACKS:
        raise ValueError(f"fallback: = {fallback!r} is not one of {FALLBACKS}")
    threshold = INCREMENT_CRITERIA[criterion] if threshold is None else threshold
    base_threshold = CRITERIA[criterion] if base_threshold is None else base_threshold
    if isinstance(ramp_steps, bool) or not isinstance(ramp_steps, int) or ramp_steps < 0:
        raise ValueError(f"ramp_steps: = {ramp_steps!r} must be an integer >= 0")
    if isinstance(target, dict):
        sim = restore(target)
    elif isinstance(target, Simulation):
        sim = target
    else:
        raise ValueError(f"target: = {target!r} is neither a Simulation nor a snapshot dict")
    if sim.box is None:
        raise ValueError("target: probes need a periodic box")
    gamma = relaxation_damping(sim) if damping is None else float(damping)
    settings = {"criterion": criterion, "damping": gamma,
                "rotational_damping": spin_damping(sim, gamma), "max_steps": max_steps,
                "check_every": check_every,
                "stall_steps": stall_window(sim, gamma) if fallback == "fire" else 0}
    base_force = _force_threshold(criterion, base_threshold, CRITERIA)
    increment_force = _force_threshold(criterion, threshold, INCREMENT_CRITERIA)

    if measure(sim).contact_count == 0:
        # A gas: no contact network, no contact stress to change.
        return _result(sim, measure(sim), a, {m: dict.fromkeys(_PARTS, 0.0) for m in modes},
                       criterion, threshold, _Tally(relaxed=False), gamma)
    first, fire = _relax(sim, fallback, base_force, threshold=base_threshold, **settings)
    tally = _Tally(first.converged, first.steps, fire)
    base = sim._engine.export_state()
    h0, s0 = sim.box, sim.stress()
    # No load-bearing network (every sphere a rattler, or no contact at all): zero moduli.
    unjammed = first.measurement.coordination_nonrattler == 0
    scales = {} if unjammed else _increment_scales(sim, base, h0, s0, modes, a)
    if unjammed or any(w == 0 for _, w, _ in scales.values()):
        return _result(sim, first.measurement, a, {m: dict.fromkeys(_PARTS, 0.0) for m in modes},
                       criterion, threshold, tally, gamma)
    # Static on the scale of the increment: the smallest work and force change of any mode.
    tally.add(*_relax(sim, fallback, increment_force, threshold=threshold,
                      reference_energy=min(w for _, w, _ in scales.values()),
                      reference_force=min(f for _, _, f in scales.values()), **settings))
    base = sim._engine.export_state()
    s0 = sim.stress()
    scales = _increment_scales(sim, base, h0, s0, modes, a)
    m0 = measure(sim)

    moduli: dict[str, dict[str, float]] = {}
    for mode in modes:
        affine, work, force = scales[mode]
        r0 = _response(mode, s0)
        response = []
        for sign in (1.0, -1.0):
            sim._engine.import_state(base)
            _apply(sim, h0, strain_increment(mode, sign * a), ramp_steps)
            tally.add(*_relax(sim, fallback, increment_force, threshold=threshold,
                              reference_energy=work, reference_force=force, **settings),
                      extra_steps=ramp_steps)
            response.append(_response(mode, sim.stress()))
        aff = [_response(mode, s) for s in affine]
        moduli[mode] = {
            "loading": _modulus(mode, response[0] - r0, a),
            "unloading": _modulus(mode, response[1] - r0, -a),
            "mean": _modulus(mode, response[0] - response[1], 2.0 * a),
            "affine": _modulus(mode, aff[0] - aff[1], 2.0 * a),
        }
    sim._engine.import_state(base)
    return _result(sim, m0, a, moduli, criterion, threshold, tally, gamma)


_PARTS = ("loading", "unloading", "mean", "affine")


def _result(sim: Simulation, m0, amplitude: float, moduli: dict[str, dict[str, float]],
            criterion: str, threshold: float, tally: _Tally, damping: float) -> ProbeResult:
    nan = dict.fromkeys(_PARTS, np.nan)
    b = moduli.get("isotropic", nan)
    g = moduli.get("pure_shear", nan)
    return ProbeResult(
        method="dynamic",
        amplitude=amplitude,
        volume_fraction=m0.volume_fraction,
        pressure=m0.pressure,
        coordination=m0.coordination,
        coordination_nonrattler=m0.coordination_nonrattler,
        rattler_fraction=m0.rattler_fraction,
        fabric_trace=m0.fabric_trace,
        contact_count=m0.contact_count,
        bulk_modulus=b["mean"],
        bulk_modulus_loading=b["loading"],
        bulk_modulus_unloading=b["unloading"],
        bulk_modulus_affine=b["affine"],
        shear_modulus=g["mean"],
        shear_modulus_loading=g["loading"],
        shear_modulus_unloading=g["unloading"],
        shear_modulus_affine=g["affine"],
        stiffness_scale=stiffness_scale(sim),
        criterion=criterion,
        threshold=float(threshold),
        relaxed=bool(tally.relaxed),
        relaxation_steps=int(tally.steps),
        fire_iterations=int(tally.fire_iterations),
        damping=damping,
    )


def amplitude_scan(target: Simulation | dict,
                   amplitudes: Sequence[float] = SCAN_AMPLITUDES, **settings) -> pl.DataFrame:
    """:func:`probe` at each amplitude (Fig. 5.3), one row each in increasing amplitude, all
    from the same relaxed state: the elastic plateau at small amplitude and the departure from
    it where contacts open, close or slide. ``settings`` are passed to :func:`probe`."""
    amps = [_check_amplitude(x) for x in amplitudes]
    if not amps:
        raise ValueError("amplitudes: needs at least one amplitude")
    sim = restore(target) if isinstance(target, dict) else target
    # Smallest first: its base relaxation is the strictest, and later probes start from it.
    rows = [probe(sim, x, **settings).as_row() for x in sorted(amps)]
    return pl.DataFrame(rows)
