"""FIRE against damped dynamics: the same static state, in far fewer force evaluations.

Both relaxations stop on the same criterion (largest unbalanced force over the mean contact
force below ftol), computed from the elastic forces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _packings import packing

from graindem import BACKGROUND_DAMPING, GLASS, LINEAR_GLASS, SI, Simulation
from graindem.materials import pair_parameters
from graindem.protocols.fire import (
    ROTATION_FACTOR,
    damped_relaxation,
    minimize,
    network_step_cap,
    residual,
    settle,
)
from graindem.protocols.linear_response import elastic_tensor


@pytest.fixture(scope="module")
def strained():
    """A frictionless packing (150 spheres, W = 3, ν = 0.72) relaxed to 1e-12, then sheared by
    1e-4 with ``deform_box_to``: a snapshot out of equilibrium (criterion ≈ 1e-2). Returns the
    simulation, the snapshot, the positions right after the shear, and the rattlers."""
    sim = packing(150, 3, fraction_max=0.72)
    assert minimize(sim, ftol=1e-12).converged
    rattlers = elastic_tensor(sim).removed
    sim.deform_box_to((np.eye(3) + np.diag([1e-4, -1e-4, 0.0])) @ sim.box)
    return sim, sim._engine.export_state(), sim.position, rattlers


def _relative_motion(sim, start, keep):
    """Displacements from ``start`` (minimum image) of the kept spheres, mean removed: a
    periodic packing can drift as a whole, and FIRE's velocity mixing does not conserve
    momentum."""
    d = sim.position - start
    edge = np.diag(sim.box)
    d -= edge * np.round(d / edge)
    d = d[keep]
    return d - d.mean(axis=0)


@pytest.mark.parametrize("gamma", [BACKGROUND_DAMPING, 3.0],
                         ids=["thesis-damping", "tuned-damping"])
def test_fire_reaches_the_criterion_in_fewer_steps_than_damped_dynamics(strained, gamma):
    """From the same snapshot, FIRE and background damping (the thesis's γ_b = 0.1 kg/s, and
    3 kg/s, the fastest of a scan over 0.1–10 kg/s in ``benchmarks/speed_accuracy_probe.py``)
    both reach criterion < 1e-8 and the same static state; FIRE needs fewer force evaluations.

    Same state: each ends with forces below 1e-8 ⟨f⟩, so their difference δx solves
    H δx = ΔF with |ΔF| ≲ 2e-8 ⟨f⟩ ≈ 2e-8 k⟨δ⟩. The softest modes of the retained network are
    ≈ 1e-2 of a contact stiffness, so |δx| ≲ 2e-6 ⟨δ⟩ ≈ 1e-7 r, and the stress differs by
    ≈ 2e-8 relative: tolerances 1e-6 r and 1e-6 leave an order of magnitude or more (measured:
    ≈ 2e-8 r and 2e-9). Rattlers (no load, any place in their cage) and the rigid drift are
    excluded from the position comparison.
    """
    sim, state, start, rattlers = strained
    keep = np.ones(sim.n, dtype=bool)
    keep[rattlers] = False
    ftol = 1e-8

    sim._engine.import_state(state)
    fire = minimize(sim, ftol=ftol)
    fire_stress, fire_motion = sim.stress(), _relative_motion(sim, start, keep)

    sim._engine.import_state(state)
    damped = damped_relaxation(sim, ftol=ftol, background_damping=gamma,
                               max_steps=1_000_000, check_every=20)
    damped_stress, damped_motion = sim.stress(), _relative_motion(sim, start, keep)

    assert fire.converged and damped.converged
    assert residual(sim)["criterion"] < ftol
    ratio = damped.steps / fire.steps
    print(f"γ_b = {gamma} kg/s: FIRE {fire.steps} steps ({fire.wall_time * 1e3:.1f} ms), damped "
          f"{damped.steps} steps ({damped.wall_time * 1e3:.0f} ms): ratio {ratio:.0f}")
    assert fire.steps < damped.steps
    assert np.abs(damped_stress - fire_stress).max() < 1e-6 * np.abs(fire_stress).max()
    assert np.abs(damped_motion - fire_motion).max() < 1e-6 * 1e-3
    assert sim.background_damping == 0.0  # the run's damping is not left behind


@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_the_network_step_cap_is_half_the_gershgorin_estimate(friction):
    """Two touching spheres of radii 1 and 2 mm: ω_max² = k (1/m_1 + 1/sqrt(m_1 m_2)) of the
    lighter one, with k = k_n + 3.5 k_t under friction; the cap is 1/(ω_max Δt), and 10 once
    the spheres are apart."""
    glass = LINEAR_GLASS.replace(friction=friction)
    radius = np.array([1e-3, 2e-3])
    sim = Simulation(radius=radius, position=[[0.0, 0.0, 0.0], [2.9e-3, 0.0, 0.0]],
                     materials=[glass], dt=1e-9, units=SI, box=[0.02] * 3)
    pair = pair_parameters(glass, glass, "linear")
    k = pair["stiffness"] + (ROTATION_FACTOR * pair["tangential_stiffness"] if friction else 0)
    m = glass.density * 4.0 / 3.0 * math.pi * radius**3
    omega = math.sqrt(k * (1.0 / m[0] + 1.0 / math.sqrt(m[0] * m[1])))
    assert network_step_cap(sim) == pytest.approx(1.0 / (omega * sim.dt), rel=1e-12)
    assert network_step_cap(sim) > 10
    sim.position = [[0.0, 0.0, 0.0], [3.1e-3, 0.0, 0.0]]
    assert network_step_cap(sim) == 10.0


@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_the_network_step_cap_takes_mindlin_springs_at_their_overlap(friction):
    """The Mindlin spring of Hertz glass, k_t = k_t,pair sqrt(R δ) with R = r_1 r_2/(r_1 + r_2)
    (k_t,pair in Pa), enters the Gershgorin estimate as k_n = (3/2) E* sqrt(4 R) δ^{1/2} does;
    with μ = 0 the spring slides at once and adds nothing."""
    glass = GLASS.replace(friction=friction)
    radius = np.array([1e-3, 2e-3])
    sim = Simulation(radius=radius, position=[[0.0, 0.0, 0.0], [2.99e-3, 0.0, 0.0]],
                     materials=[glass], law="hertz", tangential="mindlin", dt=1e-9, units=SI,
                     box=[0.02] * 3)
    pair = pair_parameters(glass, glass, "hertz")
    reduced, overlap = 2e-3 / 3, 1e-5
    k = 1.5 * pair["stiffness"] * math.sqrt(4 * reduced * overlap)
    if friction:
        k += ROTATION_FACTOR * pair["tangential_stiffness"] * math.sqrt(reduced * overlap)
    m = glass.density * 4.0 / 3.0 * math.pi * radius**3
    omega = math.sqrt(k * (1.0 / m[0] + 1.0 / math.sqrt(m[0] * m[1])))
    assert network_step_cap(sim) == pytest.approx(1.0 / (omega * sim.dt), rel=1e-9)


def test_settle_reaches_the_static_state_of_minimize(strained):
    """From the strained snapshot, :func:`settle` (the network's step cap and restarts at 1e-4,
    1e-5, … 1e-7, 1e-8) ends below 1e-8 in the same static state as one FIRE run to 1e-8: the
    stresses agree to 1e-6 (the same-state bound of the test above), and every rung's
    iterations are counted."""
    sim, state, start, rattlers = strained
    sim._engine.import_state(state)
    plain = minimize(sim, ftol=1e-8)
    plain_stress = sim.stress()
    sim._engine.import_state(state)
    expected_cap = network_step_cap(sim)
    last, cap, steps = settle(sim, 1e-8, 1_000_000)
    assert plain.converged and last.converged and residual(sim)["criterion"] < 1e-8
    assert cap == expected_cap
    assert steps > last.steps
    assert np.abs(sim.stress() - plain_stress).max() < 1e-6 * np.abs(plain_stress).max()


def test_fire_with_friction_balances_forces_and_torques_on_one_and_two_threads():
    """With friction FIRE also moves the rotations (the springs follow the contact-point
    motion) and stops when forces and torques balance; 1 and 2 threads give the same bits."""
    sim = packing(150, 4, fraction_max=0.70, material=LINEAR_GLASS.replace(friction=0.5))
    sim.deform_box_to((np.eye(3) + np.diag([1e-4, -1e-4, 0.0])) @ sim.box)
    state = sim._engine.export_state()
    results = []
    for threads in (1, 2):
        s = Simulation(radius=sim.radius, position=sim.position, materials=sim.materials,
                       dt=sim.dt, box=sim.box, threads=threads)
        s._engine.import_state(state)
        r = minimize(s, ftol=1e-10)
        assert r.converged and residual(s)["criterion"] < 1e-10
        assert np.all(s.velocity == 0) and np.all(s.angular_velocity == 0)
        results.append((r.steps, s.position, s.contacts()["spring"]))
    assert results[0][0] == results[1][0]
    assert np.array_equal(results[0][1], results[1][1])
    assert np.array_equal(results[0][2], results[1][2])


def test_bad_input_names_the_field(strained):
    sim = strained[0]
    with pytest.raises(ValueError, match="^ftol"):
        minimize(sim, ftol=-1.0)
    with pytest.raises(ValueError, match="^max_steps"):
        minimize(sim, max_steps=-5)
    with pytest.raises(ValueError, match="^f_dec"):
        minimize(sim, f_dec=1.5)
    with pytest.raises(ValueError, match="^speed"):
        minimize(sim, speed=2.0)
    with pytest.raises(ValueError, match="^check_every"):
        damped_relaxation(sim, check_every=0)
