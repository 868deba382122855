//! Time integrators. Every scheme is built from the same two primitives, a kick
//! (v += Δt·F/m, ω += Δt·T/I) and a drift (x ← M x + Δt v with M = I + L Δt the affine map of a
//! deforming box).
//!
//! - [`Integrator::VelocityVerlet`] (default): kick ½ → drift → forces → kick ½. Second order for
//!   position-dependent forces. Dashpots see the mid-step velocity v(t + Δt/2), which makes damped
//!   contacts first order in Δt (measured in `tests/two_sphere_collision.rs`).
//! - [`Integrator::VelocityVerletPredicted`]: the same, but the dashpots and background damping
//!   see v(t + Δt) predicted as v(t + Δt/2) + ½Δt F(t)/m; the springs still advance with the
//!   mid-step velocity. This restores second order for damped contacts at the cost of one extra
//!   pass over the particles.
//! - [`Integrator::SymplecticEuler`]: forces → kick → drift. First order, one force evaluation
//!   per step like the others; kept to chart speed against accuracy.

use rayon::prelude::*;

use crate::error::{invalid, Result};
use crate::forces::Mirrors;
use crate::math::{Mat3, Vec3};
use crate::region::Tail;

/// The integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    VelocityVerlet,
    VelocityVerletPredicted,
    SymplecticEuler,
}

impl Integrator {
    /// Parses the names used by the Python layer.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "velocity_verlet" => Ok(Integrator::VelocityVerlet),
            "velocity_verlet_predicted" => Ok(Integrator::VelocityVerletPredicted),
            "symplectic_euler" => Ok(Integrator::SymplecticEuler),
            other => Err(invalid(
                "integrator",
                format!(
                    "= {other:?} is not one of 'velocity_verlet', \
                     'velocity_verlet_predicted', 'symplectic_euler'"
                ),
            )),
        }
    }

    /// The name [`Integrator::from_name`] accepts.
    pub fn name(&self) -> &'static str {
        match self {
            Integrator::VelocityVerlet => "velocity_verlet",
            Integrator::VelocityVerletPredicted => "velocity_verlet_predicted",
            Integrator::SymplecticEuler => "symplectic_euler",
        }
    }

    /// Largest stable ω Δt for an undamped linear spring: 2 for both Verlet schemes and for
    /// symplectic Euler (its amplification matrix has unit determinant and trace 2 − (ωΔt)²).
    pub fn stability_limit(&self) -> f64 {
        2.0
    }
}

/// Splits an optional per-particle slice into the pieces of `chunk` particles.
fn pieces<T>(v: Option<&mut [T]>, chunk: usize, count: usize) -> Vec<Option<&mut [T]>> {
    match v {
        Some(v) => v.chunks_mut(chunk).map(Some).collect(),
        None => (0..count).map(|_| None).collect(),
    }
}

/// The contact forces are left incomplete by the pair sweep (`forces::pair_pass`): each
/// particle still has to add its mirror slots, then the body forces. A [`Sweep`] does this first,
/// particle by particle, when given a `Completion`.
#[derive(Clone, Copy)]
pub(crate) struct Completion<'a> {
    /// `NeighborList::mirror_offsets`.
    pub mirror_offsets: &'a [u32],
    pub mirrors: &'a Mirrors,
    /// Gravity g and background damping γ_b, γ_r (f += m g − γ_b v, T −= γ_r ω, with the dashpot
    /// velocities), or `None`.
    pub body: Option<(Vec3, f64, f64)>,
    pub mass: &'a [f64],
    /// Whether the dashpot velocities are the predicted ones (`damping_velocity`).
    pub predicted: bool,
}

/// Which kinetic energy a [`Sweep`] sums (for the blow-up guard, `crate::guard`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum KineticAt {
    None,
    /// After the pending kick: the end of the previous velocity Verlet step.
    AfterPendingKick,
    /// After the kick.
    AfterKick,
}

/// What a [`Sweep`] found.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SweepReport {
    /// Largest squared displacement |x − r|² from the neighbour reference.
    pub max_displacement2: f64,
    /// Σ ½ m v² (+ ½ I ω² with rotation) at the point `kinetic` asked for, summed within fixed
    /// chunks and then in chunk order (the same bits for any thread count).
    pub kinetic: Option<f64>,
    /// Whether every position is finite after the drift.
    pub positions_finite: bool,
    /// Whether every completed force and torque is finite.
    pub forces_finite: bool,
}

/// One fused sweep of the integrator over the particles (internal order), in this order per
/// particle:
/// 0. `completion`: the mirror slots and body forces are added to F, T;
/// 1. `pending_kick` h₀: v += h₀ F/m, ω += h₀ T/I (the closing half kick of the previous
///    velocity Verlet step, deferred so that it shares this sweep);
/// 2. `kick` h: v += h F/m, ω += h T/I;
/// 3. drift: x ← M x + Δt v with M the box's affine map (x += Δt v at rest), and the neighbour
///    reference r ← M r;
/// 4. `predict` h_p: the dashpot velocities v + h_p F/m, ω + h_p T/I of the predicting scheme.
#[derive(Clone, Copy)]
pub(crate) struct Sweep<'a> {
    pub dt: f64,
    pub completion: Option<Completion<'a>>,
    pub pending_kick: Option<f64>,
    pub kick: f64,
    pub drift: bool,
    pub map: Option<Mat3>,
    pub rotation: bool,
    pub predict: Option<f64>,
    pub kinetic: KineticAt,
}

/// The per-particle arrays a [`Sweep`] reads and writes, in internal order.
pub(crate) struct SweepArrays<'a> {
    pub position: &'a mut [Vec3],
    pub velocity: &'a mut [Vec3],
    pub angular_velocity: &'a mut [Vec3],
    pub force: &'a mut [Vec3],
    pub torque: &'a mut [Vec3],
    /// Dashpot velocities of the predicting scheme (empty otherwise).
    pub damping: (&'a mut [Vec3], &'a mut [Vec3]),
    pub mass: &'a [f64],
    pub inertia: &'a [f64],
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
    /// Neighbour reference positions (empty when there is no list or no drift).
    pub reference: &'a mut [Vec3],
}

/// What one chunk of a sweep found.
#[derive(Clone, Copy)]
struct ChunkReport {
    worst: f64,
    kinetic: f64,
    positions_finite: bool,
    forces_finite: bool,
}

impl Sweep<'_> {
    /// Runs the sweep.
    pub fn run(&self, a: SweepArrays<'_>) -> SweepReport {
        const CHUNK: usize = 256;
        let n = a.position.len();
        let count = n.div_ceil(CHUNK);
        let (im, ii, mass, inertia) = (a.inv_mass, a.inv_inertia, a.mass, a.inertia);
        let refs = pieces(
            (a.reference.len() == n).then_some(a.reference),
            CHUNK,
            count,
        );
        let with_damping = a.damping.0.len() == n;
        let dv = pieces(with_damping.then_some(a.damping.0), CHUNK, count);
        let dw = pieces(with_damping.then_some(a.damping.1), CHUNK, count);
        let s = *self;
        let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
        let tail = Tail::new(count);
        let chunks: Vec<ChunkReport> = a
            .position
            .par_chunks_mut(CHUNK)
            .zip(a.velocity.par_chunks_mut(CHUNK))
            .zip(a.angular_velocity.par_chunks_mut(CHUNK))
            .zip(
                a.force
                    .par_chunks_mut(CHUNK)
                    .zip(a.torque.par_chunks_mut(CHUNK)),
            )
            .zip(refs.into_par_iter())
            .zip(dv.into_par_iter().zip(dw.into_par_iter()))
            .enumerate()
            .map(|(c, (((((x, v), w), (f, t)), mut r), (mut dv, mut dw)))| {
                tail.start();
                let lo = c * CHUNK;
                let mut out = ChunkReport {
                    worst: 0.0,
                    kinetic: 0.0,
                    positions_finite: true,
                    forces_finite: true,
                };
                let energy = |k: usize, v: &Vec3, w: &Vec3| {
                    let mut e = 0.5 * mass[k] * v.norm_squared();
                    if s.rotation {
                        e += 0.5 * inertia[k] * w.norm_squared();
                    }
                    e
                };
                for m in 0..x.len() {
                    let k = lo + m;
                    if let Some(c) = &s.completion {
                        let (a, b) = (
                            c.mirror_offsets[k] as usize,
                            c.mirror_offsets[k + 1] as usize,
                        );
                        c.mirrors.add_range(a, b, &mut f[m], &mut t[m]);
                        if let Some((g, gamma, gamma_r)) = c.body {
                            let (vd, wd) = match (c.predicted, dv.as_deref(), dw.as_deref()) {
                                (true, Some(dv), Some(dw)) => (dv[m], dw[m]),
                                _ => (v[m], w[m]),
                            };
                            f[m] += g * c.mass[k] - vd * gamma;
                            if gamma_r > 0.0 {
                                t[m] -= wd * gamma_r;
                            }
                            out.forces_finite &= finite(&f[m]) && finite(&t[m]);
                        }
                    }
                    if let Some(h0) = s.pending_kick {
                        v[m] += f[m] * (h0 * im[k]);
                        if s.rotation {
                            w[m] += t[m] * (h0 * ii[k]);
                        }
                        if s.kinetic == KineticAt::AfterPendingKick {
                            out.kinetic += energy(k, &v[m], &w[m]);
                        }
                    }
                    v[m] += f[m] * (s.kick * im[k]);
                    if s.rotation {
                        w[m] += t[m] * (s.kick * ii[k]);
                    }
                    if s.kinetic == KineticAt::AfterKick {
                        out.kinetic += energy(k, &v[m], &w[m]);
                    }
                    if s.drift {
                        x[m] = match &s.map {
                            None => x[m] + v[m] * s.dt,
                            Some(map) => map * x[m] + v[m] * s.dt,
                        };
                        out.positions_finite &= finite(&x[m]);
                    }
                    if let Some(r) = r.as_deref_mut() {
                        if let Some(map) = &s.map {
                            r[m] = map * r[m];
                        }
                        out.worst = out.worst.max((x[m] - r[m]).norm_squared());
                    }
                    if let (Some(hp), Some(dv), Some(dw)) =
                        (s.predict, dv.as_deref_mut(), dw.as_deref_mut())
                    {
                        dv[m] = v[m] + f[m] * (hp * im[k]);
                        if s.rotation {
                            dw[m] = w[m] + t[m] * (hp * ii[k]);
                        }
                    }
                }
                tail.finish();
                out
            })
            .collect();
        SweepReport {
            max_displacement2: chunks.iter().map(|c| c.worst).fold(0.0, f64::max),
            kinetic: (s.kinetic != KineticAt::None).then(|| chunks.iter().map(|c| c.kinetic).sum()),
            positions_finite: chunks.iter().all(|c| c.positions_finite),
            forces_finite: chunks.iter().all(|c| c.forces_finite),
        }
    }
}
