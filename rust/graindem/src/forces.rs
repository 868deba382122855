//! The force pass: one parallel sweep over the particles, each summing the forces of its own
//! neighbour list (see `neighbor.rs`) in the fixed order of its partners' ids. A pair is
//! evaluated from both of its lists, each time in the orientation of its first particle, so the
//! two partners get exactly opposite forces; nothing is shared between threads, there are no
//! atomics, and any number of threads gives the same bits.
//!
//! Evaluating each pair twice costs arithmetic but saves the per-pair buffer and the second sweep
//! a half list needs to gather it; the measurements show it faster on these packings (see
//! BENCHMARKS.md). A pair's spring ξ is stored in both lists and updated identically by both.
//!
//! The pass is generic over the normal and tangential laws, so the choice is made once per step
//! and a frictionless scene never touches history or torques. Body forces (gravity, background
//! damping) are added in the same sweep when there are no bonds. On request the pass records
//! every touching pair (for measurements and checkpoints).

use rayon::prelude::*;

use crate::contact::geometry::ContactGeometry;
use crate::contact::tangential::{self, TangentialLaw};
use crate::contact::{Attraction, NormalLaw, PairForce, PairTable};
use crate::math::{Mat3, Vec3};
use crate::neighbor::{NeighborList, ZERO_IMAGE};

/// Particles per parallel task.
const CHUNK: usize = 64;

/// Read-only inputs of a force pass, in the internal order of the neighbour list.
pub struct ForceInputs<'a> {
    pub position: &'a [Vec3],
    /// Velocities that advance the tangential springs (the mid-step ones in velocity Verlet).
    pub velocity: &'a [Vec3],
    pub angular_velocity: &'a [Vec3],
    /// Velocities the dashpots see; the same as `velocity` unless the integrator predicts.
    pub damping_velocity: &'a [Vec3],
    pub damping_angular_velocity: &'a [Vec3],
    pub radius: &'a [f64],
    pub material: &'a [u32],
    /// Particle id of each internal index.
    pub ids: &'a [u32],
    pub table: &'a PairTable,
    /// Cartesian offsets of the 27 images (`neighbor::image_offsets`).
    pub images: &'a [Vec3; 27],
    /// The velocity gradient L of a deforming box, `None` at rest.
    pub velocity_gradient: Option<Mat3>,
    pub attraction: Attraction,
    pub dt: f64,
}

/// Gravity and background damping, added to each particle's contact force:
/// f += m g − γ_b v, T −= γ_r ω (thesis §3.2.5).
pub struct BodyForces<'a> {
    pub gravity: Vec3,
    pub damping: f64,
    pub rotational_damping: f64,
    pub mass: &'a [f64],
}

impl BodyForces<'_> {
    /// True when any of the three terms is non-zero.
    pub fn active(&self) -> bool {
        self.gravity != Vec3::zeros() || self.damping != 0.0 || self.rotational_damping != 0.0
    }

    #[inline(always)]
    fn apply(&self, k: usize, v: &Vec3, w: &Vec3, f: &mut Vec3, t: &mut Vec3) {
        *f += self.gravity * self.mass[k] - v * self.damping;
        if self.rotational_damping > 0.0 {
            *t -= w * self.rotational_damping;
        }
    }

    /// Adds the body forces to every particle (when bonds came between contacts and these).
    pub fn add(&self, v: &[Vec3], w: &[Vec3], force: &mut [Vec3], torque: &mut [Vec3]) {
        force
            .par_iter_mut()
            .zip(torque.par_iter_mut())
            .enumerate()
            .with_min_len(1024)
            .for_each(|(k, (f, t))| self.apply(k, &v[k], &w[k], f, t));
    }
}

/// A touching pair as recorded by a pass: ids i < j, image of j, the pair's result and spring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRecord {
    pub i: u32,
    pub j: u32,
    /// Image index of j (`neighbor::image_of`).
    pub image: u32,
    pub force: PairForce,
    pub spring: Vec3,
}

/// What a pass found besides the forces.
#[derive(Debug, Clone, Copy)]
pub struct PassSummary {
    /// Largest overlap relative to the radius of a particle it touches.
    pub worst: f64,
    /// Whether every contact sum is finite.
    pub finite: bool,
}

/// Splits `v` into consecutive pieces of the given lengths.
fn split_lengths<T>(mut v: &mut [T], lengths: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    for len in lengths {
        let (head, tail) = v.split_at_mut(len);
        out.push(head);
        v = tail;
    }
    out
}

/// Evaluates every particle's contacts into `force` (and `torque` when the law has friction),
/// advances the springs, adds `body` forces if given, and returns the summary and, when
/// `record`, the touching pairs sorted by (i, j).
#[allow(clippy::too_many_arguments)]
pub fn force_pass<N: NormalLaw, T: TangentialLaw>(
    inp: &ForceInputs<'_>,
    list: &NeighborList,
    springs: &mut [Vec3],
    force: &mut [Vec3],
    torque: &mut [Vec3],
    body: Option<&BodyForces<'_>>,
    record: bool,
) -> (PassSummary, Vec<ContactRecord>) {
    let n = force.len();
    let chunks = n.div_ceil(CHUNK);
    let bounds = |c: usize| (c * CHUNK, ((c + 1) * CHUNK).min(n));
    let spring_pieces: Vec<&mut [Vec3]> = if T::ACTIVE {
        split_lengths(
            springs,
            (0..chunks).map(|c| {
                let (lo, hi) = bounds(c);
                (list.offsets[hi] - list.offsets[lo]) as usize
            }),
        )
    } else {
        (0..chunks).map(|_| <&mut [Vec3]>::default()).collect()
    };
    let work = force
        .par_chunks_mut(CHUNK)
        .zip(torque.par_chunks_mut(CHUNK))
        .zip(spring_pieces.into_par_iter())
        .enumerate();
    type Piece<'s> = (usize, ((&'s mut [Vec3], &'s mut [Vec3]), &'s mut [Vec3]));
    let run = |(c, ((f, t), xi)): Piece<'_>| {
        let (lo, _) = bounds(c);
        let mut rec = Vec::new();
        let mut summary = PassSummary {
            worst: 0.0,
            finite: true,
        };
        let mut at = 0;
        for (m, (fk, tk)) in f.iter_mut().zip(t.iter_mut()).enumerate() {
            let k = lo + m;
            let len = list.of(k).len();
            let xk = if T::ACTIVE {
                &mut xi[at..at + len]
            } else {
                &mut []
            };
            at += len;
            let (worst, ok) =
                particle::<N, T>(inp, list, k, xk, fk, tk, record.then_some(&mut rec));
            if let Some(b) = body {
                b.apply(
                    k,
                    &inp.damping_velocity[k],
                    &inp.damping_angular_velocity[k],
                    fk,
                    tk,
                );
            }
            summary.worst = summary.worst.max(worst);
            summary.finite &= ok;
        }
        (summary, rec)
    };
    let merge = |a: (PassSummary, Vec<ContactRecord>), b: (PassSummary, Vec<ContactRecord>)| {
        let (sa, mut ra) = a;
        let (sb, rb) = b;
        ra.extend(rb);
        (
            PassSummary {
                worst: sa.worst.max(sb.worst),
                finite: sa.finite && sb.finite,
            },
            ra,
        )
    };
    let empty = || {
        (
            PassSummary {
                worst: 0.0,
                finite: true,
            },
            Vec::new(),
        )
    };
    let (summary, mut records) = work.map(run).reduce(empty, merge);
    if record {
        records.par_sort_unstable_by_key(|r| (r.i, r.j));
    }
    (summary, records)
}

/// Sums the contacts of internal particle `k` into `f`, `t`; returns the largest overlap over
/// its radius and whether the sums are finite.
#[inline(always)]
fn particle<N: NormalLaw, T: TangentialLaw>(
    inp: &ForceInputs<'_>,
    list: &NeighborList,
    k: usize,
    springs: &mut [Vec3],
    f: &mut Vec3,
    t: &mut Vec3,
    mut record: Option<&mut Vec<ContactRecord>>,
) -> (f64, bool) {
    let mut fs = Vec3::zeros();
    let mut ts = Vec3::zeros();
    let mut worst: f64 = 0.0;
    for (m, e) in list.of(k).iter().enumerate() {
        let j = e.j as usize;
        let first = e.owner_is_first();
        let (a, b) = if first { (k, j) } else { (j, k) };
        let mut branch = inp.position[a] - inp.position[b];
        if e.image() != ZERO_IMAGE {
            branch += inp.images[e.image() as usize];
        }
        let (ra, rb) = (inp.radius[a], inp.radius[b]);
        let Some(g) = ContactGeometry::new(branch, ra, rb) else {
            if T::ACTIVE {
                springs[m] = Vec3::zeros();
            }
            continue;
        };
        let params = inp.table.get(inp.material[a], inp.material[b]);
        let affine = match &inp.velocity_gradient {
            Some(l) => l * branch,
            None => Vec3::zeros(),
        };
        let v_damp = inp.damping_velocity[a] - inp.damping_velocity[b] + affine;
        let mut f_n = N::force(params, g.overlap, g.overlap_rate(&v_damp), g.d_eff);
        if inp.attraction == Attraction::Clamped {
            f_n = f_n.max(0.0);
        }
        let mut force = g.normal * f_n;
        let (mut torque_a, mut torque_b) = (Vec3::zeros(), Vec3::zeros());
        if T::ACTIVE {
            let xi = &mut springs[m];
            let n = g.normal;
            let tangential_part = |v: Vec3| v - n * v.dot(&n);
            let v_ab = inp.velocity[a] - inp.velocity[b] + affine;
            let spin = inp.angular_velocity[a] * ra + inp.angular_velocity[b] * rb;
            let v_slip = tangential_part(v_ab - spin.cross(&n));
            let spin_d =
                inp.damping_angular_velocity[a] * ra + inp.damping_angular_velocity[b] * rb;
            let v_td = tangential_part(v_damp - spin_d.cross(&n));
            let kt = T::stiffness(params, g.overlap, g.d_eff);
            let u = tangential::update(xi, &n, &v_slip, &v_td, kt, params, f_n, inp.dt);
            force += u.force;
            let arm = n.cross(&u.force);
            torque_a = -arm * ra;
            torque_b = -arm * rb;
        }
        worst = worst.max(g.overlap);
        if first {
            fs += force;
            ts += torque_a;
            if let Some(rec) = record.as_deref_mut() {
                rec.push(ContactRecord {
                    i: inp.ids[a],
                    j: inp.ids[b],
                    image: e.image(),
                    force: PairForce {
                        force,
                        torque_i: torque_a,
                        torque_j: torque_b,
                        normal_force: f_n,
                        overlap: g.overlap,
                    },
                    spring: if T::ACTIVE { springs[m] } else { Vec3::zeros() },
                });
            }
        } else {
            fs -= force;
            ts += torque_b;
        }
    }
    *f = fs;
    let mut ok = fs.iter().all(|v| v.is_finite());
    if T::ACTIVE {
        *t = ts;
        ok &= ts.iter().all(|v| v.is_finite());
    }
    (worst / inp.radius[k], ok)
}
