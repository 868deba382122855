"""Parallelism changes who computes, not what is computed: ``threads=1`` and ``threads=2``
give the same bits.

The engine evaluates every pair once into a buffer and sums each particle's pairs in the fixed
(i, j) order of the neighbour list, so the floating-point operations do not depend on the number
of rayon threads. Scene: 1000 spheres of Table 5.1 glass with friction (μ_s = 0.5, μ_d = 0.4),
radii 0.85–1.05 mm on a jittered lattice of spacing 1.9 mm in a periodic box (initial overlaps up
to 0.2 mm), random velocities up to 20 m/s and spins up to 2e4 rad/s, background damping, and a
box sheared and compressed at a constant velocity gradient: contacts form, slide and open, and
the neighbour list is rebuilt. After 500 steps of Δt = 1e-8 s positions, velocities, angular
velocities, forces and the contact springs must agree bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from graindem import BACKGROUND_DAMPING, LINEAR_GLASS, THESIS_TIME_STEP, Simulation


def scene(threads: int, integrator: str) -> Simulation:
    rng = np.random.default_rng(2024)
    m, a = 10, 1.9e-3
    cells = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3)
    position = (cells + 0.5) * a + rng.uniform(-5e-5, 5e-5, (m**3, 3))
    radius = rng.uniform(0.85e-3, 1.05e-3, m**3)
    velocity = rng.uniform(-20.0, 20.0, (m**3, 3))
    velocity -= velocity.mean(axis=0)
    spin = rng.uniform(-2e4, 2e4, (m**3, 3))
    glass = LINEAR_GLASS.replace(friction=0.5, friction_dynamic=0.4)
    sim = Simulation(radius=radius, position=position, velocity=velocity, angular_velocity=spin,
                     materials=[glass], law="linear", tangential="linear", dt=THESIS_TIME_STEP,
                     background_damping=BACKGROUND_DAMPING, box=[m * a] * 3,
                     integrator=integrator, threads=threads)
    sim.velocity_gradient = [[-200.0, 300.0, 0.0], [0.0, 100.0, 0.0], [0.0, 0.0, 100.0]]
    return sim


@pytest.mark.parametrize("integrator", ["velocity_verlet", "velocity_verlet_predicted"])
def test_one_and_two_threads_give_identical_bits(integrator):
    runs = []
    for threads in (1, 2):
        sim = scene(threads, integrator)
        sim.run(500)
        runs.append(sim)
    one, two = runs
    assert one.neighbor_builds > 2, "the neighbour list was never rebuilt"
    c1, c2 = one.contacts(), two.contacts()
    assert len(c1["i"]) > 500, "the scene has few contacts"
    assert np.any(np.linalg.norm(c1["spring"], axis=1) > 0), "no tangential spring"
    for name in ("position", "velocity", "angular_velocity", "force", "torque"):
        a, b = getattr(one, name), getattr(two, name)
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), name
    for key in ("i", "j", "overlap", "normal_force", "force", "spring"):
        a, b = np.asarray(c1[key]), np.asarray(c2[key])
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), key
