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
use crate::math::{Mat3, Vec3};
use crate::workspace::Workspace;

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

/// One fused sweep of the integrator over the particles (internal order), in this order per
/// particle:
/// 1. `pending_kick` h₀: v += h₀ F/m, ω += h₀ T/I (the closing half kick of the previous
///    velocity Verlet step, deferred so that it shares this sweep);
/// 2. `kick` h: v += h F/m, ω += h T/I;
/// 3. drift: x ← M x + Δt v with M the box's affine map (x += Δt v at rest), and the neighbour
///    reference r ← M r;
/// 4. `predict` h_p: the dashpot velocities v + h_p F/m, ω + h_p T/I of the predicting scheme.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sweep {
    pub dt: f64,
    pub pending_kick: Option<f64>,
    pub kick: f64,
    pub drift: bool,
    pub map: Option<Mat3>,
    pub rotation: bool,
    pub predict: Option<f64>,
}

impl Sweep {
    /// Runs the sweep on `ws`, mapping `reference` (empty when there is no neighbour list);
    /// returns the largest squared displacement |x − r|² for the neighbour-list test.
    pub fn run(&self, ws: &mut Workspace, reference: &mut [Vec3]) -> f64 {
        const CHUNK: usize = 256;
        let n = ws.len();
        let count = n.div_ceil(CHUNK);
        let (f, t, im, ii) = (&ws.force, &ws.torque, &ws.inv_mass, &ws.inv_inertia);
        let refs = pieces((reference.len() == n).then_some(reference), CHUNK, count);
        let predicting = self.predict.is_some() && ws.damping_velocity.len() == n;
        let dv = pieces(
            predicting.then_some(&mut ws.damping_velocity[..]),
            CHUNK,
            count,
        );
        let dw = pieces(
            predicting.then_some(&mut ws.damping_angular_velocity[..]),
            CHUNK,
            count,
        );
        let s = *self;
        ws.position
            .par_chunks_mut(CHUNK)
            .zip(ws.velocity.par_chunks_mut(CHUNK))
            .zip(ws.angular_velocity.par_chunks_mut(CHUNK))
            .zip(refs.into_par_iter())
            .zip(dv.into_par_iter().zip(dw.into_par_iter()))
            .enumerate()
            .map(|(c, ((((x, v), w), mut r), (mut dv, mut dw)))| {
                let lo = c * CHUNK;
                let mut worst: f64 = 0.0;
                for m in 0..x.len() {
                    let k = lo + m;
                    if let Some(h0) = s.pending_kick {
                        v[m] += f[k] * (h0 * im[k]);
                    }
                    v[m] += f[k] * (s.kick * im[k]);
                    if s.rotation {
                        if let Some(h0) = s.pending_kick {
                            w[m] += t[k] * (h0 * ii[k]);
                        }
                        w[m] += t[k] * (s.kick * ii[k]);
                    }
                    if s.drift {
                        x[m] = match &s.map {
                            None => x[m] + v[m] * s.dt,
                            Some(map) => map * x[m] + v[m] * s.dt,
                        };
                    }
                    if let Some(r) = r.as_deref_mut() {
                        if let Some(map) = &s.map {
                            r[m] = map * r[m];
                        }
                        worst = worst.max((x[m] - r[m]).norm_squared());
                    }
                    if let (Some(hp), Some(dv), Some(dw)) =
                        (s.predict, dv.as_deref_mut(), dw.as_deref_mut())
                    {
                        dv[m] = v[m] + f[k] * (hp * im[k]);
                        if s.rotation {
                            dw[m] = w[m] + t[k] * (hp * ii[k]);
                        }
                    }
                }
                worst
            })
            .reduce(|| 0.0, f64::max)
    }
}
