"""The built-in sample function: prepare one packing (§5.3.1) and probe its states (§5.3.2).

For a :class:`~graindem.studies.samples.Sample`:

1. a random gas (:func:`graindem.packing.random_sample`): N spheres with radii uniform in
   [r_min, r_max] (W = r_max/r_min), the materials in their fractions (by solid volume, or by
   count rounded to whole particles by largest remainder), at the gas fraction ν₀ with velocity
   components uniform in [−v₀, v₀], from the sample's seed;
2. the preparation phases (:func:`graindem.protocols.prepare.prepare`) with the sample's
   friction throughout, keeping exact snapshots on the final decompression at the probed states.
   States given by pressure are static states at each target P*: from the snapshot at the top
   of the decompression branch (ν_max), :func:`graindem.protocols.target_pressure.reach_pressure`
   relaxes with FIRE and searches the volume fraction until the relaxed pressure meets P*
   within ``relaxation.pressure_tolerance``, each relaxation to the probe's ``ftol`` (at most
   ``relaxation.max_steps`` iterations) and no compression beyond ν_max. Along
   ``relaxation.pressure_path`` = 'loading' the targets are reached in rising order, each from
   the state at the one below (the first after unloading the packing below it): a stepwise
   loading, as an oedometer test loads its sample; 'unloading' takes them in falling order from
   ν_max. Every row keeps the outcome (``target_converged``, ``target_reached_pressure``,
   ``target_error``, ``target_tolerance``, ``target_path``, ``target_trials``,
   ``target_restarts``, ``target_relaxation_steps``, ``target_reason``); a target not met
   leaves the nearest relaxed state, probed and marked unconverged;
3. the probe of each snapshot, one row per state with the state's measurement (ν, P, F_v, C, …)
   and the moduli B (eq. 5.11) and G (eq. 5.12): by strain increments of both signs
   (:func:`graindem.protocols.probe.probe`, method 'dynamic'), or, method 'linear_response',
   by FIRE relaxation to a stated force balance (:func:`graindem.protocols.fire.settle`)
   followed by the linear response of the relaxed contact network
   (:func:`graindem.protocols.linear_response.elastic_tensor`), which is the limit of the
   dynamic probe at vanishing amplitude and complete relaxation.

The simulation carries no tangential law when every material is frictionless (the Coulomb bound
μ f_n = 0 leaves no tangential force to compute).
"""

from __future__ import annotations

from functools import partial

import numpy as np
import polars as pl

from graindem.measure import measure
from graindem.packing import Sample as Gas
from graindem.packing import random_sample
from graindem.protocols.base import Phase, restore, take_snapshot
from graindem.protocols.fire import settle
from graindem.protocols.linear_response import elastic_tensor
from graindem.protocols.prepare import Preparation, prepare
from graindem.protocols.probe import probe, stiffness_scale
from graindem.protocols.target_pressure import reach_pressure
from graindem.simulation import Simulation
from graindem.studies import progress
from graindem.studies.config import Probe
from graindem.studies.samples import Sample


def whole_counts(fractions: tuple[float, ...], n: int) -> list[int]:
    """Particle counts summing to ``n`` in the given shares: floor(n f), the remainder to the
    largest fractional parts (ties to the first material)."""
    share = np.asarray(fractions, dtype=float) / sum(fractions)
    raw = share * n
    counts = np.floor(raw).astype(int)
    order = sorted(range(len(raw)), key=lambda k: (-(raw[k] - counts[k]), k))
    for k in order[: n - counts.sum()]:
        counts[k] += 1
    return [int(c) for c in counts]


def gas(sample: Sample) -> Gas:
    """The random gas of step 1."""
    p, prep = sample.packing, sample.preparation
    shares: dict = ({"counts": whole_counts(sample.fractions, p.particles)}
                    if sample.composition_by == "count"
                    else {"n": p.particles, "volume_fractions": sample.fractions})
    return random_sample(mean_radius=p.mean_radius, polydispersity=p.polydispersity,
                         materials=sample.materials, volume_fraction=prep.volume_fraction,
                         velocity=prep.velocity, seed=sample.seed, **shares)


def _tangential(sample: Sample) -> str:
    return sample.contact.tangential if any(m.friction > 0 for m in sample.materials) \
        else "none"


def run_preparation(sample: Sample, snapshot_fractions: tuple[float, ...] = ()) -> Preparation:
    """Steps 1–2 for the given snapshot fractions."""
    c, prep = sample.contact, sample.preparation
    phases = tuple(Phase(p.name, p.steps, volume_fraction=p.volume_fraction)
                   for p in prep.phases)
    return prepare(gas(sample), law=c.law, phases=phases, snapshot_fractions=snapshot_fractions,
                   record_every=prep.record_every, dt=c.time_step,
                   background_damping=c.background_damping, tangential=_tangential(sample),
                   attraction=c.attraction, max_overlap_fraction=c.max_overlap_fraction)


def prepared_states(sample: Sample) -> tuple[Preparation, list[tuple[float, dict]]]:
    """Steps 1–2: the preparation and, per probed state in the study's order, (target, exact
    snapshot). A snapshot of a state given by pressure carries the search's outcome under
    ``target`` (:meth:`~graindem.protocols.target_pressure.TargetPressureResult.as_row`)."""
    if sample.state_variable == "pressure":
        return states_at_pressures(sample)
    prep = run_preparation(sample, tuple(sample.states))
    by_fraction = {s["volume_fraction"]: s for s in prep.snapshots}
    return prep, [(nu, by_fraction[nu]) for nu in sample.states]


def states_at_pressures(sample: Sample) -> tuple[Preparation, list[tuple[float, dict]]]:
    """Step 2 for states given by pressure (module doc): one preparation, a snapshot at ν_max,
    then the targets along ``relaxation.pressure_path``, each from the state of the last."""
    top = sample.preparation.branch[1]
    prep = run_preparation(sample, (top,))
    r = sample.probe.relaxation
    rising = r.pressure_path == "loading"
    sim = restore(prep.snapshots[0])
    reached = {}
    for target in sorted(sample.states, reverse=not rising):
        result = reach_pressure(sim, target, path=r.pressure_path,
                                tolerance=r.pressure_tolerance, ftol=sample.probe.ftol,
                                max_steps=r.max_steps, max_volume_fraction=top)
        reached[target] = take_snapshot(sim, prep.scene, target_pressure=target,
                                        target=result.as_row())
    return prep, [(t, reached[t]) for t in sample.states]


def probe_state(settings: Probe, target: Simulation | dict) -> dict:
    """Step 3 for one state (a Simulation or a snapshot dict): one row of moduli and of the
    probed state's measurement, by ``settings.method``."""
    if settings.method == "linear_response":
        return _linear_response(settings, target)
    r = settings.relaxation
    result = probe(target, settings.amplitude, modes=settings.modes, criterion=r.criterion,
                   threshold=r.increment_threshold, base_threshold=r.threshold,
                   damping=r.damping, max_steps=r.max_steps, check_every=r.check_every,
                   ramp_steps=settings.ramp_steps, fallback=r.fallback)
    return result.as_row()


def _linear_response(settings: Probe, target: Simulation | dict) -> dict:
    """Step 3 by linear response: FIRE brings the state to force balance at fixed box
    (:func:`graindem.protocols.fire.settle`, max_i max(|F_i|, |T_i|/r_i)/⟨|f_c|⟩ < ftol,
    at most ``relaxation.max_steps`` iterations, the step cap from the contact network and
    restarts on a ladder of tolerances, as the search for a target pressure relaxes), then
    the tangent stiffness of its contact network
    (:func:`graindem.protocols.linear_response.elastic_tensor`) gives, in Pa,
    B = δP/δε_v (eq. 5.11) and G = G_xy of pure shear (eq. 5.12) — the columns the dynamic
    probe fills — beside the isotropic (Voigt) average of the shear stiffness, the affine
    estimates, and B*, G*, P* = x/k* (eq. 5.9) where the linear law gives k*.

    ``relaxed`` is FIRE's convergence and ``response_converged`` that of the six solves;
    ``rattlers`` counts the spheres the response leaves out."""
    sim = restore(target) if isinstance(target, dict) else target
    fire, _, fire_steps = settle(sim, settings.ftol, settings.relaxation.max_steps)
    t = elastic_tensor(sim)
    m = measure(sim)
    k_star = stiffness_scale(sim)

    def star(x: float) -> float | None:
        return None if k_star is None else x / k_star

    return {
        "method": "linear_response", "volume_fraction": m.volume_fraction,
        "pressure": m.pressure, "coordination": m.coordination,
        "coordination_nonrattler": m.coordination_nonrattler,
        "rattler_fraction": m.rattler_fraction, "fabric_trace": m.fabric_trace,
        "contact_count": m.contact_count,
        "bulk_modulus": t.bulk, "bulk_modulus_affine": t.bulk_affine,
        "shear_modulus": t.shear_xy, "shear_modulus_affine": t.shear_xy_affine,
        "shear_modulus_isotropic": t.shear, "shear_modulus_isotropic_affine": t.shear_affine,
        "stiffness_scale": k_star, "bulk_modulus_star": star(t.bulk),
        "shear_modulus_star": star(t.shear_xy), "pressure_star": star(m.pressure),
        "criterion": "force", "threshold": settings.ftol, "relaxation": "fire",
        "relaxed": fire.converged, "relaxation_steps": fire_steps,
        "relaxation_residual": fire.criterion,
        "response_converged": t.converged, "solver": t.solver,
        "rattlers": int(len(t.removed)), "response_contacts": t.contacts,
        "at_coulomb_limit": t.at_coulomb_limit,
    }


def states_to_probe(sample: Sample) -> tuple[Preparation, list[tuple[float, dict, dict]]]:
    """Steps 1–2 and, per probed state, (target, the state as a snapshot, the columns it adds to
    the row: the search's outcome for a state given by pressure)."""
    prep, states = prepared_states(sample)
    return prep, [(target, snapshot, dict(snapshot.get("target", {})))
                  for target, snapshot in states]


def prepare_and_probe(sample: Sample) -> pl.DataFrame:
    """The sample function of the package (steps 1–3): one row per probed state, in the
    study's order, with the target (``target_volume_fraction`` or ``target_pressure``), the
    moduli and the measurement of the probed state. In a local sweep the prepared states and
    each probed state's row are kept as they are done (:mod:`graindem.studies.progress`), and
    a rerun of an interrupted sample starts from them."""
    states = progress.states(lambda: states_to_probe(sample)[1])
    return pl.DataFrame([progress.row(k, partial(_probed_row, sample, *state))
                         for k, state in enumerate(states)])


def _probed_row(sample: Sample, target: float, state: Simulation | dict, extra: dict) -> dict:
    return {f"target_{sample.state_variable}": target, **extra,
            **probe_state(sample.probe, state)}
