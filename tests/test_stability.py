"""Stability limits of the time integrators, measured by running the engine, against the
one-step (amplification) matrix; and the guards between a user and an unstable step.

The measurement and the theory live in ``benchmarks/stability_map.py`` (its docstring derives
the matrices and states the criterion): the same code writes the stability map of
BENCHMARKS.md, so the numbers there are the ones checked here. A run of Δt is unstable when its
kinetic energy exceeds 100× that of its first period within 200 periods, or when the engine
stops it; the largest stable Δt is bisected to 0.1 %.

Tolerance of the measured limits: 2 %. The finite run lets an unstable mode through only if it
grows by less than ×100 in energy over n ≈ 600 steps, |λ| − 1 < ln(100)/(2n) ≈ 4e-3. Undamped,
|λ| − 1 grows as sqrt(8 ε) with the relative excess ε of Δt over the limit, so ε < 1e-6;
damped, linearly, ε of a few 1e-3 (up to 4.4e-3 in the stability map); the bracket adds 1e-3.
Symplectic Euler's staggered velocity may exceed the first period's kinetic energy by
1/(1 − (ωΔt)²/4) near the limit, which biases its undamped limit low by ~5e-4. 2 % holds
both and still fails a wrong dashpot velocity: at e = 0.5 the limits with q = 1 and q = 2 differ
by 20 % (held pair) and 60 % (packing).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from graindem import InstabilityError, Simulation

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import stability_map as sm  # noqa: E402

MEASURED = 0.02
"""Relative tolerance of a measured limit (module doc)."""
BISECTION = 1e-9
"""Relative tolerance of the theory's own bisection against the closed form (rtol 1e-12 plus
the round-off of the eigenvalues)."""


def closed_form(omega: float, eta: float, q: float) -> float:
    """Δt* of one damped oscillator: ω²Δt² + 4qηΔt = 4 (guard.rs)."""
    return 2.0 * (math.sqrt(q * q * eta * eta + omega * omega) - q * eta) / omega**2


@pytest.mark.parametrize("integrator", sm.INTEGRATORS)
@pytest.mark.parametrize("omega,eta", [(1.0, 0.0), (1.0, 0.05), (3.0, 0.7), (0.2, 0.5)])
def test_the_limit_of_one_oscillator_is_where_the_one_step_matrix_leaves_the_unit_disk(
        integrator, omega, eta):
    q = sm.dashpot_weight(integrator)
    k, c = np.array([[omega * omega]]), np.array([[2.0 * eta]])
    dt = sm.critical_dt(integrator, [1.0], k, c)
    assert dt == pytest.approx(closed_form(omega, eta, q), rel=BISECTION)
    below = sm.spectral_radius(sm.one_step_matrix(integrator, 0.999 * dt, [1.0], k, c))
    above = sm.spectral_radius(sm.one_step_matrix(integrator, 1.001 * dt, [1.0], k, c))
    assert below <= 1.0 + 1e-12 < above


@pytest.mark.parametrize("integrator,e", [
    ("velocity_verlet", 1.0), ("symplectic_euler", 1.0),
    ("velocity_verlet", 0.9), ("symplectic_euler", 0.9), ("velocity_verlet_predicted", 0.9),
    ("velocity_verlet", 0.5), ("symplectic_euler", 0.5), ("velocity_verlet_predicted", 0.5),
])
def test_a_held_linear_pair_is_stable_up_to_the_limit_of_its_one_step_matrix(integrator, e):
    scene = sm.linear_pair(e)
    row = sm.measure(scene, integrator)
    if e == 1.0:  # ω Δt = 2, Δt/t_c = 2/π
        assert row.theory == pytest.approx(2.0 / scene.omega, rel=BISECTION)
        assert row.theory / scene.contact_time == pytest.approx(2.0 / math.pi, rel=BISECTION)
    assert row.measured == pytest.approx(row.theory, rel=MEASURED)


@pytest.mark.parametrize("integrator,e", [("velocity_verlet", 1.0),
                                          ("velocity_verlet_predicted", 0.5)])
def test_a_held_hertz_pair_at_small_amplitude_follows_its_linearisation(integrator, e):
    row = sm.measure(sm.hertz_pair(e), integrator)
    assert row.measured == pytest.approx(row.theory, rel=MEASURED)


@pytest.fixture(scope="module")
def relaxed():
    return sm.relaxed_packing(64, 3)


def test_the_contact_hessian_is_the_derivative_of_the_engine_forces(relaxed):
    """Central difference of the engine's forces along a random displacement u of 1e-7 r. The
    forces are smooth on the scale of the branch length l while no contact opens (the smallest
    overlap, ~3e-8 m, is far above |u| ~ 1e-10 m), so the remainder is O((|u|/l)²) ~ 1e-14; the
    round-off of the positions, ε|x|/|u| ~ 1e-8, dominates. 1e-6 bounds it and still fails a
    Hessian without the geometric term, which is f/(k l) = δ/l ~ 1e-2 of the stiffness."""
    k, _ = sm.contact_matrices(relaxed)
    sim = Simulation(radius=relaxed.radius, position=relaxed.position, box=relaxed.box,
                     materials=relaxed.materials, law="linear", dt=relaxed.dt, threads=1)
    x0 = sim.position
    u = np.random.default_rng(0).normal(size=x0.shape) * 1e-7 * np.mean(sim.radius)
    sim.position = x0 + u
    plus = sim.force
    sim.position = x0 - u
    minus = sim.force
    change = (plus - minus).ravel() / 2.0
    assert np.linalg.norm(change + k @ u.ravel()) < 1e-6 * np.linalg.norm(change)


@pytest.mark.parametrize("integrator,e", [("velocity_verlet", 1.0), ("symplectic_euler", 1.0),
                                          ("velocity_verlet_predicted", 0.5)])
def test_a_packing_is_stable_up_to_its_limit(relaxed, integrator, e):
    """Undamped the limit is 2/ω_max, ω_max² the largest eigenvalue of M⁻¹K; with dashpots the
    limit of the one-step matrix."""
    scene = sm.packing_scene(relaxed, e)
    row = sm.measure(scene, integrator)
    if e == 1.0:
        assert row.theory == pytest.approx(2.0 / scene.omega, rel=BISECTION)
    assert row.measured == pytest.approx(row.theory, rel=MEASURED)


def test_a_dt_above_the_guard_limit_is_refused_naming_dt(relaxed):
    scene = sm.packing_scene(relaxed, 1.0)
    kw = dict(radius=relaxed.radius, position=relaxed.position, box=relaxed.box,
              materials=relaxed.materials, law="linear", threads=1)
    limit = Simulation(dt=1e-12, **kw).stability_limit()
    with pytest.raises(ValueError, match=r"^dt: = .* exceeds the stability limit") as info:
        Simulation(dt=1.01 * limit["dt_max"], **kw)
    assert "allow_unstable_dt=True" in str(info.value)
    sim = Simulation(dt=0.99 * limit["dt_max"], **kw)
    with pytest.raises(ValueError, match="^dt: "):
        sim.dt = 1.01 * limit["dt_max"]
    assert sim.dt == pytest.approx(0.99 * limit["dt_max"], rel=1e-12)  # unchanged (SI round trip)
    # The guard checks one pair of the lightest spheres; the packing is stiffer.
    assert scene.theory("velocity_verlet") < scene.guard_dt


def test_overridden_the_runtime_guards_stop_a_blow_up_with_an_exception(relaxed):
    """Far above the limit (|λ|² > 100 per step) the kinetic-energy guard stops the run at once,
    before any sphere has moved by a tenth of the median overlap; between the packing's own
    limit and the pair limit the guard accepts at set-up, the run is still stopped (here by the
    overlap limit), not returned as garbage."""
    scene = sm.packing_scene(relaxed, 1.0)
    x0 = relaxed.position
    sim = scene.build("velocity_verlet", 2.5 * scene.guard_dt)
    with pytest.raises(InstabilityError, match="kinetic energy grew in one step") as info:
        sim.run(1000)
    assert info.value.step < 10 and info.value.particles
    assert info.value.suggested_dt == pytest.approx(scene.contact_time / 50, rel=1e-12)
    assert np.all(np.isfinite(sim.velocity))
    assert np.max(np.abs(sim.position - x0)) < 0.1 * np.median(relaxed.contacts()["overlap"])

    between = 0.5 * (scene.theory("velocity_verlet") + scene.guard_dt)
    sim = scene.build("velocity_verlet", between)
    assert between < sim.stability_limit()["dt_max"]  # accepted without the override
    with pytest.raises(InstabilityError):
        sim.run(100_000)
    assert np.all(np.isfinite(sim.position)) and np.all(np.isfinite(sim.velocity))
