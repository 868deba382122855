//! The force pass, in two parallel sweeps over the particles (internal order):
//!
//! 1. [`pair_pass`]: each particle a evaluates its own pairs {a, b} (those whose partner has a
//!    larger id, see `neighbor.rs`), adds the results to its force and torque, advances the
//!    pairs' springs, and writes the force and torque on b into b's mirror slot of that pair;
//! 2. [`complete`]: each particle adds its mirror slots, in the order of its partners' ids, then
//!    the body forces.
//!
//! Every pair is evaluated once, every slot has exactly one writer, and each particle's sum runs
//! in a fixed order: no atomics, and any number of threads gives the same bits.
//!
//! The pass is generic over the normal and tangential laws and over whether the dashpots see
//! predicted velocities, so these choices are made once per step; a frictionless scene never
//! touches springs or torques. On request the first sweep records every touching pair (for
//! measurements and checkpoints).
//!
//! On a processor with AVX2 or AVX-512 (`crate::cpu::VectorUnit`) the first sweep evaluates a
//! block's touching pairs several at a time (`lanes.rs`); otherwise, whenever it records, and in
//! a block with fewer list entries than lanes (a scene of a few spheres, where setting up the
//! lanes cost more than the pairs), one by one (`own_pairs`). Both call `contact::pair`, and add
//! in the same order: the same bits. The lanes read only the entries that may touch
//! (`active.rs`); the others were settled when they were left out.

mod active;
mod block_springs;
mod lanes;

use rayon::prelude::*;

use crate::contact::geometry::ContactGeometry;
use crate::contact::pair::{self, Kinematics};
use crate::contact::tangential::TangentialLaw;
use crate::contact::{Attraction, NormalLaw, PairForce, PairTable};
use crate::cpu::VectorUnit;
use crate::math::{Mat3, Vec3};
use crate::neighbor::{Entry, NeighborList, INTRA, ZERO_IMAGE};
use crate::region::Tail;
pub use active::{ActiveEntries, RefreshInputs};
use block_springs::BlockSprings;

/// Particles per parallel task.
const CHUNK: usize = 64;

/// Fewest [`CHUNK`]s a thread takes in [`complete`]: below ~1000 particles a second thread
/// costs more to wake than the loop takes (the minimiser completes its forces at every
/// iteration).
const COMPLETE_CHUNKS: usize = 16;

/// How many particles ahead of the one it evaluates the one-by-one pass of [`pair_pass`] asks
/// for its partners' data (the lane pass counts entries instead: `lanes::PREFETCH_ENTRIES`). A
/// partner is mostly a near neighbour in the internal order, but a few percent of them lie far
/// away along the space-filling curve and miss every cache. 8 ran the lane pass, when it still
/// counted particles, at N = 262144 and 1048576 in 0.92–0.94 of the time of 3, on one thread
/// and on two, and 5 or 16 gained less (`docs/decisions.md`).
const PREFETCH_AHEAD: usize = 8;

/// Whether [`pair_pass`] prefetches the partners of the pairs a little ahead of the one it
/// evaluates. Either way gives the same bits; which is faster depends on the machine. When a
/// partner's data is still in a cache from the particles before it, as it mostly is while the
/// state fits the caches, the prefetch loop only adds instructions (6 % more per particle-step
/// at N = 4096, counted by callgrind); when it is not, the loop hides the main-memory latency.
/// The crossover was N ≈ 10⁵ on one host and below N = 32768 on another (`docs/decisions.md`),
/// so the simulation times both ([`crate::tune::Autotuner`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prefetch {
    Off,
    Partners,
}

impl Prefetch {
    /// Both, in the order an autotuner tries them.
    pub const ALL: [Prefetch; 2] = [Prefetch::Off, Prefetch::Partners];
}

/// Read-only inputs of a force pass, in the internal order of the neighbour list.
pub struct ForceInputs<'a> {
    pub position: &'a [Vec3],
    /// Velocities that advance the tangential springs (the mid-step ones in velocity Verlet).
    pub velocity: &'a [Vec3],
    pub angular_velocity: &'a [Vec3],
    /// Velocities the dashpots see when the integrator predicts them (`None`: `velocity`).
    pub damping: Option<(&'a [Vec3], &'a [Vec3])>,
    pub radius: &'a [f64],
    pub material: &'a [u32],
    /// Particle id of each internal index.
    pub ids: &'a [u32],
    /// Internal index of each particle id (the inverse of `ids`).
    pub rank: &'a [u32],
    pub table: &'a PairTable,
    /// Cartesian offsets of the 27 images (`neighbor::image_offsets`).
    pub images: &'a [Vec3; 27],
    /// The velocity gradient L of a deforming box, `None` at rest.
    pub velocity_gradient: Option<Mat3>,
    pub attraction: Attraction,
    /// Time over which the springs slip in this evaluation: Δt after a drift, 0 otherwise.
    pub slip_dt: f64,
    /// Whether the pass sums the contact forces (`PassSummary::contact_force`).
    pub sum_contact_forces: bool,
}

/// Gravity and background damping, added to each particle's contact force:
/// f += m g − γ_b v, T −= γ_r ω (thesis §3.2.5), with the dashpot velocities v, ω.
pub struct BodyForces<'a> {
    pub gravity: Vec3,
    pub damping: f64,
    pub rotational_damping: f64,
    pub mass: &'a [f64],
    pub velocity: &'a [Vec3],
    pub angular_velocity: &'a [Vec3],
}

impl BodyForces<'_> {
    /// True when any of the three terms is non-zero.
    pub fn active(&self) -> bool {
        self.gravity != Vec3::zeros() || self.damping != 0.0 || self.rotational_damping != 0.0
    }

    #[inline(always)]
    fn apply(&self, k: usize, f: &mut Vec3, t: &mut Vec3) {
        let terms = (self.gravity, self.damping, self.rotational_damping);
        add_body_force(
            terms,
            self.mass[k],
            (self.velocity[k], self.angular_velocity[k]),
            f,
            t,
        );
    }

    /// Adds the body forces to every particle (when bonds came between contacts and these).
    pub fn add(&self, force: &mut [Vec3], torque: &mut [Vec3]) {
        force
            .par_iter_mut()
            .zip(torque.par_iter_mut())
            .enumerate()
            .with_min_len(1024)
            .for_each(|(k, (f, t))| self.apply(k, f, t));
    }
}

/// Adds the body forces (g, γ_b, γ_r) of one particle of mass `m` and dashpot velocities
/// (v, ω): f += m g − γ_b v, T −= γ_r ω (thesis §3.2.5).
#[inline(always)]
pub(crate) fn add_body_force(
    (g, gamma, gamma_r): (Vec3, f64, f64),
    m: f64,
    (v, w): (Vec3, Vec3),
    f: &mut Vec3,
    t: &mut Vec3,
) {
    *f += g * m - v * gamma;
    if gamma_r > 0.0 {
        *t -= w * gamma_r;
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

/// The mirror slots: force and, with friction, torque on the second particle of each pair,
/// side by side (`stride` vectors per slot) so that a slot is one cache line to write and read.
#[derive(Debug, Clone, Default)]
pub struct Mirrors {
    data: Vec<Vec3>,
    stride: usize,
}

impl Mirrors {
    /// Sizes the slots for `list` (torques only `with_torque`).
    pub fn resize(&mut self, list: &NeighborList, with_torque: bool) {
        self.stride = if with_torque { 2 } else { 1 };
        self.data.clear();
        self.data
            .resize(list.slot_count() * self.stride, Vec3::zeros());
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.data.len().checked_div(self.stride).unwrap_or(0)
    }

    /// True without slots.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Sets slot `at` (force and torque) to zero.
    pub fn clear(&mut self, at: usize) {
        let s = self.stride;
        self.data[at * s..(at + 1) * s].fill(Vec3::zeros());
    }

    /// Whether the slots hold torques.
    pub fn with_torque(&self) -> bool {
        self.stride == 2
    }

    /// Adds slots `a..b` to `f` (and their torques to `t` when they hold them), in order.
    #[inline(always)]
    pub fn add_range(&self, a: usize, b: usize, f: &mut Vec3, t: &mut Vec3) {
        if self.stride == 2 {
            let (mut fs, mut ts) = (*f, *t);
            for pair in self.data[2 * a..2 * b].chunks_exact(2) {
                fs += pair[0];
                ts += pair[1];
            }
            *f = fs;
            *t = ts;
        } else {
            let mut fs = *f;
            for m in &self.data[a..b] {
                fs += m;
            }
            *f = fs;
        }
    }
}

#[cfg(test)]
impl Mirrors {
    /// Slots holding `data`, `stride` vectors each (for tests of their readers).
    pub(crate) fn from_data(data: Vec<Vec3>, stride: usize) -> Self {
        Mirrors { data, stride }
    }
}

/// Shared write access to slots of which each index is written by exactly one pair.
#[derive(Clone, Copy)]
struct SlotWriter {
    ptr: *mut Vec3,
    slots: usize,
    stride: usize,
}

// SAFETY: the writer is only used by `pair_pass`, where every slot index occurs in exactly one
// entry of the neighbour list (an invariant of `NeighborList`), so no two threads write the same
// element and no element is read during the pass.
unsafe impl Send for SlotWriter {}
unsafe impl Sync for SlotWriter {}

impl SlotWriter {
    fn new(m: &mut Mirrors) -> Self {
        SlotWriter {
            ptr: m.data.as_mut_ptr(),
            slots: m.len(),
            stride: m.stride,
        }
    }

    /// Prefetches the cache lines of slot `at`: a slot of 24 or 48 bytes straddles two lines in
    /// a quarter or a half of the cases.
    #[inline(always)]
    fn prefetch(self, at: usize) {
        let first = self.ptr.wrapping_add(at * self.stride);
        prefetch_line(first);
        prefetch_line(first.wrapping_add(self.stride).cast::<u8>().wrapping_sub(1));
    }

    /// Writes the force (and, with a stride of 2, the torque) of slot `at`.
    #[inline(always)]
    fn write(self, at: usize, force: Vec3, torque: Vec3) {
        debug_assert!(at < self.slots);
        // SAFETY: in bounds, since slots come from the neighbour list whose slot count is
        // `slots` (checked at the top of `pair_pass`); exclusive by the invariant on the type.
        unsafe { self.write_to(self.ptr.add(at * self.stride), force, torque) }
    }

    /// Writes the force (and, with a stride of 2, the torque) at `p`.
    ///
    /// # Safety
    /// `p` must have room for `stride` vectors that no one else reads or writes meanwhile.
    #[inline(always)]
    unsafe fn write_to(self, p: *mut Vec3, force: Vec3, torque: Vec3) {
        p.write(force);
        if self.stride == 2 {
            p.add(1).write(torque);
        }
    }
}

/// Hints the processor to load the cache line at `p` (no effect on any result; any address is
/// allowed, since a prefetch never faults).
#[inline(always)]
fn prefetch_line<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch only hints the cache; it never dereferences the address.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(p.cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Prefetches every cache line of `*p`: that of its first byte and, for a type wider than its
/// alignment, that of its last. A `Vec3` is 24 bytes aligned on 8, so one in four straddles two
/// lines; fetching only the first left those waiting on memory for their last component
/// (`docs/decisions.md`, "Both lines of a partner's vectors").
#[inline(always)]
fn prefetch_lines<T>(p: *const T) {
    prefetch_line(p);
    if std::mem::size_of::<T>() > std::mem::align_of::<T>() {
        prefetch_line(p.cast::<u8>().wrapping_add(std::mem::size_of::<T>() - 1));
    }
}

/// [`prefetch_lines`] of `v[i]`.
#[inline(always)]
fn prefetch<T>(v: &[T], i: usize) {
    prefetch_lines(v.as_ptr().wrapping_add(i));
}

/// Prefetches what [`own_pairs`] will read of the partners of particle `a` and where it will
/// add their shares.
#[inline(always)]
fn prefetch_partners<T: TangentialLaw, const PREDICTED: bool>(
    inp: &ForceInputs<'_>,
    list: &NeighborList,
    slots: SlotWriter,
    shares: BlockShares,
    a: usize,
) {
    let single = inp.table.n_materials() == 1;
    for &e in list.of(a) {
        prefetch_partner::<T, PREDICTED>(inp, slots, shares, e, single);
    }
}

/// Prefetches what a pass will read of the partner of entry `e` (its position, velocity,
/// radius, with friction its spin, with several materials its material, with predicted
/// dashpot velocities those) and where it will add the partner's share: its mirror slot, or
/// its force and torque in the block. `single`: the scene has one material.
#[inline(always)]
fn prefetch_partner<T: TangentialLaw, const PREDICTED: bool>(
    inp: &ForceInputs<'_>,
    slots: SlotWriter,
    shares: BlockShares,
    e: Entry,
    single: bool,
) {
    let b = e.j as usize;
    prefetch(inp.position, b);
    prefetch(inp.velocity, b);
    prefetch(inp.radius, b);
    if T::ACTIVE {
        prefetch(inp.angular_velocity, b);
    }
    if !single {
        prefetch(inp.material, b);
    }
    if let (true, Some((dv, dw))) = (PREDICTED, inp.damping) {
        prefetch(dv, b);
        if T::ACTIVE {
            prefetch(dw, b);
        }
    }
    if e.slot != INTRA {
        slots.prefetch(e.slot as usize);
    } else {
        shares.prefetch::<T>(b);
    }
}

/// Where a block's pass adds the shares of partners in the block (the block's forces and
/// torques), for prefetching only: nothing is read or written through it.
#[derive(Clone, Copy)]
struct BlockShares {
    lo: usize,
    f: *const Vec3,
    t: *const Vec3,
}

impl BlockShares {
    /// The shares of the block whose first particle is `lo` and whose forces and torques are
    /// `f` and `t`.
    fn new(lo: usize, f: &[Vec3], t: &[Vec3]) -> Self {
        BlockShares {
            lo,
            f: f.as_ptr(),
            t: t.as_ptr(),
        }
    }

    /// Prefetches the force and, with friction, the torque of particle `b` of the block. From
    /// N = 262144 on a block has 32768 particles, whose forces and torques (1.5 MB) do not stay
    /// in one core's L2 while its pairs are added.
    #[inline(always)]
    fn prefetch<T: TangentialLaw>(self, b: usize) {
        let m = b.wrapping_sub(self.lo);
        prefetch_lines(self.f.wrapping_add(m));
        if T::ACTIVE {
            prefetch_lines(self.t.wrapping_add(m));
        }
    }
}

/// What a pass found besides the forces.
#[derive(Debug, Clone, Copy)]
pub struct PassSummary {
    /// Largest overlap relative to the radius of a particle it touches.
    pub worst: f64,
    /// Whether every contact sum is finite.
    pub finite: bool,
    /// With `ForceInputs::sum_contact_forces`: Σ |f| over the pairs of positive overlap, added
    /// in list order, block after block (so on any path and thread count alike), and their
    /// number; zero otherwise.
    pub contact_force: f64,
    pub contacts: u64,
}

impl PassSummary {
    /// Both summaries together (`self` first).
    pub fn merge(self, o: PassSummary) -> PassSummary {
        PassSummary {
            worst: self.worst.max(o.worst),
            finite: self.finite && o.finite,
            contact_force: self.contact_force + o.contact_force,
            contacts: self.contacts + o.contacts,
        }
    }

    /// Adds the force `f` on a pair of overlap `overlap` to the contact sums.
    #[inline(always)]
    fn count_contact(&mut self, overlap: f64, f: &Vec3) {
        if overlap > 0.0 {
            self.contact_force += f.norm();
            self.contacts += 1;
        }
    }
}

/// Nothing found yet.
pub const CLEAN: PassSummary = PassSummary {
    worst: 0.0,
    finite: true,
    contact_force: 0.0,
    contacts: 0,
};

/// `v[i]` for an index the neighbour list keeps in range: partners are below n and images below
/// 27 (invariants of `NeighborList`), and [`pair_pass`] checks once that every per-particle
/// slice has length n and every per-pair slice one element per pair; a block's pairs are read
/// below their count (`lanes::Reader`).
#[inline(always)]
fn at<T: Copy>(v: &[T], i: usize) -> T {
    debug_assert!(i < v.len());
    // SAFETY: `i < v.len()` by the invariants above.
    unsafe { *v.get_unchecked(i) }
}

/// The velocities the pair {a, b} (internal indices) of branch vector `branch` sees.
#[inline(always)]
fn kinematics<T: TangentialLaw, const PREDICTED: bool>(
    inp: &ForceInputs<'_>,
    a: usize,
    b: usize,
    branch: Vec3,
) -> Kinematics {
    let affine = match &inp.velocity_gradient {
        Some(l) => l * branch,
        None => Vec3::zeros(),
    };
    let velocity = at(inp.velocity, a) - at(inp.velocity, b) + affine;
    let (ra, rb) = (at(inp.radius, a), at(inp.radius, b));
    let spin = |w: &[Vec3]| {
        if T::ACTIVE {
            at(w, a) * ra + at(w, b) * rb
        } else {
            Vec3::zeros()
        }
    };
    let own_spin = spin(inp.angular_velocity);
    let damping = match inp.damping {
        Some((dv, dw)) if PREDICTED => (at(dv, a) - at(dv, b) + affine, spin(dw)),
        _ => (velocity, own_spin),
    };
    Kinematics {
        velocity,
        spin: own_spin,
        damping,
    }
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

/// First sweep: every particle's own pairs into `force` (and `torque` with friction) and the
/// mirror slots; advances the springs. Returns the largest relative overlap, whether every
/// particle's sum of its own pairs is finite (which holds exactly when every pair's force is).
/// With `records` it refills that vector with the touching pairs sorted by (i, j), in its own
/// allocation: at N = 10⁶ the records take ~380 MB, and memory freshly mapped for them at every
/// recording step cost more than the step itself. `results` keeps the blocks' results from pass
/// to pass. The lane pass reads only the entries `active` keeps (all of them when it is not
/// valid), which its caller refreshes for the current positions (`ActiveEntries`). `active`,
/// `prefetch` and `vector` (the instructions the lane kernel is compiled for, capped at what the
/// processor has) change the speed only.
#[allow(clippy::too_many_arguments)]
pub fn pair_pass<N: NormalLaw, T: TangentialLaw, const PREDICTED: bool>(
    inp: &ForceInputs<'_>,
    list: &NeighborList,
    springs: &mut [Vec3],
    force: &mut [Vec3],
    torque: &mut [Vec3],
    mirrors: &mut Mirrors,
    records: Option<&mut Vec<ContactRecord>>,
    results: &mut BlockResults,
    active: &ActiveEntries,
    prefetch: Prefetch,
    vector: VectorUnit,
) -> PassSummary {
    let record = records.is_some();
    let n = force.len();
    let pairs = list.entries().len();
    // The lengths the unchecked indexing of the kernel relies on (see `at`).
    let per_particle = [
        inp.position.len(),
        inp.velocity.len(),
        inp.angular_velocity.len(),
        inp.radius.len(),
        inp.material.len(),
        inp.ids.len(),
        torque.len(),
    ];
    assert!(per_particle.iter().all(|&len| len == n) && list.offsets().len() == n + 1);
    if let Some((dv, dw)) = inp.damping {
        assert!(dv.len() == n && dw.len() == n);
    }
    assert_eq!(mirrors.len(), list.slot_count());
    assert_eq!(mirrors.with_torque(), T::ACTIVE);
    if T::ACTIVE {
        assert_eq!(springs.len(), pairs);
    }
    let block = list.block();
    let chunks = n.div_ceil(block);
    let bounds = |c: usize| (c * block, ((c + 1) * block).min(n));
    let spring_pieces = BlockSprings::new(T::ACTIVE.then_some(springs), list.offsets(), block);
    let slots = SlotWriter::new(mirrors);
    let prefetching = prefetch == Prefetch::Partners;
    type Piece<'s> = (usize, ((&'s mut [Vec3], &'s mut [Vec3]), &'s mut [Vec3]));
    let tail = Tail::new(chunks);
    let run = |(c, ((f, t), xi)): Piece<'_>| {
        tail.start();
        let (lo, hi) = bounds(c);
        let first = list.offsets()[lo] as usize;
        let pairs = list.offsets()[hi] as usize - first;
        let mut rec = BlockRecords::new(record, pairs);
        let mut summary = CLEAN;
        let mut at = 0;
        f.iter_mut().for_each(|x| *x = Vec3::zeros());
        if T::ACTIVE {
            t.iter_mut().for_each(|x| *x = Vec3::zeros());
        }
        if !record && lanes::pays_on(vector) && pairs >= lanes::LANES {
            let job = lanes::BlockJob {
                inp,
                list,
                springs: xi,
                block: Block { lo, f, t },
                slots,
                active: active.of_block(c, first),
                prefetching,
            };
            summary = lanes::block_pairs::<N, T, PREDICTED>(job, vector);
        } else {
            let shares = BlockShares::new(lo, f, t);
            for m in 0..f.len() {
                if prefetching && lo + m + PREFETCH_AHEAD < n {
                    let ahead = lo + m + PREFETCH_AHEAD;
                    prefetch_partners::<T, PREDICTED>(inp, list, slots, shares, ahead);
                }
                let len = list.of(lo + m).len();
                let xk = if T::ACTIVE {
                    &mut xi[at..at + len]
                } else {
                    &mut []
                };
                at += len;
                let block = Block { lo, f, t };
                let w = own_pairs::<N, T, PREDICTED>(
                    inp,
                    list,
                    m,
                    xk,
                    block,
                    slots,
                    record.then_some(&mut rec.records),
                    summary,
                );
                rec.close_particle();
                summary = w;
            }
        }
        tail.finish();
        (summary, rec)
    };
    let blocks = &mut results.0;
    force
        .par_chunks_mut(block)
        .zip(torque.par_chunks_mut(block))
        .zip(spring_pieces)
        .enumerate()
        .map(run)
        .collect_into_vec(blocks);
    let summary = blocks.iter().fold(CLEAN, |s, b| s.merge(b.0));
    if let Some(out) = records {
        in_id_order(blocks, block, inp.rank, out);
        // The blocks' own records are copies of `out` (~380 MB at N = 10⁶): freed now, not at
        // the next pass.
        blocks.clear();
    }
    summary
}

/// Whether [`pair_pass`] evaluates pairs side by side on `unit` (`lanes.rs`), the only reader
/// of [`ActiveEntries`].
pub fn evaluates_lanes(unit: VectorUnit) -> bool {
    lanes::pays_on(unit)
}

/// What each block of a [`pair_pass`] returned, kept from one pass to the next so that a step
/// allocates nothing (the vector is refilled in place).
#[derive(Debug, Clone, Default)]
pub struct BlockResults(Vec<(PassSummary, BlockRecords)>);

/// The contacts one block recorded: particle by particle in internal order, each particle's in
/// the order of its partners' ids.
#[derive(Debug, Clone)]
struct BlockRecords {
    records: Vec<ContactRecord>,
    /// `records[starts[m]..starts[m + 1]]` are the records of the block's particle m.
    starts: Vec<usize>,
}

impl BlockRecords {
    /// Room for `pairs` records when recording (a block records at most one per pair).
    fn new(record: bool, pairs: usize) -> Self {
        if !record {
            return BlockRecords {
                records: Vec::new(),
                starts: Vec::new(),
            };
        }
        BlockRecords {
            records: Vec::with_capacity(pairs),
            starts: vec![0],
        }
    }

    /// Ends the records of the particle just evaluated.
    fn close_particle(&mut self) {
        if !self.starts.is_empty() {
            self.starts.push(self.records.len());
        }
    }

    fn of(&self, m: usize) -> &[ContactRecord] {
        &self.records[self.starts[m]..self.starts[m + 1]]
    }
}

/// All recorded contacts sorted by (i, j): particle by particle in id order (`rank[id]` is the
/// internal index of particle id), each particle's already sorted by partner id, written over
/// `out` (whose allocation is kept when large enough). A gather, not a sort.
fn in_id_order(
    blocks: &[(PassSummary, BlockRecords)],
    block: usize,
    rank: &[u32],
    out: &mut Vec<ContactRecord>,
) {
    let n = rank.len();
    let of = |id: usize| {
        let k = rank[id] as usize;
        blocks[k / block].1.of(k % block)
    };
    // Pieces of ids, each copied by one task into its own range of the output.
    const PIECE: usize = 4096;
    let lengths: Vec<usize> = (0..n.div_ceil(PIECE))
        .into_par_iter()
        .map(|p| {
            (p * PIECE..((p + 1) * PIECE).min(n))
                .map(|id| of(id).len())
                .sum()
        })
        .collect();
    let total = lengths.iter().sum();
    out.clear();
    out.reserve(total);
    split_lengths(
        &mut out.spare_capacity_mut()[..total],
        lengths.iter().copied(),
    )
    .into_par_iter()
    .enumerate()
    .for_each(|(p, dst)| {
        let src = (p * PIECE..((p + 1) * PIECE).min(n)).flat_map(|id| of(id).iter());
        for (d, r) in dst.iter_mut().zip(src) {
            d.write(*r);
        }
    });
    // SAFETY: the pieces cover `out[..total]` exactly (their lengths are the record counts of
    // their ids), and each element was written above.
    unsafe { out.set_len(total) };
}

/// The forces and torques of one block of particles, `lo..lo + f.len()` in internal order.
struct Block<'s> {
    lo: usize,
    f: &'s mut [Vec3],
    t: &'s mut [Vec3],
}

impl Block<'_> {
    /// Where the block's forces and torques lie, for prefetching.
    fn shares(&self) -> BlockShares {
        BlockShares::new(self.lo, self.f, self.t)
    }

    /// Gives partner b of entry `e` the opposite of `force` and its torque: directly when b lies
    /// in this block, else through its mirror slot.
    #[inline(always)]
    fn add_partner<T: TangentialLaw>(
        &mut self,
        e: Entry,
        force: Vec3,
        torque_b: Vec3,
        slots: SlotWriter,
    ) {
        if e.slot == INTRA {
            let m = e.j as usize - self.lo;
            self.f[m] -= force;
            if T::ACTIVE {
                self.t[m] += torque_b;
            }
        } else {
            slots.write(e.slot as usize, -force, torque_b);
        }
    }
}

/// l = x_a − x_b, plus the offset of b's image, for entry `e` of particle a.
#[inline(always)]
fn branch(inp: &ForceInputs<'_>, a: usize, e: Entry) -> Vec3 {
    let mut l = at(inp.position, a) - at(inp.position, e.j as usize);
    if e.image() != ZERO_IMAGE {
        l += at(&inp.images[..], e.image() as usize);
    }
    l
}

/// Settles entry `e`, the `q`-th of `springs`, whose spheres of radii `ra`, `rb` lie |l|² = `d2`
/// apart and do not touch: its spring and mirror slot hold nothing. Coincident centres (d2 = 0)
/// have no normal, hence no force, but overlap by r_a + r_b, which this returns so that the
/// overlap limit stops the run instead of passing silently.
#[inline(always)]
fn settle_apart<T: TangentialLaw>(
    springs: &mut [Vec3],
    q: usize,
    e: Entry,
    d2: f64,
    (ra, rb): (f64, f64),
    slots: SlotWriter,
) -> Option<f64> {
    settle::<T>(springs, q, e, slots);
    (d2 == 0.0).then_some(ra + rb)
}

/// Sets the spring and the mirror slot of entry `e`, the `q`-th of `springs`, to nothing.
#[inline(always)]
fn settle<T: TangentialLaw>(springs: &mut [Vec3], q: usize, e: Entry, slots: SlotWriter) {
    if T::ACTIVE {
        springs[q] = Vec3::zeros();
    }
    if e.slot != INTRA {
        slots.write(e.slot as usize, Vec3::zeros(), Vec3::zeros());
    }
}

/// `overlap` relative to the smaller of the radii `ra`, `rb`: δ · (1 / min(r_a, r_b)), which
/// only feeds the overlap limit. It has the bits of δ · max(1/r_a, 1/r_b), the form the pass
/// used while it kept an array of 1/r: a correctly rounded 1/r never rises as r grows, so the
/// larger reciprocal is that of the smaller radius.
#[inline(always)]
fn relative_overlap(overlap: f64, ra: f64, rb: f64) -> f64 {
    overlap * (1.0 / ra.min(rb))
}

/// Evaluates the own pairs of the particle at `m` in `block`: their sum goes to its force and
/// torque, the opposite force and the partner's torque to the partner itself when it lies in
/// the same block, or to its mirror slot; returns `summary` (the block's so far) with the
/// largest overlap relative to the radius of either partner, whether the own sums are finite,
/// and the contact sums carried on.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn own_pairs<N: NormalLaw, T: TangentialLaw, const PREDICTED: bool>(
    inp: &ForceInputs<'_>,
    list: &NeighborList,
    m: usize,
    springs: &mut [Vec3],
    mut block: Block<'_>,
    slots: SlotWriter,
    mut record: Option<&mut Vec<ContactRecord>>,
    mut summary: PassSummary,
) -> PassSummary {
    let a = block.lo + m;
    let mut fs = Vec3::zeros();
    let mut ts = Vec3::zeros();
    let mut worst: f64 = summary.worst;
    let ra = inp.radius[a];
    // Stands in for the spring a frictionless pair does not have (the law never touches it).
    let mut no_spring = Vec3::zeros();
    let single = (inp.table.n_materials() == 1).then(|| inp.table.get(0, 0));
    for (q, &e) in list.of(a).iter().enumerate() {
        let b = e.j as usize;
        let branch = branch(inp, a, e);
        let rb = at(inp.radius, b);
        let recorded = |force: PairForce, spring: Vec3| ContactRecord {
            i: inp.ids[a],
            j: inp.ids[b],
            image: e.image(),
            force,
            spring,
        };
        let d2 = branch.norm_squared();
        if !ContactGeometry::touches(d2, ra, rb) {
            if let Some(overlap) = settle_apart::<T>(springs, q, e, d2, (ra, rb), slots) {
                worst = worst.max(relative_overlap(overlap, ra, rb));
                if let Some(rec) = record.as_deref_mut() {
                    let force = PairForce {
                        overlap,
                        ..PairForce::default()
                    };
                    rec.push(recorded(force, Vec3::zeros()));
                }
            }
            continue;
        }
        let g = ContactGeometry::unchecked(branch, d2, ra, rb);
        let params = match single {
            Some(p) => p,
            None => inp.table.get(inp.material[a], at(inp.material, b)),
        };
        let k = kinematics::<T, PREDICTED>(inp, a, b, branch);
        let out = pair::evaluate::<N, T, PREDICTED>(
            params,
            &g,
            &k,
            ra,
            rb,
            if T::ACTIVE {
                &mut springs[q]
            } else {
                &mut no_spring
            },
            inp.attraction,
            inp.slip_dt,
        );
        block.add_partner::<T>(e, out.force, out.torque_j, slots);
        worst = worst.max(relative_overlap(g.overlap, ra, rb));
        if inp.sum_contact_forces {
            summary.count_contact(out.overlap, &out.force);
        }
        fs += out.force;
        ts += out.torque_i;
        if let Some(rec) = record.as_deref_mut() {
            let spring = if T::ACTIVE { springs[q] } else { Vec3::zeros() };
            rec.push(recorded(out, spring));
        }
    }
    let Block { f, t, .. } = block;
    f[m] += fs;
    let mut finite = fs.iter().all(|v| v.is_finite());
    if T::ACTIVE {
        t[m] += ts;
        finite &= ts.iter().all(|v| v.is_finite());
    }
    summary.worst = worst;
    summary.finite &= finite;
    summary
}

/// Adds every particle's mirror slots to its force (and torque, with friction), then `body`
/// forces if given. The integrator's sweep does the same on the fly (`integrate::Completion`);
/// this is for evaluations that are not followed by one.
pub fn complete(
    list: &NeighborList,
    mirrors: &Mirrors,
    force: &mut [Vec3],
    torque: &mut [Vec3],
    body: Option<&BodyForces<'_>>,
) {
    let one = |k: usize, f: &mut Vec3, t: &mut Vec3| {
        let (s, e) = (
            list.mirror_offsets()[k] as usize,
            list.mirror_offsets()[k + 1] as usize,
        );
        mirrors.add_range(s, e, f, t);
        if let Some(b) = body {
            b.apply(k, f, t);
        }
    };
    force
        .par_chunks_mut(CHUNK)
        .zip(torque.par_chunks_mut(CHUNK))
        .enumerate()
        .with_min_len(COMPLETE_CHUNKS)
        .for_each(|(c, (f, t))| {
            let lo = c * CHUNK;
            for (m, (fk, tk)) in f.iter_mut().zip(t.iter_mut()).enumerate() {
                one(lo + m, fk, tk);
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_overlap_relative_to_the_smaller_radius_has_the_bits_of_the_larger_reciprocal() {
        // Radii over twelve decades, from a 64-bit LCG, and neighbours one ulp
        // apart, where the two reciprocals may round to the same value.
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..100_000 {
            let ra = 10f64.powf(12.0 * next() - 8.0);
            let rb = if next() < 0.2 {
                f64::from_bits(ra.to_bits() + 1)
            } else {
                10f64.powf(12.0 * next() - 8.0)
            };
            let overlap = (ra + rb) * next();
            let expected = overlap * (1.0 / ra).max(1.0 / rb);
            for (a, b) in [(ra, rb), (rb, ra)] {
                assert_eq!(
                    relative_overlap(overlap, a, b).to_bits(),
                    expected.to_bits(),
                    "overlap {overlap:e}, radii {a:e}, {b:e}"
                );
            }
        }
    }
}
