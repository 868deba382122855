//! Reliability guards: the time-step limit of the explicit integrators, and a kinetic-energy
//! blow-up detector that stops a run before it fills the state with infinities.
//!
//! # Time-step limit
//!
//! Every integrator here (velocity Verlet, its predicted-velocity variant, symplectic Euler) is
//! a leapfrog for x. On one damped linear oscillator ẍ = −ω² x − 2η v its amplification matrix
//! has determinant 1 − 2qηΔt and trace 2 − 2qηΔt − ω²Δt², where q = 1 when the dashpot sees the
//! mid-step velocity (velocity Verlet, symplectic Euler) and q = 2 when it sees the predicted
//! v(t + Δt) (`velocity_verlet_predicted`, whose prediction adds ½Δt F/m once more). The Jury
//! conditions give stability for
//!
//! ω² Δt² + 4 q η Δt < 4,  i.e.  Δt < Δt_max = 2 (sqrt(q²η² + ω²) − qη) / ω²,
//!
//! which is the classical ω Δt < 2 when η = 0 (Allen & Tildesley 1987; the thesis, §3.2.1, asks
//! for Δt ≪ t_c). The scene's limit is the smallest Δt_max over the interactions that can occur,
//! each with the lightest particles and smallest radii of its material pair
//! (m_ij = m_a m_b /(m_a + m_b)):
//!
//! - normal contact, linear law: ω² = k/m_ij, η = γ/(2 m_ij) (eq. 3.3);
//! - normal contact, Hertz law: the tangent stiffness ∂f/∂δ = (3/2) k_H δ^{1/2} and the dashpot
//!   γ_H δ^{1/2} (eq. 3.12) taken at the largest overlap a run accepts, δ* = f_max · min(r_a, r_b)
//!   with f_max = `max_overlap_fraction`: no accepted state is stiffer;
//! - tangential spring of a pair with μ_s > 0 (with μ_s = 0 it slides at once and exerts no
//!   force): k_t (or Mindlin's kt·sqrt(R_eff δ*)) acting on the tangential relative motion,
//!   whose effective mass for two solid spheres rolling with lever arm r is m_ij/3.5
//!   (1/m_t = 1/m_ij + r_a²/I_a + r_b²/I_b with I = 2/5 m r²), so ω² = 3.5 k_t/m_ij and
//!   η = 3.5 γ_t/(2 m_ij);
//! - bonded spring: ω² = k_b/m_ij, η = γ_b/(2 m_ij) (chapter 2), with a fixed end's mass infinite.
//!
//! Background damping γ_bg adds η = γ_bg/(2 m) with m the lighter particle (§3.2.5).
//!
//! This is the linear-stability limit of one interaction. It is necessary, not sufficient, for a
//! packing: a particle held by several contacts oscillates faster (a chain of springs reaches
//! ω_max = sqrt(2)·ω of one pair), and contacts opening and closing within a few steps pump energy.
//! A compressed simple-cubic lattice of 125 undamped spheres (1 % overlaps) still blows up at half
//! the pair limit, after 2267 steps. The limit is the line below which nothing can be trusted;
//! t_c/50, about 30 times below it, is the step to use.
//!
//! The suggested step is t_c/50 (§5.3.1), t_c the shortest half-period of these interactions: the
//! contact time π/sqrt(k/m_ij − η²) of eq. 3.4 (linear), the collision time of eq. 3.9 at the
//! impact speed whose maximum overlap is δ* (Hertz), π/ω for the tangential and bonded springs.
//!
//! # Kinetic-energy guard
//!
//! After each step the engine has E_n = Σ ½ m_i |v_i|² + ½ I_i |ω_i|² (velocities relative to the
//! affine field; the rotational part when the contact law has friction), summed in the closing
//! kick over fixed chunks of particles and then in chunk order, so the value does not depend on
//! the thread count. The run stops with
//! [`Error::Unstable`] at step n when E_n is not finite, or when
//!
//! E_n > [`JUMP_FACTOR`] · max(P_{n−1}, E_floor),
//!
//! where P is a running peak, P_n = max(E_n, [`PEAK_DECAY`] · P_{n−1}), and
//! E_floor = ½ M (ε r_min / Δt)² with M the total mass and ε = [`FLOOR_STEP_FRACTION`]: the
//! kinetic energy at which every particle would move ε of the smallest radius per step. Resolved
//! dynamics (Δt ≪ t_c) change E by a bounded factor per step (at most ≈ 4 when starting from
//! rest), so two orders of magnitude in one step over the recent peak is a blow-up: an unstable
//! mode of velocity Verlet grows E by |λ|² per step, |λ| ≈ ω²Δt² − 2 for ωΔt > 2 (×100 per step
//! from ωΔt ≈ 3.5, ×10⁸ at ωΔt = 100). The peak lets the energy dip (a head-on collision brings E
//! to nearly zero at maximum compression) without lowering the reference; the floor keeps
//! round-off-level motion of a packing at rest out of the test. The first step after construction
//! or any state edit only records E (the edit may have put energy into the scene at once).
//! Slower growth (ωΔt slightly above 2) is caught by the overlap limit, or here when E becomes
//! non-finite.

use crate::contact::{hertz, linear, NormalModel};
use crate::error::{Error, Result};
use crate::integrate::Integrator;
use crate::particles::Particles;
use crate::simulation::Simulation;

/// A step stops when its kinetic energy exceeds this multiple of the running reference.
pub const JUMP_FACTOR: f64 = 100.0;
/// Per-step decay of the running kinetic-energy peak.
pub const PEAK_DECAY: f64 = 0.99;
/// Below the kinetic energy at which every particle moves this fraction of the smallest radius
/// per step, the jump test is not applied.
pub const FLOOR_STEP_FRACTION: f64 = 1e-6;
/// Steps per contact time of the suggested Δt = t_c/50 (thesis §5.3.1).
pub const STEPS_PER_CONTACT: f64 = 50.0;
/// Particles named in an instability report.
const REPORTED: usize = 8;

/// The reason an overlap stopped a run: `worst` relative to the smaller radius, over the limit
/// `max_overlap_fraction`. When the step `dt` is already at or below the suggested t_c/50
/// (`suggested_dt`), the time step did not cause it and the report says what did: a scene
/// compressed past what its spheres can take (a frictional packing of radius ratio 3
/// compressed to ν = 0.82 overlaps its smallest spheres by more than half their radius,
/// `docs/results.md`), a collision faster than the Hertz limit was set for, or the initial
/// positions; it then suggests no other step. Above it, either may have: a step too long for
/// the contact, or the same scene (a smaller step does not shorten a compression's overlaps,
/// `docs/decisions.md`), so the report names both remedies. Returns the reason and the step to
/// suggest.
pub(crate) fn overlap_reason(
    worst: f64,
    max_overlap_fraction: f64,
    dt: f64,
    suggested_dt: Option<f64>,
) -> (String, Option<f64>) {
    let reached =
        format!("an overlap reached {worst:.3} of a radius (limit {max_overlap_fraction})");
    if suggested_dt.is_some_and(|s| dt <= s) {
        let reason = format!(
            "{reached} at dt <= t_c/50: the scene pressed the spheres together (box \
             deformation, impact or initial positions), not the time step; raise \
             max_overlap_fraction if that is meant"
        );
        (reason, None)
    } else {
        let reason = format!(
            "{reached}: a shorter time step if the step caused it, or a larger \
             max_overlap_fraction if the scene presses the spheres that deep"
        );
        (reason, suggested_dt)
    }
}

/// Largest stable Δt of a damped linear oscillator ẍ = −ω²x − 2ηv, with `q` = 1 (dashpot at the
/// mid-step velocity) or 2 (at the predicted end-of-step velocity): 2(sqrt(q²η² + ω²) − qη)/ω².
pub fn critical_time_step(omega: f64, eta: f64, q: f64) -> f64 {
    let z = q * eta;
    2.0 * ((z * z + omega * omega).sqrt() - z) / (omega * omega)
}

/// The weight q of the dashpots in the limit: 2 when they see the predicted velocity.
fn dashpot_weight(integrator: Integrator) -> f64 {
    match integrator {
        Integrator::VelocityVerletPredicted => 2.0,
        Integrator::VelocityVerlet | Integrator::SymplecticEuler => 1.0,
    }
}

/// The time-step limit of a scene and the step it suggests.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityLimit {
    /// Largest stable Δt [time].
    pub dt_max: f64,
    /// Shortest half-period t_c of the interactions [time].
    pub contact_time: f64,
    /// The interaction that sets `dt_max`, e.g. "normal contact of materials 0 and 1".
    pub limited_by: String,
}

impl StabilityLimit {
    /// t_c / 50.
    pub fn suggested_dt(&self) -> f64 {
        self.contact_time / STEPS_PER_CONTACT
    }

    fn consider(best: &mut Option<StabilityLimit>, dt_max: f64, t_c: f64, what: String) {
        if !(dt_max.is_finite() && t_c.is_finite()) {
            return;
        }
        match best {
            None => {
                *best = Some(StabilityLimit {
                    dt_max,
                    contact_time: t_c,
                    limited_by: what,
                })
            }
            Some(b) => {
                if dt_max < b.dt_max {
                    b.dt_max = dt_max;
                    b.limited_by = what;
                }
                b.contact_time = b.contact_time.min(t_c);
            }
        }
    }
}

/// Per material: the lightest mass and the smallest radius present.
fn extremes(p: &Particles, n_materials: usize) -> (Vec<f64>, Vec<f64>) {
    let mut lightest = vec![f64::INFINITY; n_materials];
    let mut smallest = vec![f64::INFINITY; n_materials];
    for i in 0..p.len() {
        let a = p.material[i] as usize;
        lightest[a] = lightest[a].min(p.mass[i]);
        smallest[a] = smallest[a].min(p.radius[i]);
    }
    (lightest, smallest)
}

impl Simulation {
    /// The time-step limit over contacts, tangential springs and bonds (module doc), or `None`
    /// when the scene has no interaction at all.
    pub fn stability_limit(&self) -> Option<StabilityLimit> {
        let q = dashpot_weight(self.params.integrator);
        let gamma_bg = self.params.background_damping;
        let mut best = None;
        if let Some(model) = self.model {
            let m = self.table.n_materials();
            let (lightest, smallest) = extremes(&self.particles, m);
            for a in 0..m {
                for b in a..m {
                    if !lightest[a].is_finite() || !lightest[b].is_finite() {
                        continue;
                    }
                    let pp = self.table.get(a as u32, b as u32);
                    let m_ij = lightest[a] * lightest[b] / (lightest[a] + lightest[b]);
                    let eta_bg = gamma_bg / (2.0 * lightest[a].min(lightest[b]));
                    let (ra, rb) = (smallest[a], smallest[b]);
                    let d_eff = 4.0 * ra * rb / (ra + rb);
                    let delta = self.params.max_overlap_fraction * ra.min(rb);
                    let (k_n, gamma_n, t_c) = match model.normal {
                        NormalModel::Linear => {
                            let t_c = linear::contact_time(pp.stiffness, pp.damping, m_ij)
                                .unwrap_or(std::f64::consts::PI * (m_ij / pp.stiffness).sqrt());
                            (pp.stiffness, pp.damping, t_c)
                        }
                        NormalModel::Hertz => {
                            let k_h = pp.stiffness * d_eff.sqrt();
                            let v = (4.0 * k_h * delta.powf(2.5) / (5.0 * m_ij)).sqrt();
                            let t_c = hertz::contact_time(k_h, m_ij, v);
                            (
                                1.5 * k_h * delta.sqrt(),
                                pp.damping * d_eff.sqrt() * delta.sqrt(),
                                t_c,
                            )
                        }
                    };
                    let omega = (k_n / m_ij).sqrt();
                    let eta = gamma_n / (2.0 * m_ij) + eta_bg;
                    StabilityLimit::consider(
                        &mut best,
                        critical_time_step(omega, eta, q),
                        t_c,
                        format!("normal contact of materials {a} and {b}"),
                    );
                    // With μ_s = 0 the spring exerts no force and cannot oscillate.
                    let k_t = model.tangential.sticking_stiffness(pp, delta, d_eff);
                    if k_t > 0.0 {
                        let omega = (3.5 * k_t / m_ij).sqrt();
                        let eta = 3.5 * pp.tangential_damping / (2.0 * m_ij) + eta_bg;
                        StabilityLimit::consider(
                            &mut best,
                            critical_time_step(omega, eta, q),
                            std::f64::consts::PI / omega,
                            format!("tangential spring of materials {a} and {b}"),
                        );
                    }
                }
            }
        }
        let p = &self.particles;
        for (k, bond) in self.bonds.iter().enumerate() {
            let (i, j) = (bond.i as usize, bond.j as usize);
            let inv = p.inv_mass[i] + p.inv_mass[j];
            if inv == 0.0 {
                continue;
            }
            let m_ij = 1.0 / inv;
            let m_light = if p.fixed[i] {
                p.mass[j]
            } else if p.fixed[j] {
                p.mass[i]
            } else {
                p.mass[i].min(p.mass[j])
            };
            let omega = (bond.stiffness / m_ij).sqrt();
            let eta = bond.damping / (2.0 * m_ij) + gamma_bg / (2.0 * m_light);
            StabilityLimit::consider(
                &mut best,
                critical_time_step(omega, eta, q),
                std::f64::consts::PI / omega,
                format!("bond {k} (particles {i} and {j})"),
            );
        }
        best
    }

    /// Applies the kinetic-energy test of the module doc to the energy after step `step`.
    pub(crate) fn check_kinetic(&mut self, energy: f64, step: u64) -> Result<()> {
        let floor = self.kinetic_guard.floor(self.params.dt);
        match self.kinetic_guard.observe(energy, floor) {
            None => Ok(()),
            Some(reason) => {
                self.sync_out();
                Err(Error::Unstable {
                    step,
                    reason,
                    particles: fastest(&self.particles, REPORTED),
                    suggested_dt: self.stability_limit().map(|l| l.suggested_dt()),
                })
            }
        }
    }
}

/// The `count` particles of largest kinetic energy (non-finite first), fastest first.
fn fastest(p: &Particles, count: usize) -> Vec<usize> {
    let e = |i: usize| {
        let k = p.mass[i] * p.velocity[i].norm_squared()
            + p.inertia[i] * p.angular_velocity[i].norm_squared();
        if k.is_finite() {
            k
        } else {
            f64::INFINITY
        }
    };
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| e(b).total_cmp(&e(a)).then(a.cmp(&b)));
    order.truncate(count);
    order
}

/// State of the kinetic-energy test: the running peak P and whether a step has been recorded
/// since the last reset.
#[derive(Debug, Clone)]
pub struct KineticGuard {
    peak: f64,
    armed: bool,
    /// ½ M r_min², so that E_floor = mass_r2 · (ε/Δt)².
    half_mass_r2: f64,
}

impl KineticGuard {
    /// A guard for these particles (their masses and radii never change).
    pub fn new(p: &Particles) -> Self {
        let mass: f64 = p.mass.iter().sum();
        let r_min = p.radius.iter().cloned().fold(f64::INFINITY, f64::min);
        KineticGuard {
            peak: 0.0,
            armed: false,
            half_mass_r2: 0.5 * mass * r_min * r_min,
        }
    }

    /// Forgets the history: the next step only records its energy.
    pub fn reset(&mut self) {
        self.peak = 0.0;
        self.armed = false;
    }

    /// E_floor = ½ M (ε r_min/Δt)².
    pub fn floor(&self, dt: f64) -> f64 {
        let s = FLOOR_STEP_FRACTION / dt;
        self.half_mass_r2 * s * s
    }

    /// Records the energy of a step; returns why the run must stop, if it must.
    pub fn observe(&mut self, energy: f64, floor: f64) -> Option<String> {
        if !energy.is_finite() {
            return Some(format!("the kinetic energy became {energy}"));
        }
        let reference = self.peak.max(floor);
        if self.armed && energy > JUMP_FACTOR * reference {
            let over = if self.peak >= floor {
                "its recent peak"
            } else {
                "the floor of the test"
            };
            return Some(format!(
                "the kinetic energy grew in one step to {:.3e} times {over} (limit {JUMP_FACTOR})",
                energy / reference
            ));
        }
        self.peak = energy.max(PEAK_DECAY * self.peak);
        self.armed = true;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bonds::Bond;
    use crate::contact::PairTable;
    use crate::math::Vec3;
    use crate::particles::ParticlesInit;
    use crate::periodic_box::Boundary;
    use crate::simulation::StepParams;

    #[test]
    fn an_overlap_report_names_the_step_only_where_it_may_be_the_cause() {
        let (above, suggested) = overlap_reason(0.51, 0.5, 2.0, Some(1.0));
        assert_eq!(suggested, Some(1.0));
        assert!(above.starts_with("an overlap reached 0.510 of a radius (limit 0.5): "));
        assert!(above.contains("a shorter time step") && above.contains("max_overlap_fraction"));
        let (resolved, suggested) = overlap_reason(0.51, 0.5, 1.0, Some(1.0));
        assert_eq!(suggested, None);
        assert!(resolved.contains("not the time step") && !resolved.contains("shorter"));
    }

    /// Two unit masses joined by a spring k = 1 of zero rest length (ω² = k/m_ij = 2), 0.1 apart
    /// along x: f = −k l − γ (v_i − v_j), a linear oscillator at any amplitude.
    fn bonded_pair(dt: f64, integrator: Integrator, damping: f64) -> Simulation {
        let init = ParticlesInit {
            position: vec![Vec3::zeros(), Vec3::new(0.1, 0.0, 0.0)],
            velocity: vec![Vec3::zeros(); 2],
            angular_velocity: vec![Vec3::zeros(); 2],
            radius: vec![0.1; 2],
            mass: vec![1.0; 2],
            material: vec![0; 2],
            fixed: vec![false; 2],
        };
        let bond = Bond {
            i: 0,
            j: 1,
            stiffness: 1.0,
            rest_length: 0.0,
            damping,
        };
        let unit = crate::contact::PairParams {
            stiffness: 1.0,
            ..Default::default()
        };
        let table = PairTable::new(1, vec![unit]).unwrap();
        let params = StepParams {
            dt,
            integrator,
            ..Default::default()
        };
        Simulation::new(init, Boundary::Open, table, None, vec![bond], params).unwrap()
    }

    #[test]
    fn the_damped_limit_reduces_to_omega_dt_2_without_damping() {
        assert_eq!(critical_time_step(3.0, 0.0, 1.0), 2.0 / 3.0);
        // ω²Δt² + 4qηΔt = 4 holds at the limit.
        for (w, eta, q) in [(2.0, 0.3, 1.0), (1.0, 5.0, 2.0), (7.0, 0.01, 2.0)] {
            let dt = critical_time_step(w, eta, q);
            let lhs = w * w * dt * dt + 4.0 * q * eta * dt;
            assert!((lhs - 4.0).abs() < 1e-12, "{lhs}");
        }
    }

    /// The limit is sharp for the engine's own integrators: 2 % below it the oscillation of a
    /// bonded pair does not grow in 20 000 steps; 2 % above it the guard stops the run (the unstable mode grows by
    /// |λ|² ≥ 1.2 per step, so E overflows within a few thousand steps at most).
    #[test]
    fn a_bonded_pair_is_stable_just_below_the_limit_and_stops_just_above() {
        for integrator in [
            Integrator::VelocityVerlet,
            Integrator::VelocityVerletPredicted,
            Integrator::SymplecticEuler,
        ] {
            for damping in [0.0, 0.3] {
                let probe = bonded_pair(1e-3, integrator, damping);
                let limit = probe.stability_limit().unwrap();
                let expected = critical_time_step(
                    2f64.sqrt(),
                    damping / (2.0 * 0.5),
                    dashpot_weight(integrator),
                );
                assert!((limit.dt_max - expected).abs() < 1e-15 * expected);

                let mut stable = bonded_pair(0.98 * limit.dt_max, integrator, damping);
                let amplitude = |sim: &mut Simulation, steps: usize| {
                    let mut a: f64 = 0.0;
                    for _ in 0..steps {
                        sim.run(1).unwrap();
                        let p = &sim.particles.position;
                        a = a.max((p[1][0] - p[0][0]).abs());
                    }
                    a
                };
                let early = amplitude(&mut stable, 1000);
                stable.run(18_000).unwrap();
                let late = amplitude(&mut stable, 1000);
                // The sampled maximum of a bounded oscillation varies by O(1e-6) between windows;
                // an unstable mode would have grown by many orders of magnitude.
                assert!(
                    late <= 1.01 * early,
                    "{integrator:?} {damping}: {early} {late}"
                );

                let mut unstable = bonded_pair(1.02 * limit.dt_max, integrator, damping);
                match unstable.run(20_000) {
                    Err(Error::Unstable {
                        particles,
                        suggested_dt,
                        ..
                    }) => {
                        assert_eq!(particles.len(), 2);
                        assert_eq!(suggested_dt, Some(limit.suggested_dt()));
                    }
                    other => panic!("{integrator:?} {damping}: {other:?}"),
                }
            }
        }
    }

    #[test]
    fn the_guard_lets_energy_dip_and_recover_but_not_jump() {
        let mut g = KineticGuard {
            peak: 0.0,
            armed: false,
            half_mass_r2: 0.0,
        };
        // From rest: the first step is recorded, later ones may grow by ×4.
        assert!(g.observe(1e-9, 0.0).is_none());
        assert!(g.observe(4e-9, 0.0).is_none());
        assert!(g.observe(1.0, 0.0).is_some());
        // A collision takes the energy to nearly zero and back.
        g.reset();
        for e in [1.0, 0.5, 1e-6, 1e-12, 1e-6, 0.5, 1.0] {
            assert!(g.observe(e, 0.0).is_none(), "{e}");
        }
        // Below the floor nothing trips; above 100× the floor it does.
        g.reset();
        assert!(g.observe(0.0, 1.0).is_none());
        assert!(g.observe(50.0, 1.0).is_none());
        g.reset();
        assert!(g.observe(0.0, 1.0).is_none());
        assert!(g.observe(101.0, 1.0).is_some());
        assert!(g.observe(f64::NAN, 1.0).is_some());
    }
}
