//! FIRE, the Fast Inertial Relaxation Engine (Bitzek, Koskinen, Gähler, Moseler & Gumbsch,
//! PRL 97, 170201, 2006), in the "FIRE 2.0" form of Guénolé et al. (Comput. Mater. Sci. 175,
//! 109584, 2020): a minimiser that runs damped-free dynamics and steers the velocity towards the
//! force, speeding up while the power P = F·v + T·ω stays positive and stopping dead when it
//! turns negative. It brings a packing to mechanical equilibrium (the relaxed states of thesis
//! §5.3.2) in far fewer force evaluations than background damping does.
//!
//! One iteration, with the box held fixed:
//!
//! ```text
//! P = Σ F·v + T·ω
//! P > 0: after N_delay such steps in a row, Δt ← min(f_inc Δt, Δt_max), α ← f_α α
//! P ≤ 0: (unless still within the first N_delay steps) Δt ← max(f_dec Δt, Δt_min), α ← α_start;
//!        x ← x − ½Δt v (half step back), v ← 0, ω ← 0
//! v ← v + Δt F/m,  ω ← ω + Δt T/I                       (semi-implicit Euler)
//! if P > 0: v ← (1−α) v + α |v| F/|F|,  ω ← (1−α) ω + α |ω| T/|T|
//! x ← x + Δt v,  θ ← θ + Δt ω                           (no particle moves more than d_max)
//! forces at the new positions
//! ```
//!
//! The per-particle work is three passes: one reduction for P, the norms of the mixing (after
//! the kick the step would make if P > 0, whose Δt is known beforehand) and the criterion's
//! largest force below; one pass per kind of velocity for the step back, the kick and the
//! mixing (`Kick`); the drift.
//!
//! Defaults are those of FIRE 2.0 (N_delay = 20, f_inc = 1.1, f_dec = 0.5, α_start = 0.25,
//! f_α = 0.99, Δt_max = 10 Δt, Δt_min = 0.02 Δt, with Δt the simulation's time step).
//!
//! Forces during the minimisation are the elastic ones: dashpots and background damping see a
//! zero velocity, so the minimum is that of the contact network alone. Tangential springs advance
//! by the tangential displacement of each contact point between two force evaluations (the half
//! step back included), so that with friction the minimiser follows the incremental law of the
//! dynamics. Velocities are zero on return; the simulated time does not advance.
//!
//! Convergence criterion: the largest unbalanced force on a mobile particle (torques counted as
//! |T_i|/r_i) relative to the mean contact force,
//!
//! ```text
//! c = max_i max(|F_i|, |T_i|/r_i) / ⟨|f_c|⟩  <  ftol,
//! ```
//!
//! a dimensionless number independent of units, pressure and size. The ratio of kinetic to
//! elastic energy at the end is reported beside it.

use std::sync::Arc;

use rayon::prelude::*;

use crate::error::{invalid, positive, Result};
use crate::math::{Mat3, Vec3};
use crate::measure;
use crate::particles::Particles;
use crate::periodic_box::Boundary;
use crate::reduce;
use crate::simulation::{Keep, Simulation};

/// Smallest run of particles a thread takes in the per-particle updates.
const MIN_LEN: usize = 1024;

/// Parameters of [`Simulation::minimize_fire`].
#[derive(Debug, Clone, PartialEq)]
pub struct FireParams {
    /// Tolerance of the criterion c (module doc) [dimensionless].
    pub ftol: f64,
    /// Largest number of iterations (force evaluations).
    pub max_steps: u64,
    /// Δt_max / Δt.
    pub dt_max_factor: f64,
    /// Δt_min / Δt.
    pub dt_min_factor: f64,
    /// Positive-power steps before Δt may grow, and length of the initial delay.
    pub n_delay: u64,
    pub f_inc: f64,
    pub f_dec: f64,
    pub alpha_start: f64,
    pub f_alpha: f64,
    /// Largest displacement of a particle in one iteration, relative to the smallest radius.
    pub max_move_fraction: f64,
}

impl Default for FireParams {
    fn default() -> Self {
        FireParams {
            ftol: 1e-6,
            max_steps: 1_000_000,
            dt_max_factor: 10.0,
            dt_min_factor: 0.02,
            n_delay: 20,
            f_inc: 1.1,
            f_dec: 0.5,
            alpha_start: 0.25,
            f_alpha: 0.99,
            max_move_fraction: 0.05,
        }
    }
}

impl FireParams {
    fn validate(&self) -> Result<()> {
        positive("ftol", self.ftol)?;
        positive("dt_max_factor", self.dt_max_factor)?;
        positive("dt_min_factor", self.dt_min_factor)?;
        if self.dt_min_factor > self.dt_max_factor {
            return Err(invalid(
                "dt_min_factor",
                format!(
                    "= {} must not exceed dt_max_factor = {}",
                    self.dt_min_factor, self.dt_max_factor
                ),
            ));
        }
        if !(self.f_inc > 1.0 && self.f_inc.is_finite()) {
            return Err(invalid("f_inc", format!("= {} must be > 1", self.f_inc)));
        }
        for (name, v) in [
            ("f_dec", self.f_dec),
            ("alpha_start", self.alpha_start),
            ("f_alpha", self.f_alpha),
        ] {
            if !(v > 0.0 && v < 1.0) {
                return Err(invalid(name, format!("= {v} must lie in (0, 1)")));
            }
        }
        positive("max_move_fraction", self.max_move_fraction)
    }
}

/// The unbalanced force of a state (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residual {
    /// c = max_i max(|F_i|, |T_i|/r_i) / ⟨|f_c|⟩ (0 when nothing is in contact and no force acts).
    pub criterion: f64,
    /// max_i max(|F_i|, |T_i|/r_i) over mobile particles [force].
    pub max_force: f64,
    /// Mean |f_c| over the contacts [force].
    pub mean_contact_force: f64,
    /// Number of contacts.
    pub contacts: usize,
}

/// What a minimisation did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FireReport {
    /// Iterations (force evaluations) done.
    pub steps: u64,
    /// Whether the criterion fell below `ftol`.
    pub converged: bool,
    /// The unbalanced force at the end.
    pub residual: Residual,
    /// Kinetic energy of the minimiser's last velocities over the elastic energy.
    pub energy_ratio: f64,
}

/// The unbalanced force on particle i: |F|, or the larger of |F| and |τ|/r when it turns; 0
/// for a fixed particle.
#[inline]
fn unbalanced(p: &Particles, rotation: bool, i: usize) -> f64 {
    if p.fixed[i] {
        return 0.0;
    }
    let f = p.force[i].norm();
    if rotation {
        f.max(p.torque[i].norm() / p.radius[i])
    } else {
        f
    }
}

impl Simulation {
    /// The unbalanced force of the current forces (which must be the elastic ones).
    fn residual_of_current_forces(&self) -> Residual {
        let p = &self.particles;
        let rotation = self.model.is_some_and(|m| m.has_friction());
        let max_force = reduce::max(p.len(), |i| unbalanced(p, rotation, i));
        self.residual_with(max_force)
    }

    /// The residual whose largest unbalanced force (or torque over radius) is `max_force`, with
    /// the mean contact force of the last evaluation.
    fn residual_with(&self, max_force: f64) -> Residual {
        let [total, count] = match self.contact_sum {
            Some((total, count)) => [total, count as f64],
            None => {
                let c = &self.contacts;
                reduce::sums(c.len(), |k| {
                    if c[k].force.overlap > 0.0 {
                        [c[k].force.force.norm(), 1.0]
                    } else {
                        [0.0, 0.0]
                    }
                })
            }
        };
        let mean = if count > 0.0 { total / count } else { 0.0 };
        let criterion = if max_force == 0.0 {
            0.0
        } else if mean > 0.0 {
            max_force / mean
        } else {
            f64::INFINITY
        };
        Residual {
            criterion,
            max_force,
            mean_contact_force: mean,
            contacts: count as usize,
        }
    }

    /// Evaluates the elastic forces (dashpots and background damping at zero velocity, springs
    /// not advanced) at the current positions, leaving the result in `force`, `torque` and the
    /// recorded contacts.
    fn evaluate_elastic_forces(&mut self) -> Result<()> {
        self.evaluate_particles(false, true, Keep::Contacts)
    }

    /// The unbalanced force of the current state, computed from its elastic forces. Nothing of
    /// the state changes (the forces a dynamic run holds are put back), so it can be called
    /// between chunks of a damped run without altering the run.
    pub fn static_residual(&mut self) -> Result<Residual> {
        let saved = (
            self.particles.force.clone(),
            self.particles.torque.clone(),
            self.contacts.clone(),
            self.work.springs.clone(),
            self.forces_valid,
            self.slip_pending,
        );
        self.slip_pending = false;
        let out = self
            .evaluate_elastic_forces()
            .map(|()| self.residual_of_current_forces());
        let (f, t, contacts, s, valid, slip) = saved;
        self.particles.force = f;
        self.particles.torque = t;
        self.sync_in();
        self.contacts = contacts;
        self.work.springs = s;
        self.forces_valid = valid;
        self.slip_pending = slip;
        out
    }

    /// Minimises with FIRE (module doc) at fixed box until the criterion falls below
    /// `params.ftol` or `params.max_steps` iterations are done. Velocities are zero on return.
    pub fn minimize_fire(&mut self, params: &FireParams) -> Result<FireReport> {
        params.validate()?;
        let saved_gradient = match &mut self.boundary {
            Boundary::Periodic(b) => {
                let l = *b.velocity_gradient();
                b.set_velocity_gradient(Mat3::zeros())?;
                Some(l)
            }
            Boundary::Open => None,
        };
        let saved_velocity = self.particles.velocity.clone();
        // Every loop and reduction in the simulation's pool: a one-thread simulation then runs
        // them on the calling thread instead of handing each to rayon's global pool.
        let pool = Arc::clone(&self.pool);
        let out = pool.install(|| self.fire_loop(params));
        if let (Some(l), Boundary::Periodic(b)) = (saved_gradient, &mut self.boundary) {
            b.set_velocity_gradient(l)?;
        }
        let p = &mut self.particles;
        for (i, saved) in saved_velocity.into_iter().enumerate() {
            p.velocity[i] = if p.fixed[i] { saved } else { Vec3::zeros() };
            p.angular_velocity[i] = Vec3::zeros();
        }
        self.slip_pending = false;
        // A state edit as far as the blow-up guard of the dynamics is concerned.
        self.kinetic_guard.reset();
        // The forces held are those of the final positions at zero velocity; with a fixed
        // particle moving they are stale.
        let any_fixed_moving = (0..p.len()).any(|i| p.fixed[i] && p.velocity[i] != Vec3::zeros());
        self.forces_valid = out.is_ok() && !any_fixed_moving;
        self.sync_in();
        out
    }

    fn fire_loop(&mut self, fp: &FireParams) -> Result<FireReport> {
        let n = self.particles.len();
        let rotation = self.model.is_some_and(|m| m.has_friction());
        let dt0 = self.params.dt;
        let (dt_max, dt_min) = (fp.dt_max_factor * dt0, fp.dt_min_factor * dt0);
        let r_min = self
            .particles
            .radius
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        let d_max = fp.max_move_fraction * r_min;
        let pool = Arc::clone(&self.pool);
        let mut v = vec![Vec3::zeros(); n];
        let mut w = vec![Vec3::zeros(); n];
        // Motion since the last force evaluation (translation, rotation vector).
        let mut moved = vec![Vec3::zeros(); n];
        let mut turned = vec![Vec3::zeros(); n];

        self.particles
            .velocity
            .iter_mut()
            .for_each(|x| *x = Vec3::zeros());
        self.particles
            .angular_velocity
            .iter_mut()
            .for_each(|x| *x = Vec3::zeros());
        self.slip_pending = false;
        // The iterations keep only the sums of the criterion; the state they end in is
        // evaluated again with records.
        self.evaluate_particles(false, true, Keep::ContactSum)
            .or_else(|e| self.record_last_evaluation().and(Err(e)))?;

        let (mut dt, mut alpha) = (dt0, fp.alpha_start);
        let mut since_negative: u64 = 0;
        let mut steps = 0;
        loop {
            let p = &self.particles;
            let mobile = |i: usize| !p.fixed[i];
            let (im, ii) = (&p.inv_mass, &p.inv_inertia);
            // The time step should the power be positive, for the norms after its kick.
            let dt_up = if since_negative + 1 > fp.n_delay {
                (dt * fp.f_inc).min(dt_max)
            } else {
                dt
            };
            // One pass for the power F·v (+ τ·ω), the norms the mixing needs after a kick by
            // dt_up, and the criterion's largest unbalanced force.
            let ([power, vv, ff, ww, tt], max_force) = reduce::sums_and_max(n, |i| {
                let top = unbalanced(p, rotation, i);
                if !mobile(i) {
                    return ([0.0; 5], top);
                }
                let mut s = p.force[i].dot(&v[i]);
                let kicked = v[i] + p.force[i] * (dt_up * im[i]);
                let (w2, t2) = if rotation {
                    s += p.torque[i].dot(&w[i]);
                    let turned = w[i] + p.torque[i] * (dt_up * ii[i]);
                    (turned.norm_squared(), p.torque[i].norm_squared())
                } else {
                    (0.0, 0.0)
                };
                let norms = [s, kicked.norm_squared(), p.force[i].norm_squared(), w2, t2];
                (norms, top)
            });
            // (A criterion that is NaN stops the loop too.)
            let go_on = self.residual_with(max_force).criterion >= fp.ftol && steps < fp.max_steps;
            if !go_on {
                break;
            }
            let positive = power > 0.0;
            if positive {
                since_negative += 1;
                if since_negative > fp.n_delay {
                    dt = dt_up;
                    alpha *= fp.f_alpha;
                }
            } else {
                since_negative = 0;
                if steps >= fp.n_delay {
                    dt = (dt * fp.f_dec).max(dt_min);
                    alpha = fp.alpha_start;
                }
            }
            // Mixing factors (after a positive power, where |F| > 0).
            let mixing =
                |xx: f64, gg: f64| (positive && gg > 0.0).then(|| alpha * (xx / gg).sqrt());
            let (mix_v, mix_w) = (mixing(vv, ff), mixing(ww, tt));
            let kick = Kick {
                positive,
                dt,
                alpha,
            };
            let v_top = pool.install(|| {
                let top = kick.apply(&mut v, &mut moved, &p.force, im, &p.fixed, mix_v);
                if rotation {
                    kick.apply(&mut w, &mut turned, &p.torque, ii, &p.fixed, mix_w);
                }
                top
            });
            let step_dt = if v_top * dt > d_max {
                d_max / v_top
            } else {
                dt
            };
            let p = &mut self.particles;
            pool.install(|| {
                p.position
                    .par_iter_mut()
                    .zip(moved.par_iter_mut())
                    .zip(v.par_iter())
                    .with_min_len(MIN_LEN)
                    .for_each(|((x, m), vi)| {
                        // The half step back (if any) and this step's drift.
                        *m += *vi * step_dt;
                        *x += *m;
                    });
                if rotation {
                    turned
                        .par_iter_mut()
                        .zip(w.par_iter())
                        .with_min_len(MIN_LEN)
                        .for_each(|(t, wi)| *t += *wi * step_dt);
                }
            });
            self.evaluate_after_move(&moved, &turned, rotation)
                .or_else(|e| self.record_last_evaluation().and(Err(e)))?;
            steps += 1;
        }
        self.record_last_evaluation()?;
        let residual = self.residual_of_current_forces();
        let p = &self.particles;
        let kinetic = reduce::sum(n, |i| {
            if p.fixed[i] {
                0.0
            } else {
                0.5 * p.mass[i] * v[i].norm_squared() + 0.5 * p.inertia[i] * w[i].norm_squared()
            }
        });
        let e = measure::energies(self);
        let elastic = e.elastic_normal + e.elastic_tangential + e.bonded;
        Ok(FireReport {
            steps,
            converged: residual.criterion < fp.ftol,
            residual,
            energy_ratio: if elastic > 0.0 {
                kinetic / elastic
            } else {
                0.0
            },
        })
    }

    /// Rebuilds the neighbour list if needed and evaluates the elastic forces, with the springs
    /// advanced by the motion `moved`, `turned` since the last evaluation (the next
    /// [`Kick::apply`] starts them again from zero).
    fn evaluate_after_move(
        &mut self,
        moved: &[Vec3],
        turned: &[Vec3],
        rotation: bool,
    ) -> Result<()> {
        if rotation {
            // The force pass increments a spring by v_t Δt: hand it the motion as a velocity.
            let inv = 1.0 / self.params.dt;
            let p = &mut self.particles;
            p.velocity
                .iter_mut()
                .zip(moved.iter())
                .for_each(|(x, m)| *x = m * inv);
            p.angular_velocity
                .iter_mut()
                .zip(turned.iter())
                .for_each(|(x, t)| *x = t * inv);
            self.slip_pending = true;
        }
        // The neighbour list follows the motion; the dashpots see zero velocities.
        self.evaluate_particles(true, true, Keep::ContactSum)
    }
}

/// One FIRE velocity update (Bitzek et al. 2006) of translations or rotations, as one pass:
/// after a power P ≤ 0 the half step back −½Δt v (kept in the motion since the last
/// evaluation) and v = 0; then the semi-implicit Euler kick v += Δt F/m; after P > 0 the mixing
/// v = (1 − α) v + α |v|/|F| F of the mobile particles.
#[derive(Clone, Copy)]
struct Kick {
    positive: bool,
    /// Δt [s].
    dt: f64,
    alpha: f64,
}

impl Kick {
    /// Updates the velocities `v` from the forces `g` (inverse masses `inv_mass`), restarts
    /// `moved` (zero, or the half step back), mixes with `mix` = α |v|/|F| when given; returns
    /// the largest |v|.
    fn apply(
        self,
        v: &mut [Vec3],
        moved: &mut [Vec3],
        g: &[Vec3],
        inv_mass: &[f64],
        fixed: &[bool],
        mix: Option<f64>,
    ) -> f64 {
        let back = -0.5 * self.dt;
        v.par_iter_mut()
            .zip(moved.par_iter_mut())
            .enumerate()
            .with_min_len(MIN_LEN)
            .map(|(i, (vi, m))| {
                *m = Vec3::zeros();
                if !self.positive {
                    *m += *vi * back;
                    *vi = Vec3::zeros();
                }
                *vi += g[i] * (self.dt * inv_mass[i]);
                if let (Some(s), false) = (mix, fixed[i]) {
                    *vi = *vi * (1.0 - self.alpha) + g[i] * s;
                }
                vi.norm()
            })
            .reduce(|| 0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{
        Attraction, ContactModel, NormalModel, PairParams, PairTable, TangentialModel,
    };
    use crate::particles::ParticlesInit;
    use crate::periodic_box::PeriodicBox;
    use crate::simulation::StepParams;

    /// A chain of three spheres in a periodic box along x, squeezed: the middle one is pushed
    /// off its equilibrium. With linear springs the minimum is the evenly spaced chain.
    fn chain(offset: f64, threads: usize) -> Simulation {
        let lx = 5.7;
        let init = ParticlesInit {
            position: vec![
                Vec3::new(0.5, 3.0, 3.0),
                Vec3::new(0.5 + lx / 3.0 + offset, 3.0, 3.0),
                Vec3::new(0.5 + 2.0 * lx / 3.0, 3.0, 3.0),
            ],
            velocity: vec![Vec3::zeros(); 3],
            angular_velocity: vec![Vec3::zeros(); 3],
            radius: vec![1.0; 3],
            mass: vec![1.0; 3],
            material: vec![0; 3],
            fixed: vec![false; 3],
        };
        let table = PairTable::single(PairParams {
            stiffness: 100.0,
            damping: 1.0,
            ..Default::default()
        })
        .unwrap();
        let model = ContactModel {
            normal: NormalModel::Linear,
            tangential: TangentialModel::Frictionless,
            attraction: Attraction::Allowed,
        };
        let boundary = Boundary::Periodic(PeriodicBox::cuboid(lx, 6.0, 6.0).unwrap());
        let params = StepParams {
            dt: 0.01,
            skin: 0.1,
            threads,
            ..Default::default()
        };
        Simulation::new(init, boundary, table, Some(model), vec![], params).unwrap()
    }

    /// 216 overlapping spheres of two sizes on a jittered lattice in a periodic cube, with a
    /// frictional linear law, moving (so that an evaluation advances the springs).
    fn jammed_frictional() -> Simulation {
        let mut seed: u64 = 11;
        let mut u = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (m, a) = (6, 1.9);
        let mut init = ParticlesInit::default();
        for k in 0..m * m * m {
            let c = Vec3::new((k % m) as f64, ((k / m) % m) as f64, (k / (m * m)) as f64);
            init.position
                .push((c + Vec3::repeat(0.5)) * a + Vec3::new(u(), u(), u()) * 0.1);
            init.velocity.push(Vec3::new(u(), u(), u()) * 0.05);
            init.angular_velocity.push(Vec3::new(u(), u(), u()) * 0.05);
            init.radius.push(0.95 + 0.2 * u());
            init.mass.push(1.0);
            init.material.push(0);
            init.fixed.push(false);
        }
        let table = PairTable::single(PairParams {
            stiffness: 100.0,
            damping: 1.0,
            tangential_stiffness: 80.0,
            tangential_damping: 0.5,
            friction_static: 0.3,
            friction_dynamic: 0.3,
        })
        .unwrap();
        let model = ContactModel {
            normal: NormalModel::Linear,
            tangential: TangentialModel::Linear,
            attraction: Attraction::Allowed,
        };
        let edge = m as f64 * a;
        let boundary = Boundary::Periodic(PeriodicBox::cuboid(edge, edge, edge).unwrap());
        let params = StepParams {
            dt: 0.01,
            skin: 0.2,
            ..Default::default()
        };
        let mut sim = Simulation::new(init, boundary, table, Some(model), vec![], params).unwrap();
        sim.run(20).unwrap();
        sim
    }

    fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
        v.iter()
            .map(|x| [x[0].to_bits(), x[1].to_bits(), x[2].to_bits()])
            .collect()
    }

    /// Forces, torques and springs, bit for bit, and the records.
    type Outcome = (Vec<[u64; 3]>, Vec<[u64; 3]>, Vec<[u64; 3]>, String);

    /// What an evaluation produced.
    fn outcome(sim: &Simulation) -> Outcome {
        let p = &sim.particles;
        let records = format!("{:?}", sim.contacts);
        (
            bits(&p.force),
            bits(&p.torque),
            bits(&sim.work.springs),
            records,
        )
    }

    /// The iterations keep only the contact sums; repeated with records, the last evaluation
    /// must give what a recording evaluation of the same state gives, bit for bit, and its
    /// sums must be those of the records.
    #[test]
    fn the_last_evaluation_repeated_with_records_is_a_recording_evaluation() {
        let mut sim = jammed_frictional();
        let mut reference = jammed_frictional();
        for s in [&mut sim, &mut reference] {
            s.slip_pending = true;
        }
        sim.evaluate_particles(true, true, Keep::ContactSum)
            .unwrap();
        let (total, count) = sim.contact_sum.expect("sums kept");
        assert!(sim.contacts.is_empty(), "no records of an earlier state");
        let summed = outcome(&sim);
        sim.record_last_evaluation().unwrap();
        reference
            .evaluate_particles(true, true, Keep::Contacts)
            .unwrap();
        let recorded = outcome(&sim);
        assert_eq!(recorded, outcome(&reference));
        assert_eq!(
            (&recorded.0, &recorded.1, &recorded.2),
            (&summed.0, &summed.1, &summed.2)
        );
        assert!(sim.contact_sum.is_none());
        let touching: Vec<_> = sim
            .contacts
            .iter()
            .filter(|c| c.force.overlap > 0.0)
            .collect();
        assert!(
            touching.len() > 200,
            "a jammed scene ({} contacts)",
            touching.len()
        );
        assert_eq!(count as usize, touching.len());
        let from_records: f64 = touching.iter().map(|c| c.force.force.norm()).sum();
        assert!((total - from_records).abs() <= 1e-12 * from_records);
        // Nothing is left to repeat.
        let before = outcome(&sim);
        sim.record_last_evaluation().unwrap();
        assert_eq!(outcome(&sim), before);
    }

    #[test]
    fn fire_finds_the_evenly_spaced_chain() {
        let mut sim = chain(0.2, 1);
        let r = sim
            .minimize_fire(&FireParams {
                ftol: 1e-10,
                ..Default::default()
            })
            .unwrap();
        assert!(r.converged, "{r:?}");
        let x: Vec<f64> = sim.particles.position.iter().map(|p| p[0]).collect();
        let gap = |a: f64, b: f64| (b - a).rem_euclid(5.7);
        // Forces balance to ftol·⟨f⟩, so each gap is right to ftol·f/k ≈ 1e-10·0.1: 1e-9 is safe.
        for (a, b) in [(x[0], x[1]), (x[1], x[2]), (x[2], x[0])] {
            assert!((gap(a, b) - 1.9).abs() < 1e-9, "gap {}", gap(a, b));
        }
        assert!(sim.particles.velocity.iter().all(|v| *v == Vec3::zeros()));
        assert!(sim.static_residual().unwrap().criterion < 1e-10);
    }

    #[test]
    fn fire_gives_the_same_bits_on_one_and_two_threads() {
        let run = |threads| {
            let mut sim = chain(0.3, threads);
            let r = sim.minimize_fire(&FireParams::default()).unwrap();
            (r.steps, sim.particles.position.clone())
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn static_residual_leaves_the_state_alone() {
        let mut sim = chain(0.05, 1);
        sim.run(3).unwrap();
        let before = sim.export_state();
        let r = sim.static_residual().unwrap();
        assert!(r.criterion > 0.0 && r.contacts == 3);
        assert_eq!(sim.export_state(), before);
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let mut sim = chain(0.0, 1);
        let err = sim
            .minimize_fire(&FireParams {
                f_dec: 1.5,
                ..Default::default()
            })
            .unwrap_err();
        assert!(err.to_string().starts_with("f_dec"), "{err}");
    }
}
