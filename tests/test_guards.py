"""Reliability guards: a time step above the integrator's stability limit is refused at set-up,
and a run that blows up stops with InstabilityError (step, particles, suggested dt in seconds)
instead of filling the state with NaN.

The limit values are checked against closed forms computed here from the SI inputs; the engine
computes them in its own units, so they agree to round-off of the unit conversion (1e-12).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from graindem import GLASS, LINEAR_GLASS, SI, Bond, InstabilityError, Simulation

ROUND_OFF = 1e-12
R = 1e-3
MASS = LINEAR_GLASS.density * 4.0 / 3.0 * math.pi * R**3
M_IJ = MASS / 2.0


def pair(material=LINEAR_GLASS, gap=0.1e-3, speed=1.0, **kw):
    """Two spheres of radius 1 mm approaching head-on at ``speed`` each."""
    return Simulation(radius=[R, R], position=[[0, 0, 0], [2 * R + gap, 0, 0]],
                      velocity=[[speed, 0, 0], [-speed, 0, 0]], materials=[material], **kw)


def critical(omega, eta, q=1.0):
    """Largest stable Δt of ẍ = −ω²x − 2ηv under the engine's leapfrog schemes."""
    z = q * eta
    return 2.0 * (math.sqrt(z * z + omega * omega) - z) / omega**2


def test_the_limit_of_an_undamped_linear_contact_is_omega_dt_2():
    sim = pair(LINEAR_GLASS.replace(damping=0.0), dt=1e-8)
    lim = sim.stability_limit()
    omega = math.sqrt(LINEAR_GLASS.stiffness / M_IJ)
    assert lim["dt_max"] == pytest.approx(2.0 / omega, rel=ROUND_OFF)
    assert lim["contact_time"] == pytest.approx(math.pi / omega, rel=ROUND_OFF)
    assert lim["suggested_dt"] == pytest.approx(math.pi / omega / 50.0, rel=ROUND_OFF)
    assert lim["limited_by"] == "normal contact of materials 0 and 0"


@pytest.mark.parametrize("integrator, q", [("velocity_verlet", 1.0), ("symplectic_euler", 1.0),
                                           ("velocity_verlet_predicted", 2.0)])
def test_dashpots_lower_the_limit(integrator, q):
    damping = 20.0  # kg/s: η = γ/(2 m_ij) is a sizeable fraction of ω here
    sim = pair(LINEAR_GLASS.replace(damping=damping), dt=1e-8, integrator=integrator,
               background_damping=0.1)
    omega = math.sqrt(LINEAR_GLASS.stiffness / M_IJ)
    eta = damping / (2 * M_IJ) + 0.1 / (2 * MASS)
    assert sim.stability_limit()["dt_max"] == pytest.approx(critical(omega, eta, q),
                                                            rel=ROUND_OFF)
    eta_c = damping / (2 * M_IJ)
    t_c = math.pi / math.sqrt(omega**2 - eta_c**2)  # eq. 3.4
    assert sim.stability_limit()["contact_time"] == pytest.approx(t_c, rel=ROUND_OFF)


def test_a_stiff_tangential_spring_can_set_the_limit():
    # With rolling, the tangential motion has effective mass m_ij/3.5 (I = 2/5 m r²).
    stiff = LINEAR_GLASS.replace(friction=0.5, tangential_stiffness=1e8, tangential_damping=0.0)
    lim = pair(stiff, dt=1e-8).stability_limit()
    omega_t = math.sqrt(3.5 * 1e8 / M_IJ)
    assert lim["limited_by"] == "tangential spring of materials 0 and 0"
    assert lim["dt_max"] == pytest.approx(2.0 / omega_t, rel=ROUND_OFF)


def test_a_tangential_spring_without_friction_sets_no_limit():
    """With μ = 0 the spring slides at once and exerts no force, whatever its stiffness: the
    normal contact sets the limit. At 1.3 times the spring's would-be limit an oblique
    collision runs through without a torque (the spins stay exactly zero), while the same
    scene with μ = 0.5 is refused."""
    slippery = LINEAR_GLASS.replace(tangential_stiffness=1e8, tangential_damping=0.0,
                                    damping=0.0)
    lim = pair(slippery, dt=1e-8, tangential="linear").stability_limit()
    omega_n, omega_t = math.sqrt(1e8 / M_IJ), math.sqrt(3.5 * 1e8 / M_IJ)
    assert lim["limited_by"] == "normal contact of materials 0 and 0"
    assert lim["dt_max"] == pytest.approx(2.0 / omega_n, rel=ROUND_OFF)
    def oblique(material):
        return Simulation(radius=[R, R], position=[[0, 0, 0], [2 * R + 0.1e-3, 0.5 * R, 0]],
                          velocity=[[1.0, 0.3, 0.0], [-1.0, -0.3, 0.0]], materials=[material],
                          tangential="linear", dt=1.3 * 2.0 / omega_t)

    sim = oblique(slippery)
    sim.run_for(0.2e-3)  # the gap closes in 0.05 ms; a contact lasts π/ω_n ≈ 0.6 μs
    assert len(sim.contacts()["i"]) == 0 and sim.velocity[0, 0] < 0  # met and parted
    assert np.all(sim.angular_velocity == 0.0)
    with pytest.raises(ValueError, match="tangential spring"):
        oblique(slippery.replace(friction=0.5))


def test_the_hertz_limit_is_taken_at_the_largest_accepted_overlap():
    elastic = GLASS.replace(hertz_viscosity=0.0)
    sim = pair(elastic, dt=1e-8, law="hertz", max_overlap_fraction=0.3)
    m_ij = GLASS.density * 4.0 / 3.0 * math.pi * R**3 / 2.0
    e_star = 2 * GLASS.shear_modulus / (3 * (1 - GLASS.poisson))  # eq. 3.7, like pair
    d_eff = 2 * R
    delta = 0.3 * R
    k_h = e_star * math.sqrt(d_eff)
    k_tangent = 1.5 * k_h * math.sqrt(delta)
    lim = sim.stability_limit()
    assert lim["dt_max"] == pytest.approx(2.0 / math.sqrt(k_tangent / m_ij), rel=ROUND_OFF)
    # Collision time (eq. 3.9, constant 3.21807) at the speed whose maximum overlap is δ*.
    v = math.sqrt(4 * k_h * delta**2.5 / (5 * m_ij))
    t_c = 3.218065459719043 * (m_ij / k_h) ** 0.4 * v**-0.2
    assert lim["contact_time"] == pytest.approx(t_c, rel=ROUND_OFF)
    # The Kuwabara–Kono dashpot only lowers it; the thesis's Δt = 1e-8 s for glass beads stays
    # far below (the limit at δ* = 0.3 r is 0.7 µs).
    damped = pair(GLASS, dt=1e-8, law="hertz", max_overlap_fraction=0.3).stability_limit()
    assert 25 * 1e-8 < damped["dt_max"] < lim["dt_max"]


def test_a_dt_far_above_the_limit_is_refused_at_set_up():
    lim = pair(dt=1e-8).stability_limit()
    with pytest.raises(ValueError) as info:
        pair(dt=1e-6)
    text = str(info.value)
    assert text.startswith("dt: = 1.0000e-06 s exceeds the stability limit")
    assert f"{lim['dt_max']:.4e} s" in text
    assert f"use dt <= {lim['suggested_dt']:.4e} s (t_c/50)" in text
    assert "allow_unstable_dt=True" in text
    sim = pair(dt=1e-8)
    with pytest.raises(ValueError, match="^dt: "):
        sim.dt = 1e-6
    assert sim.dt == 1e-8


def test_with_the_override_a_collision_stops_with_instability_not_nan():
    lim = pair(dt=1e-8).stability_limit()
    sim = pair(dt=5 * lim["dt_max"], allow_unstable_dt=True)
    with pytest.raises(InstabilityError) as info:
        sim.run(10_000)
    err = info.value
    assert 0 < err.step < 10_000
    assert sorted(err.particles) == [0, 1]
    assert err.suggested_dt == pytest.approx(lim["suggested_dt"], rel=ROUND_OFF)
    assert f"suggested dt <= {lim['suggested_dt']:.4e} s" in str(err)
    assert np.all(np.isfinite(sim.position)) and np.all(np.isfinite(sim.velocity))


def test_a_packing_run_with_a_far_too_large_dt_stops_with_instability():
    rng = np.random.default_rng(2)
    g = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = (g + 0.5) * 1.98 * R + rng.uniform(-1e-5, 1e-5, g.shape)  # 1 % overlaps
    kw = dict(radius=np.full(len(g), R), position=x, materials=[LINEAR_GLASS], box=[9.9 * R] * 3)
    dt_max = Simulation(dt=1e-9, **kw).stability_limit()["dt_max"]
    sim = Simulation(dt=10 * dt_max, allow_unstable_dt=True, **kw)
    with pytest.raises(InstabilityError) as info:
        sim.run(1000)
    assert len(info.value.particles) > 0 and info.value.suggested_dt is not None
    assert np.all(np.isfinite(sim.position))


def test_a_bonded_scene_blowing_up_is_caught_by_the_kinetic_energy_guard():
    """Without contacts there is no overlap test: the kinetic-energy guard is what stops it."""
    kw = dict(radius=[0.1, 0.1], position=[[0, 0, 0], [1.1, 0, 0]], mass=[1.0, 1.0],
              materials=[LINEAR_GLASS], law=None, units=SI,
              bonds=[Bond(0, 1, stiffness=1.0, rest_length=1.0)])
    dt_max = Simulation(dt=1e-3, **kw).stability_limit()["dt_max"]
    assert dt_max == pytest.approx(2.0 / math.sqrt(2.0), rel=ROUND_OFF)  # ω² = k/m_ij = 2
    with pytest.raises(ValueError, match="bond 0"):
        Simulation(dt=1.5, **kw)
    sim = Simulation(dt=10 * dt_max, allow_unstable_dt=True, **kw)
    with pytest.raises(InstabilityError, match="kinetic energy") as info:
        sim.run(100)
    assert info.value.step < 5
    assert np.all(np.isfinite(sim.position))


def test_a_huge_initial_overlap_stops_at_the_first_step():
    sim = pair(gap=-1.5 * R, speed=0.0, dt=1e-8)
    with pytest.raises(InstabilityError, match="overlap") as info:
        sim.run(10)
    assert info.value.step == 0 and sim.step == 0
    assert info.value.particles == [0, 1]
    # dt is already below t_c/50, so the report does not blame the time step nor suggest one.
    assert sim.dt <= sim.stability_limit()["suggested_dt"]
    assert "not the time step" in str(info.value)
    assert "raise max_overlap_fraction" in str(info.value)
    assert info.value.suggested_dt is None and "suggested dt" not in str(info.value)


def test_an_overlap_report_blames_the_time_step_only_above_the_suggested_one():
    suggested = pair(gap=-1.5 * R, speed=0.0, dt=1e-8).stability_limit()["suggested_dt"]
    sim = pair(gap=-1.5 * R, speed=0.0, dt=2 * suggested)
    with pytest.raises(InstabilityError, match="overlap") as info:
        sim.run(10)
    assert info.value.step == 0
    assert "not the time step" not in str(info.value)
    # the step may be the cause, or the scene: a smaller step does not shorten the overlaps of
    # a compression (docs/decisions.md), so both remedies are named
    assert "a shorter time step if the step caused it, or a larger max_overlap_fraction" in \
        str(info.value)
    assert f"suggested dt <= {suggested:.4e} s" in str(info.value)
    assert info.value.suggested_dt == pytest.approx(suggested, rel=ROUND_OFF)


def test_legitimate_runs_do_not_trip_the_guard():
    """A resolved head-on collision takes the kinetic energy to nearly zero and back (a dip of
    ~2000 steps at dt = t_c/4000), and a compressed packing released from rest gains all its
    kinetic energy from nothing: neither is a blow-up."""
    undamped = LINEAR_GLASS.replace(damping=0.0)
    t_c = pair(undamped, dt=1e-8).stability_limit()["contact_time"]
    sim = pair(undamped, gap=0.0, dt=t_c / 4000)
    sim.run(8000)
    # Undamped: the spheres leave with their approach speed (velocity Verlet, error O(dt²)).
    assert sim.velocity[0, 0] == pytest.approx(-1.0, rel=1e-4)
    rng = np.random.default_rng(3)
    g = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = (g + 0.5) * 1.98 * R + rng.uniform(-1e-5, 1e-5, g.shape)
    packing = Simulation(radius=np.full(len(g), R), position=x, materials=[LINEAR_GLASS],
                         box=[9.9 * R] * 3, dt=1e-8)
    packing.run(3000)
    assert packing.energies()["kinetic_translational"] > 0
