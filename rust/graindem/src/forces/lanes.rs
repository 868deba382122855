//! The first sweep over one block, [`LANES`] touching pairs at a time.
//!
//! A block's pairs are contiguous in the neighbour list. They are read in order; those that do
//! not touch are settled at once (nothing of theirs enters a sum), and the inputs of the next
//! [`LANES`] touching ones, whichever particles own them, are gathered into one lane each of a
//! set of arrays. One loop, which the compiler turns into vector instructions, takes every lane
//! through `contact::pair` up to Coulomb's test; the few pairs that slide are finished lane by
//! lane. The results are then added in list order, exactly as `own_pairs` adds them one by one.
//! Each pair sees the same IEEE operations and every sum runs in the same order, so the bits
//! are the same (`tests/lane_kernel_parity.rs`).
//!
//! Where one particle's pairs end is data the branch predictor cannot learn, so the reader and
//! the sums decide it without branches: a pair's owner is read from its entry, not found by
//! walking the rows, and the sums move on to the next particle by selecting where they are
//! added. Every pair read is written into the next lane, which is kept only if the pair
//! touches. Whether it touches is a branch only for settling the pairs apart (spring and
//! mirror slot zero): the pass reads only the entries that may touch (`ActiveEntries`), of
//! which few do not, so the branch is well predicted (`docs/decisions.md`).
//!
//! With the two-lane vectors of baseline x86-64 the gathers cost more than the arithmetic saves,
//! and the pass keeps to one by one. With AVX2 or AVX-512 the lanes serve frictionless pairs as
//! well (measurements in `docs/decisions.md`).

use super::{
    at, branch, kinematics, prefetch_partner, relative_overlap, settle, Block, BlockShares,
    ForceInputs, PassSummary, SlotWriter,
};
use crate::contact::geometry::ContactGeometry;
use crate::contact::pair::{self, Kinematics};
use crate::contact::tangential::{TangentialLaw, Trial};
use crate::contact::{NormalLaw, PairParams};
use crate::cpu::VectorUnit;
use crate::math::{all_finite, Vec3};
use crate::neighbor::{Entry, NeighborList};

/// Pairs evaluated side by side: two AVX-512 registers of `f64`, or four AVX2 ones. On an AMD
/// EPYC host sixteen ran S-Hertz 7 % faster than eight with AVX2, and 10 % with AVX-512; on an
/// Intel one, four to sixteen ran alike (`docs/decisions.md`).
pub const LANES: usize = 16;

/// How many pairs ahead of those it reads the lane reader asks for a partner's data and the
/// lines its share is added to (mirror slot, or force and torque in the block), when the pass
/// prefetches: after each batch, the partners of the pairs this far on in the block's reading
/// order. A pair's partner is mostly a near neighbour in the internal order, but beyond the
/// caches it has not yet been read as an owner, so its lines come from memory. Counting pairs
/// instead of walking the rows eight particles ahead (the earlier way, which prefetched the
/// same lines) needs no loop over the rows: S-Hertz on one thread ran in 0.94 of the time at
/// N = 10⁶ and 0.93 at 262144; 16 or 64 pairs ahead ran 1.03 of the time of 32 at 10⁶, and 20
/// or 64 ran as 32 once both lines of a straddling vector were fetched (`docs/decisions.md`).
const PREFETCH_ENTRIES: usize = 32;

/// One `f64` per lane.
type Lane = [f64; LANES];

/// One vector per lane, component by component.
#[derive(Debug, Clone, Copy, Default)]
struct Lane3([Lane; 3]);

impl Lane3 {
    #[inline(always)]
    fn get(&self, l: usize) -> Vec3 {
        Vec3::new(self.0[0][l], self.0[1][l], self.0[2][l])
    }

    #[inline(always)]
    fn set(&mut self, l: usize, v: Vec3) {
        self.0[0][l] = v.x;
        self.0[1][l] = v.y;
        self.0[2][l] = v.z;
    }
}

/// [`PairParams`], one set per lane.
#[derive(Debug, Clone, Copy, Default)]
struct LaneParams {
    stiffness: Lane,
    damping: Lane,
    tangential_stiffness: Lane,
    tangential_damping: Lane,
    friction_static: Lane,
    friction_dynamic: Lane,
}

impl LaneParams {
    #[inline(always)]
    fn get(&self, l: usize) -> PairParams {
        PairParams {
            stiffness: self.stiffness[l],
            damping: self.damping[l],
            tangential_stiffness: self.tangential_stiffness[l],
            tangential_damping: self.tangential_damping[l],
            friction_static: self.friction_static[l],
            friction_dynamic: self.friction_dynamic[l],
        }
    }

    #[inline(always)]
    fn set(&mut self, l: usize, p: &PairParams) {
        self.stiffness[l] = p.stiffness;
        self.damping[l] = p.damping;
        self.tangential_stiffness[l] = p.tangential_stiffness;
        self.tangential_damping[l] = p.tangential_damping;
        self.friction_static[l] = p.friction_static;
        self.friction_dynamic[l] = p.friction_dynamic;
    }
}

/// What [`kernel`] reads: per lane, the branch vector and its square, the radii, the
/// kinematics, the spring and the pair's parameters.
#[derive(Debug, Clone, Copy, Default)]
struct Inputs {
    branch: Lane3,
    /// |l|².
    d2: Lane,
    ra: Lane,
    rb: Lane,
    velocity: Lane3,
    spin: Lane3,
    damping_velocity: Lane3,
    damping_spin: Lane3,
    spring: Lane3,
    params: LaneParams,
}

/// What [`kernel`] writes: per lane, the overlap, the force on a, both torques and the
/// advanced spring.
#[derive(Debug, Clone, Copy, Default)]
struct Outputs {
    overlap: Lane,
    /// The overlap relative to the smaller radius ([`relative_overlap`]), one division per
    /// lane.
    relative: Lane,
    force: Lane3,
    torque_a: Lane3,
    torque_b: Lane3,
    spring: Lane3,
    /// What Coulomb's limit needs, for the pairs that slide.
    stick: LaneStick,
}

/// [`pair::Stick`] without its trial spring (that is `Outputs::spring` until the limit is
/// applied), one per lane.
#[derive(Debug, Clone, Copy, Default)]
struct LaneStick {
    normal: Lane3,
    normal_force: Lane,
    trial_force: Lane3,
    damping_velocity: Lane3,
    tangential_stiffness: Lane,
}

/// Every lane of `i` through [`pair::evaluate`], with Coulomb's limit applied afterwards, lane
/// by lane, to the pairs that slide (few do in a dense packing, and computing the sliding force
/// in every lane would cost four divisions and a root).
#[inline(always)]
fn kernel<N: NormalLaw, T: TangentialLaw, const PREDICTED: bool>(
    i: &Inputs,
    inp: &ForceInputs<'_>,
    o: &mut Outputs,
) {
    let mut sliding = [false; LANES];
    for l in 0..LANES {
        let branch = i.branch.get(l);
        let (ra, rb) = (i.ra[l], i.rb[l]);
        let g = ContactGeometry::unchecked(branch, i.d2[l], ra, rb);
        let k = Kinematics {
            velocity: i.velocity.get(l),
            spin: i.spin.get(l),
            damping: (i.damping_velocity.get(l), i.damping_spin.get(l)),
        };
        let s = pair::stick::<N, T, PREDICTED>(
            &i.params.get(l),
            &g,
            &k,
            &i.spring.get(l),
            inp.attraction,
            inp.slip_dt,
        );
        let out = pair::outcome::<T>(&s, s.trial.force, ra, rb);
        o.overlap[l] = g.overlap;
        o.relative[l] = relative_overlap(g.overlap, ra, rb);
        o.force.set(l, out.force);
        if T::ACTIVE {
            o.torque_a.set(l, out.torque_i);
            o.torque_b.set(l, out.torque_j);
            o.spring.set(l, s.trial.spring);
            sliding[l] = s.trial.slides;
            o.stick.normal.set(l, s.normal);
            o.stick.normal_force[l] = s.normal_force;
            o.stick.trial_force.set(l, s.trial.force);
            o.stick.damping_velocity.set(l, s.damping_velocity);
            o.stick.tangential_stiffness[l] = s.tangential_stiffness;
        }
    }
    if T::ACTIVE {
        for l in 0..LANES {
            if sliding[l] {
                slide_lane::<T>(i, o, l);
            }
        }
    }
}

/// Lane `l` of `o` for a pair that slides: `tangential::slip`'s spring and force.
#[inline(never)]
fn slide_lane<T: TangentialLaw>(i: &Inputs, o: &mut Outputs, l: usize) {
    let s = pair::Stick {
        normal: o.stick.normal.get(l),
        overlap: o.overlap[l],
        normal_force: o.stick.normal_force[l],
        trial: Trial {
            spring: o.spring.get(l),
            force: o.stick.trial_force.get(l),
            slides: true,
        },
        damping_velocity: o.stick.damping_velocity.get(l),
        tangential_stiffness: o.stick.tangential_stiffness[l],
    };
    let (spring, f_t) = pair::coulomb::<T>(&s, &i.params.get(l));
    let out = pair::outcome::<T>(&s, f_t, i.ra[l], i.rb[l]);
    o.spring.set(l, spring);
    o.force.set(l, out.force);
    o.torque_a.set(l, out.torque_i);
    o.torque_b.set(l, out.torque_j);
}

/// The running sums of the particle whose pairs are being added.
struct Sums {
    /// Internal index of the particle.
    a: usize,
    force: Vec3,
    torque: Vec3,
    summary: PassSummary,
}

impl Sums {
    /// Moves the sums on to particle `a` (≥ the current one, or the block's end). When `a` is
    /// another particle, the sums are added to the current one's force and torque in `block`
    /// and start again from zero; when it is the same, they are added into `spare` instead and
    /// kept, so that no branch need decide it. The particles skipped in between have no touching
    /// pair, and adding their zero sums would change nothing: a force that starts at +0 and
    /// is only added to is never −0. The compiler may still emit a branch here (rustc 1.95 does
    /// for AVX-512, since nothing reads `spare`); forcing the select ran slower
    /// (`docs/decisions.md`).
    #[inline(always)]
    fn switch<T: TangentialLaw>(&mut self, a: usize, block: &mut Block<'_>, spare: &mut [Vec3; 2]) {
        let next = a != self.a;
        let m = self.a - block.lo;
        debug_assert!(m < block.f.len());
        let spare = spare.as_mut_ptr();
        let f = std::hint::select_unpredictable(next, block.f.as_mut_ptr().wrapping_add(m), spare);
        let t = std::hint::select_unpredictable(
            next,
            block.t.as_mut_ptr().wrapping_add(m),
            spare.wrapping_add(1),
        );
        // SAFETY: `m` is in the block (`self.a` runs from its first particle to its last), and
        // `spare` holds two vectors.
        unsafe {
            *f += self.force;
            if T::ACTIVE {
                *t += self.torque;
            }
        }
        let zero = Vec3::zeros();
        self.force = std::hint::select_unpredictable(next, zero, self.force);
        self.torque = std::hint::select_unpredictable(next, zero, self.torque);
        self.a = a;
    }
}

/// Whether every force (and torque, with friction) of `block` is finite, tested once the
/// block's pairs are added, without a branch per value. It holds when every sum of a
/// particle's own pairs is finite, and also catches a total that overflows only once a
/// partner's share is added.
fn finite<T: TangentialLaw>(block: &Block<'_>) -> bool {
    all_finite(block.f) && (!T::ACTIVE || all_finite(block.t))
}

/// Whether the pass evaluates pairs side by side on `unit`. It needs AVX2 at least: with the
/// two-lane vectors of baseline x86-64 the gathers cost more than the arithmetic saves.
pub(super) fn pays_on(unit: VectorUnit) -> bool {
    unit.at_most() >= VectorUnit::Avx2
}

/// One block's share of the first sweep.
pub(super) struct BlockJob<'s, 'a> {
    pub inp: &'s ForceInputs<'a>,
    pub list: &'s NeighborList,
    /// The block's springs, in list order.
    pub springs: &'s mut [Vec3],
    pub block: Block<'s>,
    pub slots: SlotWriter,
    /// The block's entries that may touch (indices from its first entry, in list order), or
    /// `None` to read them all (`super::ActiveEntries`).
    pub active: Option<&'s [u32]>,
    /// Whether to prefetch partners (see [`super::Prefetch`]).
    pub prefetching: bool,
}

/// The own pairs of every particle of the job's block (as `own_pairs` evaluates them one
/// particle after the other, without records): sums into the block's forces and torques,
/// opposite forces into the block or the mirror slots, springs advanced, compiled for `unit`
/// or the widest unit of this processor below it. The pass calls it where [`pays_on`] holds;
/// elsewhere it gives the same bits, compiled for the baseline processor.
pub(super) fn block_pairs<N: NormalLaw, T: TangentialLaw, const PREDICTED: bool>(
    job: BlockJob<'_, '_>,
    unit: VectorUnit,
) -> PassSummary {
    match unit.at_most() {
        // SAFETY (both arms): `at_most` returns only units the processor has.
        #[cfg(target_arch = "x86_64")]
        VectorUnit::Avx512 => unsafe { block_pairs_avx512::<N, T, PREDICTED>(job) },
        #[cfg(target_arch = "x86_64")]
        VectorUnit::Avx2 => unsafe { block_pairs_avx2::<N, T, PREDICTED>(job) },
        _ => lane_sweep::<N, T, PREDICTED>(job),
    }
}

/// [`lane_sweep`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn block_pairs_avx2<N: NormalLaw, T: TangentialLaw, const PREDICTED: bool>(
    job: BlockJob<'_, '_>,
) -> PassSummary {
    lane_sweep::<N, T, PREDICTED>(job)
}

/// [`lane_sweep`] compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl")]
fn block_pairs_avx512<N: NormalLaw, T: TangentialLaw, const PREDICTED: bool>(
    job: BlockJob<'_, '_>,
) -> PassSummary {
    lane_sweep::<N, T, PREDICTED>(job)
}

/// The body of [`block_pairs`], inlined into the function compiled for the vector unit.
///
/// A pair apart is settled as the list is read (its spring and mirror slot set to zero), and
/// only touching pairs keep their lane, so the lanes hold touching pairs only, in list order;
/// nothing of a pair apart enters a sum.
/// Each batch is gathered while the one before it is evaluated, so that the kernel's
/// vector loads do not wait on the gather's scalar stores (a load that spans several pending
/// stores cannot be forwarded from them).
#[inline(always)]
fn lane_sweep<N: NormalLaw, T: TangentialLaw, const PREDICTED: bool>(
    job: BlockJob<'_, '_>,
) -> PassSummary {
    let BlockJob {
        inp,
        list,
        springs,
        mut block,
        slots,
        active,
        prefetching,
    } = job;
    let hi = block.lo + block.f.len();
    let all = (list.offsets()[hi] - list.offsets()[block.lo]) as usize;
    let mut reader = Reader {
        list,
        first: list.offsets()[block.lo] as usize,
        lo: block.lo,
        entries: &list.entries()[list.offsets()[block.lo] as usize..list.offsets()[hi] as usize],
        active,
        next: 0,
        end: active.map_or(all, <[u32]>::len),
        prefetching,
        prefetched: 0,
        single: inp.table.n_materials() == 1,
        shares: block.shares(),
        worst: 0.0,
        spare: [Vec3::zeros(); 2],
    };
    let mut sets = [Inputs::default(); 2];
    if reader.single {
        for set in &mut sets {
            for l in 0..LANES {
                set.params.set(l, inp.table.get(0, 0));
            }
        }
    }
    let mut pairs = [[(0usize, 0usize); LANES]; 2];
    let mut counts = [0usize; 2];
    let mut o = Outputs::default();
    let mut sums = Sums {
        a: block.lo,
        force: Vec3::zeros(),
        torque: Vec3::zeros(),
        summary: super::CLEAN,
    };
    reader.prefetch_ahead::<T, PREDICTED>(inp, slots);
    counts[0] = reader.gather::<T, PREDICTED>(inp, springs, slots, &mut sets[0], &mut pairs[0]);
    let mut now = 0;
    while counts[now] > 0 {
        let next = 1 - now;
        counts[next] =
            reader.gather::<T, PREDICTED>(inp, springs, slots, &mut sets[next], &mut pairs[next]);
        kernel::<N, T, PREDICTED>(&sets[now], inp, &mut o);
        for (l, &(q, a)) in pairs[now][..counts[now]].iter().enumerate() {
            sums.switch::<T>(a, &mut block, &mut reader.spare);
            scatter::<T>(&o, l, q, &reader, springs, &mut block, slots, &mut sums);
        }
        for &relative in &o.relative[..counts[now]] {
            sums.summary.worst = sums.summary.worst.max(relative);
        }
        // In lane order, hence list order, as the scatter adds; once per batch, so that a pass
        // that does not sum does not test it per pair.
        if inp.sum_contact_forces {
            for l in 0..counts[now] {
                sums.summary.count_contact(o.overlap[l], &o.force.get(l));
            }
        }
        now = next;
    }
    sums.switch::<T>(hi, &mut block, &mut reader.spare);
    sums.summary.worst = sums.summary.worst.max(reader.worst);
    sums.summary.finite = finite::<T>(&block);
    sums.summary
}

/// Reads a block's part of the neighbour list, pair by pair.
struct Reader<'l> {
    list: &'l NeighborList,
    /// Index in the list of the block's first pair.
    first: usize,
    /// The block's first particle.
    lo: usize,
    /// The block's pairs.
    entries: &'l [Entry],
    /// The pairs to read (indices into `entries`), or `None` for all of them.
    active: Option<&'l [u32]>,
    /// The next pair to read, and the number of pairs to read (in the numbering of `active`).
    next: usize,
    end: usize,
    /// Whether the reader prefetches the partners of the pairs [`PREFETCH_ENTRIES`] ahead of
    /// those it reads, and the pairs (in the numbering of `active`) up to which it has.
    prefetching: bool,
    prefetched: usize,
    /// Whether the scene has one material (its parameters are set in every lane once).
    single: bool,
    /// Where the pairs add the shares of partners in the block, for prefetching.
    shares: BlockShares,
    /// The largest relative overlap of coincident centres met so far (see `own_pairs`).
    worst: f64,
    /// Where the sums of a particle not yet finished go (nothing reads it).
    spare: [Vec3; 2],
}

impl Reader<'_> {
    /// Prefetches the partners of the pairs up to [`PREFETCH_ENTRIES`] beyond the next one to
    /// read that it has not prefetched yet, when prefetching: before the first batch and after
    /// each one.
    #[inline(always)]
    fn prefetch_ahead<T: TangentialLaw, const PREDICTED: bool>(
        &mut self,
        inp: &ForceInputs<'_>,
        slots: SlotWriter,
    ) {
        if self.prefetching {
            let to = (self.next + PREFETCH_ENTRIES).min(self.end);
            self.prefetch::<T, PREDICTED>(inp, slots, self.prefetched..to);
            self.prefetched = to;
        }
    }

    /// Prefetches the partners of the pairs `ks` (in the reading order) and where their shares go.
    #[inline(always)]
    fn prefetch<T: TangentialLaw, const PREDICTED: bool>(
        &self,
        inp: &ForceInputs<'_>,
        slots: SlotWriter,
        ks: std::ops::Range<usize>,
    ) {
        for k in ks {
            let e = at(self.entries, self.entry(k));
            prefetch_partner::<T, PREDICTED>(inp, slots, self.shares, e, self.single);
        }
    }

    /// Fills the lanes of `set` with the next touching pairs, noting in `pairs` each lane's
    /// pair (its index in the block's springs) and owner; settles the pairs apart. Returns the
    /// number of lanes filled: fewer than [`LANES`] only at the end.
    #[inline(always)]
    fn gather<T: TangentialLaw, const PREDICTED: bool>(
        &mut self,
        inp: &ForceInputs<'_>,
        springs: &mut [Vec3],
        slots: SlotWriter,
        set: &mut Inputs,
        pairs: &mut [(usize, usize); LANES],
    ) -> usize {
        let offsets = self.list.offsets();
        let mut l = 0;
        while l < LANES && self.next < self.end {
            let q = self.entry(self.next);
            self.next += 1;
            let e = at(self.entries, q);
            let a = self.lo + e.owner_in_block();
            debug_assert!(
                (offsets[a] as usize - self.first..offsets[a + 1] as usize - self.first)
                    .contains(&q)
            );
            let b = e.j as usize;
            let branch = branch(inp, a, e);
            let (ra, rb) = (at(inp.radius, a), at(inp.radius, b));
            let d2 = branch.norm_squared();
            let touching = ContactGeometry::touches(d2, ra, rb);
            let k = kinematics::<T, PREDICTED>(inp, a, b, branch);
            set.branch.set(l, branch);
            set.d2[l] = d2;
            set.ra[l] = ra;
            set.rb[l] = rb;
            set.velocity.set(l, k.velocity);
            if T::ACTIVE {
                set.spin.set(l, k.spin);
                set.spring.set(l, at(springs, q));
            }
            if PREDICTED {
                set.damping_velocity.set(l, k.damping.0);
                set.damping_spin.set(l, k.damping.1);
            }
            if !self.single {
                let p = inp.table.get(at(inp.material, a), at(inp.material, b));
                set.params.set(l, p);
            }
            if !touching {
                settle::<T>(springs, q, e, slots);
            }
            if d2 == 0.0 {
                self.worst = self.worst.max(relative_overlap(ra + rb, ra, rb));
            }
            pairs[l] = (q, a);
            l += touching as usize;
        }
        self.prefetch_ahead::<T, PREDICTED>(inp, slots);
        l
    }

    /// The index in `entries` of the `k`-th pair to read.
    #[inline(always)]
    fn entry(&self, k: usize) -> usize {
        match self.active {
            Some(active) => at(active, k) as usize,
            None => k,
        }
    }
}

/// Adds lane `l` of `o`, the result of the touching pair `q` (index in the block's springs), to
/// the owner's sums, the partner and the spring, as `own_pairs` adds a pair. The pair's relative
/// overlap is taken into the summary once per batch.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scatter<T: TangentialLaw>(
    o: &Outputs,
    l: usize,
    q: usize,
    reader: &Reader<'_>,
    springs: &mut [Vec3],
    block: &mut Block<'_>,
    slots: SlotWriter,
    sums: &mut Sums,
) {
    let e = at(reader.entries, q);
    let force = o.force.get(l);
    if T::ACTIVE {
        springs[q] = o.spring.get(l);
    }
    block.add_partner::<T>(e, force, o.torque_b.get(l), slots);
    sums.force += force;
    if T::ACTIVE {
        sums.torque += o.torque_a.get(l);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::tangential::MindlinTangential;

    /// Adds `pairs` (owner, force; the torque is half the force) as the lane pass does, to a
    /// block of `n` particles starting at `lo`.
    fn summed(lo: usize, n: usize, pairs: &[(usize, Vec3)]) -> (Vec<Vec3>, Vec<Vec3>, bool) {
        let (mut f, mut t) = (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n]);
        let mut block = Block {
            lo,
            f: &mut f,
            t: &mut t,
        };
        let mut spare = [Vec3::zeros(); 2];
        let mut sums = Sums {
            a: lo,
            force: Vec3::zeros(),
            torque: Vec3::zeros(),
            summary: crate::forces::CLEAN,
        };
        for &(a, force) in pairs {
            sums.switch::<MindlinTangential>(a, &mut block, &mut spare);
            sums.force += force;
            sums.torque += force * 0.5;
        }
        sums.switch::<MindlinTangential>(lo + n, &mut block, &mut spare);
        let finite = finite::<MindlinTangential>(&block);
        (f, t, finite)
    }

    #[test]
    fn sums_reach_their_own_particle_in_order_and_flag_what_is_not_finite() {
        let v = |x: f64| Vec3::new(x, -x, 0.5 * x);
        // Particles 10..16; 11 and 15 have no pair, 16 is past the block's end.
        let pairs = [
            (10, v(0.1)),
            (10, v(0.2)),
            (10, v(0.7)),
            (12, v(1e-17)),
            (13, v(3.0)),
            (13, v(-3.0)),
            (13, v(1e-16)),
            (14, v(5.0)),
        ];
        let (f, t, finite) = summed(10, 6, &pairs);
        assert!(finite);
        for (m, (fm, tm)) in f.iter().zip(&t).enumerate() {
            let mut expected = Vec3::zeros();
            for (_, force) in pairs.iter().filter(|p| p.0 == 10 + m) {
                expected += force;
            }
            assert_eq!(*fm, expected, "force of particle {}", 10 + m);
            assert_eq!(*tm, expected * 0.5, "torque of particle {}", 10 + m);
        }
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            let mut with_bad = pairs;
            with_bad[5].1.y = bad;
            assert!(!summed(10, 6, &with_bad).2, "{bad} passed as finite");
        }
        // A sum that overflows only at its last term.
        let big = Vec3::new(f64::MAX, 0.0, 0.0);
        assert!(!summed(0, 2, &[(1, big), (1, big)]).2);
        assert!(summed(0, 2, &[(0, big), (1, big)]).2);
    }
}
