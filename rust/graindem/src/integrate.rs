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

use rayon::iter::Either;
use rayon::prelude::*;

use crate::cpu::VectorUnit;
use crate::error::{invalid, Result};
use crate::forces::{add_body_force, Mirrors};
use crate::math::{all_finite, Mat3, Vec3};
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

/// Splits an optional per-particle slice into the pieces of `chunk` particles (`count` times
/// `None` without it), without allocating.
fn pieces<T: Send>(
    v: Option<&mut [T]>,
    chunk: usize,
    count: usize,
) -> impl IndexedParallelIterator<Item = Option<&mut [T]>> {
    match v {
        Some(v) => Either::Left(v.par_chunks_mut(chunk).map(Some)),
        None => Either::Right(rayon::iter::repeat_n((), count).map(|()| None)),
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
    /// The instructions the sweep's loops are compiled for (capped at what the processor has):
    /// the speed changes, not the bits.
    pub vector: VectorUnit,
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

/// Particles per task of a [`Sweep`].
const CHUNK: usize = 256;

/// Particles a [`Sweep`] takes through all its steps at a time, within a task: their arrays
/// stay in the first-level cache from one step to the next.
const PIECE: usize = 64;

/// What the chunks of the last [`Sweep`] found, kept from one sweep to the next so that a step
/// allocates nothing (the vector is refilled in place).
#[derive(Debug, Clone, Default)]
pub(crate) struct ChunkReports(Vec<ChunkReport>);

/// What one chunk of a sweep found.
#[derive(Debug, Clone, Copy)]
struct ChunkReport {
    worst: f64,
    kinetic: f64,
    positions_finite: bool,
    forces_finite: bool,
}

/// The masses and moments of inertia a [`Sweep`] reads, with their inverses.
struct Inertial<'a> {
    mass: &'a [f64],
    inertia: &'a [f64],
    inv_mass: &'a [f64],
    inv_inertia: &'a [f64],
}

/// The particles `lo..lo + x.len()` of one task of a [`Sweep`].
struct Chunk<'c> {
    lo: usize,
    x: &'c mut [Vec3],
    v: &'c mut [Vec3],
    w: &'c mut [Vec3],
    f: &'c mut [Vec3],
    t: &'c mut [Vec3],
    r: Option<&'c mut [Vec3]>,
    dv: Option<&'c mut [Vec3]>,
    dw: Option<&'c mut [Vec3]>,
}

impl Sweep<'_> {
    /// Runs the sweep, its chunks reporting into `reports`.
    pub fn run(&self, a: SweepArrays<'_>, reports: &mut ChunkReports) -> SweepReport {
        let n = a.position.len();
        let count = n.div_ceil(CHUNK);
        let inertial = Inertial {
            mass: a.mass,
            inertia: a.inertia,
            inv_mass: a.inv_mass,
            inv_inertia: a.inv_inertia,
        };
        let refs = pieces(
            (a.reference.len() == n).then_some(a.reference),
            CHUNK,
            count,
        );
        let with_damping = a.damping.0.len() == n;
        let dv = pieces(with_damping.then_some(a.damping.0), CHUNK, count);
        let dw = pieces(with_damping.then_some(a.damping.1), CHUNK, count);
        let s = *self;
        let tail = Tail::new(count);
        let chunks = &mut reports.0;
        a.position
            .par_chunks_mut(CHUNK)
            .zip(a.velocity.par_chunks_mut(CHUNK))
            .zip(a.angular_velocity.par_chunks_mut(CHUNK))
            .zip(
                a.force
                    .par_chunks_mut(CHUNK)
                    .zip(a.torque.par_chunks_mut(CHUNK)),
            )
            .zip(refs)
            .zip(dv.zip(dw))
            .enumerate()
            .map(|(c, (((((x, v), w), (f, t)), r), (dv, dw)))| {
                tail.start();
                let chunk = Chunk {
                    lo: c * CHUNK,
                    x,
                    v,
                    w,
                    f,
                    t,
                    r,
                    dv,
                    dw,
                };
                let out = s.chunk_on(chunk, &inertial);
                tail.finish();
                out
            })
            .collect_into_vec(chunks);
        SweepReport {
            max_displacement2: chunks.iter().map(|c| c.worst).fold(0.0, f64::max),
            kinetic: (s.kinetic != KineticAt::None).then(|| chunks.iter().map(|c| c.kinetic).sum()),
            positions_finite: chunks.iter().all(|c| c.positions_finite),
            forces_finite: chunks.iter().all(|c| c.forces_finite),
        }
    }

    /// [`Sweep::chunk`], compiled for [`Sweep::vector`] or the widest unit of this processor
    /// below it.
    fn chunk_on(&self, c: Chunk<'_>, p: &Inertial<'_>) -> ChunkReport {
        match self.vector.at_most() {
            // SAFETY (both arms): `at_most` returns only units the processor has.
            #[cfg(target_arch = "x86_64")]
            VectorUnit::Avx512 => unsafe { self.chunk_avx512(c, p) },
            #[cfg(target_arch = "x86_64")]
            VectorUnit::Avx2 => unsafe { self.chunk_avx2(c, p) },
            _ => self.chunk(c, p),
        }
    }

    /// [`Sweep::chunk`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn chunk_avx2(&self, c: Chunk<'_>, p: &Inertial<'_>) -> ChunkReport {
        self.chunk(c, p)
    }

    /// [`Sweep::chunk`] compiled for AVX-512.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl")]
    fn chunk_avx512(&self, c: Chunk<'_>, p: &Inertial<'_>) -> ChunkReport {
        self.chunk(c, p)
    }

    /// One chunk of the sweep, in pieces of [`PIECE`] particles (see [`Sweep::piece`]).
    #[inline(always)]
    fn chunk(&self, c: Chunk<'_>, p: &Inertial<'_>) -> ChunkReport {
        let Chunk {
            lo,
            x,
            v,
            w,
            f,
            t,
            mut r,
            mut dv,
            mut dw,
        } = c;
        let mut out = ChunkReport {
            worst: 0.0,
            kinetic: 0.0,
            positions_finite: true,
            forces_finite: true,
        };
        let n = x.len();
        for start in (0..n).step_by(PIECE) {
            let end = (start + PIECE).min(n);
            let piece = Chunk {
                lo: lo + start,
                x: &mut x[start..end],
                v: &mut v[start..end],
                w: &mut w[start..end],
                f: &mut f[start..end],
                t: &mut t[start..end],
                r: r.as_deref_mut().map(|r| &mut r[start..end]),
                dv: dv.as_deref_mut().map(|d| &mut d[start..end]),
                dw: dw.as_deref_mut().map(|d| &mut d[start..end]),
            };
            self.piece(piece, p, &mut out);
        }
        out
    }

    /// One piece of a chunk, one step of the list in [`Sweep`] after the other over all its
    /// particles, adding what it finds to `out`. Each step is a loop of its own, which the
    /// compiler turns into vector instructions (the kicks, the drift, the energies); taking one
    /// particle at a time through all the steps, it did not. A particle's steps read only its
    /// own data, so the order of the loops changes no result, and the energies are added in
    /// particle order.
    #[inline(always)]
    fn piece(&self, c: Chunk<'_>, p: &Inertial<'_>, out: &mut ChunkReport) {
        let Chunk {
            lo,
            x,
            v,
            w,
            f,
            t,
            r,
            dv,
            dw,
        } = c;
        let range = lo..lo + x.len();
        let (im, ii) = (&p.inv_mass[range.clone()], &p.inv_inertia[range.clone()]);
        let (mass, inertia) = (&p.mass[range.clone()], &p.inertia[range]);
        let rotation = self.rotation;
        let energy = |sum: f64, v: &[Vec3], w: &[Vec3]| {
            kinetic_energy(sum, v, w, mass, rotation.then_some(inertia))
        };
        if let Some(c) = &self.completion {
            out.forces_finite &= c.complete(lo, f, t, (v, w), (dv.as_deref(), dw.as_deref()));
        }
        if let Some(h0) = self.pending_kick {
            kick(v, f, im, h0);
            if rotation {
                kick(w, t, ii, h0);
            }
            if self.kinetic == KineticAt::AfterPendingKick {
                out.kinetic = energy(out.kinetic, v, w);
            }
        }
        kick(v, f, im, self.kick);
        if rotation {
            kick(w, t, ii, self.kick);
        }
        if self.kinetic == KineticAt::AfterKick {
            out.kinetic = energy(out.kinetic, v, w);
        }
        if self.drift {
            drift(x, v, self.map.as_ref(), self.dt);
            out.positions_finite &= all_finite(x);
        }
        if let Some(r) = r {
            if let Some(map) = &self.map {
                r.iter_mut().for_each(|r| *r = map * *r);
            }
            out.worst = out.worst.max(largest_displacement2(x, r));
        }
        if let (Some(hp), Some(dv), Some(dw)) = (self.predict, dv, dw) {
            predicted(dv, v, f, im, hp);
            if rotation {
                predicted(dw, w, t, ii, hp);
            }
        }
    }
}

impl Completion<'_> {
    /// Adds the mirror slots of particles `lo..lo + f.len()` to their forces and torques, then
    /// the body forces with velocities `v` (the dashpot velocities `d` of the predicting
    /// scheme). Returns whether the completed forces are finite, tested only with body forces
    /// (without them, the pair pass has found whether every pair's force is finite).
    #[inline(always)]
    fn complete(
        &self,
        lo: usize,
        f: &mut [Vec3],
        t: &mut [Vec3],
        (v, w): (&[Vec3], &[Vec3]),
        d: (Option<&[Vec3]>, Option<&[Vec3]>),
    ) -> bool {
        let offsets = &self.mirror_offsets[lo..lo + f.len() + 1];
        for (m, (f, t)) in f.iter_mut().zip(t.iter_mut()).enumerate() {
            let (a, b) = (offsets[m] as usize, offsets[m + 1] as usize);
            self.mirrors.add_range(a, b, f, t);
        }
        let Some(body) = self.body else {
            return true;
        };
        let (vd, wd) = match (self.predicted, d) {
            (true, (Some(dv), Some(dw))) => (dv, dw),
            _ => (v, w),
        };
        let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
        let mut ok = true;
        for (m, (f, t)) in f.iter_mut().zip(t.iter_mut()).enumerate() {
            add_body_force(body, self.mass[lo + m], (vd[m], wd[m]), f, t);
            ok &= finite(f) && finite(t);
        }
        ok
    }
}

/// v += F (h/m) for every particle: v + F·(h·m⁻¹), component by component (`inv` holds 1/m).
#[inline(always)]
fn kick(v: &mut [Vec3], f: &[Vec3], inv: &[f64], h: f64) {
    for ((v, f), &i) in v.iter_mut().zip(f).zip(inv) {
        *v += *f * (h * i);
    }
}

/// The dashpot velocities v + F·(h·m⁻¹) of the predicting scheme.
#[inline(always)]
fn predicted(out: &mut [Vec3], v: &[Vec3], f: &[Vec3], inv: &[f64], h: f64) {
    for (((o, v), f), &i) in out.iter_mut().zip(v).zip(f).zip(inv) {
        *o = *v + *f * (h * i);
    }
}

/// x ← M x + Δt v (x + Δt v at rest).
#[inline(always)]
fn drift(x: &mut [Vec3], v: &[Vec3], map: Option<&Mat3>, dt: f64) {
    match map {
        None => x.iter_mut().zip(v).for_each(|(x, v)| *x += *v * dt),
        Some(map) => x
            .iter_mut()
            .zip(v)
            .for_each(|(x, v)| *x = map * *x + *v * dt),
    }
}

/// The largest |x − r|² (+0 for none), kept in [`MAXIMA`] running maxima so that no dependency
/// chain runs through every particle: one `f64::max` after the other, with its test for NaN,
/// held the whole loop to the latency of the chain. A NaN is passed over, as `f64::max` passes
/// it over; the maximum of a set does not depend on the order it is taken in, so the bits are
/// those of the chain.
#[inline(always)]
pub(crate) fn largest_displacement2(x: &[Vec3], r: &[Vec3]) -> f64 {
    let mut m = [0.0; MAXIMA];
    let (xs, rs) = (x.chunks_exact(MAXIMA), r.chunks_exact(MAXIMA));
    let rest = xs.remainder().iter().zip(rs.remainder());
    for (xs, rs) in xs.zip(rs) {
        for ((m, x), r) in m.iter_mut().zip(xs).zip(rs) {
            let d = (x - r).norm_squared();
            *m = if d > *m { d } else { *m };
        }
    }
    rest.map(|(x, r)| (x - r).norm_squared())
        .chain(m)
        .fold(0.0, f64::max)
}

/// How many running maxima [`largest_displacement2`] keeps.
const MAXIMA: usize = 8;

/// `sum` + Σ ½ m v² (+ ½ I ω² with `inertia`), particle after particle. Each particle's
/// energy is computed first, in a loop free of the sum's dependency chain (the compiler turns it
/// into vector instructions), then added in order.
#[inline(always)]
fn kinetic_energy(sum: f64, v: &[Vec3], w: &[Vec3], mass: &[f64], inertia: Option<&[f64]>) -> f64 {
    let mut e = [0.0; PIECE];
    let e = &mut e[..v.len()];
    for ((e, v), m) in e.iter_mut().zip(v).zip(mass) {
        *e = 0.5 * m * v.norm_squared();
    }
    if let Some(inertia) = inertia {
        for ((e, w), i) in e.iter_mut().zip(w).zip(inertia) {
            *e += 0.5 * i * w.norm_squared();
        }
    }
    e.iter().fold(sum, |sum, e| sum + e)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform in [−1, 1) from a 64-bit LCG.
    fn lcg(s: &mut u64) -> f64 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    fn vectors(n: usize, scale: f64, s: &mut u64) -> Vec<Vec3> {
        (0..n)
            .map(|_| Vec3::new(lcg(s), lcg(s), lcg(s)) * scale)
            .collect()
    }

    /// The state a sweep works on.
    #[derive(Clone, PartialEq, Debug)]
    struct State {
        x: Vec<Vec3>,
        v: Vec<Vec3>,
        w: Vec<Vec3>,
        f: Vec<Vec3>,
        t: Vec<Vec3>,
        dv: Vec<Vec3>,
        dw: Vec<Vec3>,
        r: Vec<Vec3>,
    }

    /// The sweep as `Sweep`'s doc comment defines it: particle after particle through steps
    /// 0–4, the energies summed within chunks of `CHUNK` and then in chunk order.
    fn by_definition(s: &Sweep<'_>, st: &mut State, p: &Inertial<'_>) -> SweepReport {
        let n = st.x.len();
        let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
        let energy = |k: usize, v: &Vec3, w: &Vec3| {
            let mut e = 0.5 * p.mass[k] * v.norm_squared();
            if s.rotation {
                e += 0.5 * p.inertia[k] * w.norm_squared();
            }
            e
        };
        let (mut worst, mut positions_finite, mut forces_finite) = (0.0f64, true, true);
        let mut kinetic = vec![0.0; n.div_ceil(CHUNK)];
        let damping = !st.dv.is_empty();
        for k in 0..n {
            if let Some(c) = &s.completion {
                let (a, b) = (
                    c.mirror_offsets[k] as usize,
                    c.mirror_offsets[k + 1] as usize,
                );
                c.mirrors.add_range(a, b, &mut st.f[k], &mut st.t[k]);
                if let Some((g, gamma, gamma_r)) = c.body {
                    let (vd, wd) = if c.predicted && damping {
                        (st.dv[k], st.dw[k])
                    } else {
                        (st.v[k], st.w[k])
                    };
                    st.f[k] += g * c.mass[k] - vd * gamma;
                    if gamma_r > 0.0 {
                        st.t[k] -= wd * gamma_r;
                    }
                    forces_finite &= finite(&st.f[k]) && finite(&st.t[k]);
                }
            }
            if let Some(h0) = s.pending_kick {
                st.v[k] += st.f[k] * (h0 * p.inv_mass[k]);
                if s.rotation {
                    st.w[k] += st.t[k] * (h0 * p.inv_inertia[k]);
                }
                if s.kinetic == KineticAt::AfterPendingKick {
                    kinetic[k / CHUNK] += energy(k, &st.v[k], &st.w[k]);
                }
            }
            st.v[k] += st.f[k] * (s.kick * p.inv_mass[k]);
            if s.rotation {
                st.w[k] += st.t[k] * (s.kick * p.inv_inertia[k]);
            }
            if s.kinetic == KineticAt::AfterKick {
                kinetic[k / CHUNK] += energy(k, &st.v[k], &st.w[k]);
            }
            if s.drift {
                st.x[k] = match &s.map {
                    None => st.x[k] + st.v[k] * s.dt,
                    Some(map) => map * st.x[k] + st.v[k] * s.dt,
                };
                positions_finite &= finite(&st.x[k]);
            }
            if !st.r.is_empty() {
                if let Some(map) = &s.map {
                    st.r[k] = map * st.r[k];
                }
                worst = worst.max((st.x[k] - st.r[k]).norm_squared());
            }
            if let (Some(hp), true) = (s.predict, damping) {
                st.dv[k] = st.v[k] + st.f[k] * (hp * p.inv_mass[k]);
                if s.rotation {
                    st.dw[k] = st.w[k] + st.t[k] * (hp * p.inv_inertia[k]);
                }
            }
        }
        SweepReport {
            max_displacement2: worst,
            kinetic: (s.kinetic != KineticAt::None).then(|| kinetic.iter().sum()),
            positions_finite,
            forces_finite,
        }
    }

    #[test]
    fn the_loops_give_the_bits_of_the_particle_by_particle_definition() {
        // Three chunks, the last one partial, and a partial piece.
        let n = 2 * CHUNK + PIECE + 17;
        let mut seed = 7;
        let s = &mut seed;
        let mass: Vec<f64> = (0..n).map(|_| 1.5 + lcg(s)).collect();
        let inertia: Vec<f64> = (0..n).map(|_| 0.7 + 0.5 * lcg(s)).collect();
        let inv_mass: Vec<f64> = mass.iter().map(|m| 1.0 / m).collect();
        let inv_inertia: Vec<f64> = inertia.iter().map(|i| 1.0 / i).collect();
        let offsets: Vec<u32> = std::iter::once(0)
            .chain((0..n).scan(0u32, |o, k| {
                *o += (k % 4) as u32;
                Some(*o)
            }))
            .collect();
        let slots = offsets[n] as usize;
        let map = Mat3::identity() + Mat3::from_fn(|i, j| 1e-3 * ((i + 2 * j) as f64 - 2.5));
        let mut cases = 0;
        for rotation in [false, true] {
            let stride = if rotation { 2 } else { 1 };
            let mirrors = Mirrors::from_data(vectors(slots * stride, 0.3, s), stride);
            for damping in [false, true] {
                let start = State {
                    x: vectors(n, 1.0, s),
                    v: vectors(n, 0.5, s),
                    w: vectors(n, 0.5, s),
                    f: vectors(n, 2.0, s),
                    t: vectors(n, 2.0, s),
                    dv: if damping {
                        vectors(n, 0.5, s)
                    } else {
                        Vec::new()
                    },
                    dw: if damping {
                        vectors(n, 0.5, s)
                    } else {
                        Vec::new()
                    },
                    r: vectors(n, 1.0, s),
                };
                let bodies = [
                    None,
                    Some((Vec3::new(0.0, 0.0, -9.8), 0.3, 0.0)),
                    Some((Vec3::zeros(), 0.2, 0.1)),
                ];
                for body in bodies {
                    for completing in [false, true] {
                        for pending_kick in [None, Some(0.005)] {
                            for with_map in [false, true] {
                                for kinetic in [
                                    KineticAt::None,
                                    KineticAt::AfterPendingKick,
                                    KineticAt::AfterKick,
                                ] {
                                    let sweep = Sweep {
                                        dt: 0.01,
                                        completion: completing.then_some(Completion {
                                            mirror_offsets: &offsets,
                                            mirrors: &mirrors,
                                            body,
                                            mass: &mass,
                                            predicted: damping,
                                        }),
                                        pending_kick,
                                        kick: 0.005,
                                        drift: true,
                                        map: with_map.then_some(map),
                                        rotation,
                                        predict: damping.then_some(0.005),
                                        kinetic,
                                        // Each compiled version in turn.
                                        vector: VectorUnit::ALL[cases % 3],
                                    };
                                    let p = Inertial {
                                        mass: &mass,
                                        inertia: &inertia,
                                        inv_mass: &inv_mass,
                                        inv_inertia: &inv_inertia,
                                    };
                                    let mut want = start.clone();
                                    let expected = by_definition(&sweep, &mut want, &p);
                                    let mut got = start.clone();
                                    let report = sweep.run(
                                        SweepArrays {
                                            position: &mut got.x,
                                            velocity: &mut got.v,
                                            angular_velocity: &mut got.w,
                                            force: &mut got.f,
                                            torque: &mut got.t,
                                            damping: (&mut got.dv, &mut got.dw),
                                            mass: &mass,
                                            inertia: &inertia,
                                            inv_mass: &inv_mass,
                                            inv_inertia: &inv_inertia,
                                            reference: &mut got.r,
                                        },
                                        &mut ChunkReports::default(),
                                    );
                                    assert_eq!(got, want, "state, case {cases}");
                                    assert_eq!(
                                        report.kinetic, expected.kinetic,
                                        "energy, case {cases}"
                                    );
                                    assert_eq!(
                                        report.max_displacement2,
                                        expected.max_displacement2
                                    );
                                    assert_eq!(report.positions_finite, expected.positions_finite);
                                    assert_eq!(report.forces_finite, expected.forces_finite);
                                    cases += 1;
                                }
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(cases, 2 * 2 * 3 * 2 * 2 * 2 * 3);
    }
}
