//! Neighbour search: the pairs of particles whose surfaces are closer than a skin, rebuilt only
//! when the motion since the last build could have brought a missed pair into contact.
//!
//! Rebuild criterion: with Δ the largest displacement of a particle relative to the affine field
//! since the build and F = h h_build⁻¹ the box deformation since then, a pair further apart than
//! r_i + r_j + skin at the build can touch only if 2Δ + ‖F − I‖ (2 r_max + skin) > skin.
//!
//! Candidates come from cells no narrower than the interaction range 2 r_max + skin, in
//! fractional coordinates so that a sheared box works too; with few particles, or a box too small
//! for three cells a side, all pairs are tested.
//!
//! Internal order. At each build the particles are sorted by the Morton index of their cell (ties
//! by particle id), so that the particles of a cell, and mostly those of neighbouring cells, sit
//! next to each other in memory: the force pass then walks memory nearly in order whatever the
//! size of the scene. The caller keeps the particle arrays in this order ([`spatial_order`]
//! returns the permutation) and translates back to particle ids at its boundary.
//!
//! Each pair {a, b} belongs to the particle with the smaller id, a: it is listed once, among a's
//! entries (sorted by the id of b), with the image of b (branch vector l = x_a − x_b + h·image)
//! and, when b lies in another block ([`block_size`]), the index of a slot among b's *mirror
//! slots*. The force pass evaluates the pair from a and adds the result to a's sum; the opposite
//! force goes directly to b when both are in one block, else into that slot, and b adds its slots
//! in the order of its partners' ids. So every pair is evaluated once and every slot is written by
//! exactly one pair. Each particle's sum runs in an order fixed by the list (its block's pairs in
//! list order, then its mirror slots by partner id), which does not depend on the number of
//! threads. It does depend on the internal order (which pairs share a block, and in which order a
//! block adds them), so the round-off of a run follows the build schedule: a restart rebuilds the
//! same order from the saved reference positions and continues bit for bit.

use rayon::prelude::*;

use crate::error::{invalid, Result};
use crate::math::{norm_bound, Mat3, Vec3};
use crate::periodic_box::{Boundary, PeriodicBox};

/// Below this many particles the all-pairs search is used.
const BRUTE_FORCE_BELOW: usize = 64;

/// Index of the zero image in [`image_index`] (images are −1, 0 or 1 per axis).
pub const ZERO_IMAGE: u32 = 13;

/// The fewest particles per block of the internal order ([`block_size`]).
pub const MIN_BLOCK: usize = 512;

/// The most particles per block of the internal order ([`block_size`]).
pub const MAX_BLOCK: usize = 32768;

/// Particles per block of the internal order of a list of `n` particles: the largest power of
/// two not above n/8, within [`MIN_BLOCK`, `MAX_BLOCK`]. A pair whose two particles lie in the
/// same block is evaluated and summed entirely by that block's task; only pairs between blocks
/// go through a mirror slot. A function of n alone, so that the summation order does not depend
/// on the number of threads; at least eight blocks from n = 4096 on, so that two threads share
/// a pass evenly; larger blocks beyond that, since each has fewer pairs across its surface per
/// particle (`docs/decisions.md`, "Blocks that grow with the scene").
pub fn block_size(n: usize) -> usize {
    (1usize << (n / 8).max(1).ilog2()).clamp(MIN_BLOCK, MAX_BLOCK)
}

/// The slot of a pair inside one block (it has no mirror slot).
pub const INTRA: u32 = u32::MAX;

/// The 27 images (n_x, n_y, n_z) ∈ {−1, 0, 1}³, indexed by [`image_index`].
pub fn image_index(image: [i32; 3]) -> u32 {
    ((image[0] + 1) + 3 * (image[1] + 1) + 9 * (image[2] + 1)) as u32
}

/// Inverse of [`image_index`].
pub fn image_of(index: u32) -> [i32; 3] {
    let k = index as i32;
    [k % 3 - 1, (k / 3) % 3 - 1, k / 9 - 1]
}

/// One pair {a, b} in the list of its first particle a: the partner b (internal index), the
/// image of b relative to a, and b's mirror slot that receives the force on b.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Entry {
    pub j: u32,
    /// The image of b (`image_index`, below [`IMAGE_BITS`] bits) and, above them, a's place in
    /// its block ([`block_size`]).
    packed: u32,
    /// Index of the mirror slot (in `NeighborList::mirror_offsets` numbering), or [`INTRA`]
    /// when a and b lie in the same block ([`block_size`]).
    pub slot: u32,
}

impl Entry {
    /// Index of the image of b relative to a, see [`image_index`].
    #[inline(always)]
    pub fn image(self) -> u32 {
        self.packed & ((1 << IMAGE_BITS) - 1)
    }

    /// The place of the entry's first particle a in its block (a − the block's first).
    #[inline(always)]
    pub fn owner_in_block(self) -> usize {
        (self.packed >> IMAGE_BITS) as usize
    }
}

/// Bits of [`Entry`]'s packed field that hold the image (27 images need 5).
const IMAGE_BITS: u32 = 8;
const _: () = assert!(27 <= 1 << IMAGE_BITS && (MAX_BLOCK as u64) << IMAGE_BITS <= 1 << 32);

/// How candidates are found.
#[derive(Debug, Clone)]
enum Search {
    AllPairs,
    Cells {
        dims: [usize; 3],
        periodic: bool,
        /// For every cell (x fastest), the range of internal indices of its particles.
        start: Vec<u32>,
        end: Vec<u32>,
        cell_of: Vec<u32>,
    },
}

/// A spatial ordering of the particles, to be applied by the caller before [`NeighborList::build`].
#[derive(Debug, Clone)]
pub struct SpatialOrder {
    /// `source[k]` is the current index of the particle that goes to place k.
    pub source: Vec<u32>,
    search: Search,
    range: f64,
}

/// Spreads the low 21 bits of `v` to every third bit.
fn interleave(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | x << 32) & 0x1f00000000ffff;
    x = (x | x << 16) & 0x1f0000ff0000ff;
    x = (x | x << 8) & 0x100f00f00f00f00f;
    x = (x | x << 4) & 0x10c30c30c30c30c3;
    (x | x << 2) & 0x1249249249249249
}

/// Morton (Z-order) index of cell `c`: the bits of its three coordinates interleaved, x lowest.
fn morton(c: [usize; 3]) -> u64 {
    interleave(c[0] as u64) | interleave(c[1] as u64) << 1 | interleave(c[2] as u64) << 2
}

fn bounding_box(position: &[Vec3]) -> (Vec3, Vec3) {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for x in position {
        lo = lo.inf(x);
        hi = hi.sup(x);
    }
    (lo, hi)
}

/// The order in which the particles should be stored for the next build: by Morton index of
/// their cell, then by id. `ids[k]` is the id of the particle at index k. Fails when a periodic
/// box is narrower than twice the interaction range 2 r_max + skin.
pub fn spatial_order(
    position: &[Vec3],
    radius: &[f64],
    ids: &[u32],
    boundary: &Boundary,
    skin: f64,
) -> Result<SpatialOrder> {
    let n = position.len();
    let r_max = radius.iter().cloned().fold(0.0, f64::max);
    let range = 2.0 * r_max + skin;
    let by_id = || {
        let mut s: Vec<u32> = (0..n as u32).collect();
        s.sort_unstable_by_key(|&k| ids[k as usize]);
        s
    };
    let (dims, periodic, coords): ([usize; 3], bool, Vec<Vec3>) = match boundary {
        Boundary::Periodic(b) => {
            check_box_width(b, range)?;
            let w = b.perpendicular_widths();
            // Cells no narrower than the range, and at most ~8 per particle along the grid (a
            // box far larger than the particles would otherwise ask for more cells than memory
            // holds; wider cells find the same pairs).
            let cap = ((8 * n) as f64).cbrt().ceil().max(3.0);
            let dims = [
                (w[0] / range).floor().min(cap) as usize,
                (w[1] / range).floor().min(cap) as usize,
                (w[2] / range).floor().min(cap) as usize,
            ];
            if n < BRUTE_FORCE_BELOW || dims.iter().any(|&d| d < 3) {
                return Ok(SpatialOrder {
                    source: by_id(),
                    search: Search::AllPairs,
                    range,
                });
            }
            (
                dims,
                true,
                position.par_iter().map(|x| b.fractional(x)).collect(),
            )
        }
        Boundary::Open => {
            if n < BRUTE_FORCE_BELOW {
                return Ok(SpatialOrder {
                    source: by_id(),
                    search: Search::AllPairs,
                    range,
                });
            }
            let (lo, hi) = bounding_box(position);
            let ext = hi - lo;
            // At most ~8 cells per particle along the grid.
            let cap = ((8 * n) as f64).cbrt().ceil().max(1.0);
            let mut dims = [1usize; 3];
            for a in 0..3 {
                dims[a] = ((ext[a] / range).floor()).clamp(1.0, cap) as usize;
            }
            let coords = position
                .iter()
                .map(|x| {
                    let mut s = Vec3::zeros();
                    for a in 0..3 {
                        s[a] = if ext[a] > 0.0 {
                            (x[a] - lo[a]) / ext[a]
                        } else {
                            0.0
                        };
                    }
                    s
                })
                .collect();
            (dims, false, coords)
        }
    };
    let cell = |s: &Vec3| {
        let mut c = [0usize; 3];
        for a in 0..3 {
            let k = (s[a] * dims[a] as f64).floor() as isize;
            c[a] = k.clamp(0, dims[a] as isize - 1) as usize;
        }
        c
    };
    let mut keys: Vec<(u64, u32, u32)> = coords
        .par_iter()
        .enumerate()
        .map(|(k, s)| (morton(cell(s)), ids[k], k as u32))
        .collect();
    keys.par_sort_unstable();
    let n_cells = dims[0] * dims[1] * dims[2];
    let mut start = vec![0u32; n_cells];
    let mut end = vec![0u32; n_cells];
    let mut cell_of = vec![0u32; n];
    let linear = |c: [usize; 3]| ((c[2] * dims[1] + c[1]) * dims[0] + c[0]) as u32;
    let source: Vec<u32> = keys.iter().map(|k| k.2).collect();
    for (place, &k) in source.iter().enumerate() {
        let c = linear(cell(&coords[k as usize]));
        cell_of[place] = c;
        if place == 0 || cell_of[place - 1] != c {
            start[c as usize] = place as u32;
        }
        end[c as usize] = place as u32 + 1;
    }
    Ok(SpatialOrder {
        source,
        search: Search::Cells {
            dims,
            periodic,
            start,
            end,
            cell_of,
        },
        range,
    })
}

/// Refuses a periodic box whose narrowest perpendicular width does not exceed twice the
/// interaction range `range` = 2 r_max + skin: the minimum image would then be ambiguous.
pub fn check_box_width(b: &PeriodicBox, range: f64) -> Result<()> {
    let wmin = b.perpendicular_widths().min();
    if wmin > 2.0 * range {
        return Ok(());
    }
    let share = wmin / (2.0 * range);
    let share = if share >= 1e-3 {
        format!("{share:.4}")
    } else {
        format!("{share:.3e}")
    };
    Err(invalid(
        "box",
        format!(
            "is too small: its narrowest width must exceed twice the interaction range \
             2·(2 r_max + skin), and it is {share} of it (widen the box, or make the spheres or \
             the skin smaller)"
        ),
    ))
}

/// Reorders `v` so that `v_new[k] = v_old[source[k]]`.
pub fn permute<T: Copy + Send + Sync>(v: &mut Vec<T>, source: &[u32]) {
    if v.is_empty() {
        return;
    }
    let new: Vec<T> = source.par_iter().map(|&k| v[k as usize]).collect();
    *v = new;
}

/// The pair lists in compressed rows over the internal order.
///
/// Invariants, established by [`NeighborList::build`] (the only writer) and relied upon by the
/// force pass: with n particles, `offsets` has n + 1 non-decreasing entries from 0 to
/// `entries.len()` and `mirror_offsets` n + 1 from 0 to the number of slots; every entry's
/// partner is below n and its image below 27; an entry whose partner is in the same block
/// ([`block_size`]) has the slot [`INTRA`], every other one a slot below the number of slots,
/// each slot occurring exactly once.
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    /// Particle k's pairs (those whose partner has a larger id) are
    /// `entries[offsets[k]..offsets[k+1]]`, sorted by partner id.
    offsets: Vec<u32>,
    entries: Vec<Entry>,
    /// Particle k's mirror slots (one per pair with a partner of smaller id in another block)
    /// are `mirror_offsets[k]..mirror_offsets[k+1]`, in the order of the partners' ids.
    mirror_offsets: Vec<u32>,
    skin: f64,
    range: f64,
    reference: Vec<Vec3>,
    reference_h: Option<Mat3>,
    builds: u64,
}

impl NeighborList {
    /// An empty list with the given skin.
    pub fn new(skin: f64) -> Self {
        NeighborList {
            skin,
            ..Default::default()
        }
    }

    /// Positions at the last build (internal order), mapped with the box since.
    pub fn reference(&self) -> &[Vec3] {
        &self.reference
    }

    /// Box matrix at the last build.
    pub fn reference_h(&self) -> Option<Mat3> {
        self.reference_h
    }

    /// Restores the box matrix of the build a checkpoint was taken after.
    pub fn restore_reference_h(&mut self, h: Option<Mat3>) {
        self.reference_h = h;
    }

    /// Particles per block of the internal order ([`block_size`]).
    pub fn block(&self) -> usize {
        block_size(self.offsets.len().saturating_sub(1))
    }

    /// Number of builds so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// The skin.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// The interaction range 2 r_max + skin of the last build.
    pub fn range(&self) -> f64 {
        self.range
    }

    /// Row starts of the pair lists (n + 1 entries).
    pub fn offsets(&self) -> &[u32] {
        &self.offsets
    }

    /// All pairs, row by row.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// Row starts of the mirror slots (n + 1 entries).
    pub fn mirror_offsets(&self) -> &[u32] {
        &self.mirror_offsets
    }

    /// Number of mirror slots.
    pub fn slot_count(&self) -> usize {
        self.mirror_offsets.last().map_or(0, |&m| m as usize)
    }

    /// Number of candidate pairs.
    pub fn pair_count(&self) -> usize {
        self.entries.len()
    }

    /// The pairs of internal particle k (partners with larger ids).
    #[inline(always)]
    pub fn of(&self, k: usize) -> &[Entry] {
        &self.entries[self.offsets[k] as usize..self.offsets[k + 1] as usize]
    }

    /// Builds the lists for particles already stored in `order` (see [`spatial_order`]);
    /// `position` is wrapped into a periodic box, `ids[k]` is the id of internal particle k (the
    /// ids are 0..n in some order).
    pub fn build(
        &mut self,
        order: &SpatialOrder,
        position: &[Vec3],
        radius: &[f64],
        ids: &[u32],
        boundary: &Boundary,
    ) {
        let n = position.len();
        let block = block_size(n);
        let skin = self.skin;
        let periodic = boundary.periodic();
        let images = image_offsets(periodic);
        // The test of the pair {a, b}, a of the smaller id. `across` says whether b may lie in
        // another image than a's own; when it does not, the minimum image is a's own for every
        // pair in range (see `Cell`), and the fractional coordinates are not needed.
        let test = |a: usize, b: usize, across: bool| -> Option<Entry> {
            let (image, d) = match periodic {
                Some(bx) if across => {
                    let image = image_index(bx.minimum_image_shift(&position[a], &position[b]));
                    (image, position[a] - position[b] + images[image as usize])
                }
                _ => (ZERO_IMAGE, position[a] - position[b]),
            };
            let cut = radius[a] + radius[b] + skin;
            (d.norm_squared() < cut * cut).then_some(Entry {
                j: b as u32,
                packed: image | (((a % block) as u32) << IMAGE_BITS),
                slot: INTRA,
            })
        };
        // Every particle's partners of larger id, sorted by id, each pair tested once.
        let chunk = 512usize;
        let parts: Vec<(Vec<u32>, Vec<Entry>)> = (0..n.div_ceil(chunk))
            .into_par_iter()
            .map(|c| {
                let (lo, hi) = (c * chunk, ((c + 1) * chunk).min(n));
                let mut counts = Vec::with_capacity(hi - lo);
                let mut out = Vec::with_capacity(8 * (hi - lo));
                for k in lo..hi {
                    let before = out.len();
                    let later = |j: &usize| ids[*j] > ids[k];
                    match &order.search {
                        Search::AllPairs => {
                            out.extend((0..n).filter(later).filter_map(|j| test(k, j, true)))
                        }
                        Search::Cells {
                            dims,
                            periodic,
                            start,
                            end,
                            cell_of,
                        } => for_each_cell_near(dims, *periodic, cell_of[k], |c| {
                            let (s, e) = (start[c.index] as usize, end[c.index] as usize);
                            out.extend((s..e).filter(later).filter_map(|j| test(k, j, c.across)));
                        }),
                    }
                    out[before..].sort_unstable_by_key(|e| ids[e.j as usize]);
                    counts.push((out.len() - before) as u32);
                }
                (counts, out)
            })
            .collect();
        self.offsets.clear();
        self.offsets.reserve(n + 1);
        self.offsets.push(0);
        self.entries.clear();
        self.entries
            .reserve(parts.iter().map(|p| p.1.len()).sum::<usize>());
        for (counts, out) in parts {
            for c in counts {
                let last = *self.offsets.last().expect("starts with 0");
                self.offsets.push(last + c);
            }
            self.entries.extend_from_slice(&out);
        }
        self.assign_mirror_slots(ids);
        self.range = order.range;
        self.reference.clear();
        self.reference.extend_from_slice(position);
        self.reference_h = periodic.map(|b| *b.h());
        self.builds += 1;
    }

    /// Gives every pair between two blocks its slot among its partner's mirror slots, which
    /// that partner holds in the order of the pairs' first particles' ids: the owners are
    /// visited in id order, so each partner's slots fill in that order.
    fn assign_mirror_slots(&mut self, ids: &[u32]) {
        let n = self.offsets.len() - 1;
        let size = self.block();
        let block = |k: usize| k / size;
        let mut cross = vec![0u32; n + 1];
        for k in 0..n {
            for e in self.of(k) {
                if block(e.j as usize) != block(k) {
                    cross[e.j as usize + 1] += 1;
                }
            }
        }
        for k in 0..n {
            cross[k + 1] += cross[k];
        }
        let mut by_id = vec![0u32; n];
        for (k, &id) in ids.iter().enumerate() {
            by_id[id as usize] = k as u32;
        }
        let mut next = cross.clone();
        for &k in &by_id {
            let k = k as usize;
            let (lo, hi) = (self.offsets[k] as usize, self.offsets[k + 1] as usize);
            for e in &mut self.entries[lo..hi] {
                let j = e.j as usize;
                if block(j) != block(k) {
                    e.slot = next[j];
                    next[j] += 1;
                }
            }
        }
        self.mirror_offsets = cross;
    }

    /// Continues the build count of the list this one replaces.
    pub fn count_builds_from(&mut self, old: &NeighborList) {
        self.builds += old.builds;
    }

    /// Replaces the reference positions (a restart rebuilds from the checkpoint's reference and
    /// then restores it).
    pub fn set_reference(&mut self, reference: Vec<Vec3>) {
        self.reference = reference;
    }

    /// The mirror offsets with mutable access to the reference positions, for the fused drift
    /// sweep.
    pub fn split_reference(&mut self) -> (&[u32], &mut [Vec3]) {
        (&self.mirror_offsets, &mut self.reference)
    }

    /// True when the list may have missed a pair, given the largest squared displacement since
    /// the build (criterion in the module doc).
    pub fn needs_rebuild(&self, max_displacement2: f64, boundary: &Boundary) -> bool {
        let strain = match (boundary.periodic(), self.reference_h) {
            (Some(b), Some(h0)) => match h0.try_inverse() {
                Some(inv) => norm_bound(&(b.h() * inv - Mat3::identity())),
                None => f64::INFINITY,
            },
            _ => 0.0,
        };
        2.0 * max_displacement2.sqrt() + strain * self.range > self.skin
    }

    /// The entry of the pair of particles `i` < `j` (ids), given the internal index of each id.
    pub fn find(&self, i: u32, j: u32, rank: &[u32], ids: &[u32]) -> Option<usize> {
        let k = rank[i as usize] as usize;
        self.of(k)
            .binary_search_by_key(&j, |e| ids[e.j as usize])
            .ok()
            .map(|at| self.offsets[k] as usize + at)
    }
}

/// A cell around another one, as [`for_each_cell_near`] visits it.
struct Cell {
    /// Linear index in the grid (x fastest).
    index: usize,
    /// Whether the step to it crossed a face of a periodic box.
    ///
    /// When it did not, no other image of a pair of particles of the two cells is in range, so
    /// the pair's own image is its minimum image whenever the pair is in range at all: with
    /// cells no narrower than the range and at least three a side, a pair in range lies less
    /// than 1/3 apart along each fractional axis in the image that puts it in range, the two
    /// cells put the particles less than 2/3 apart in their own image, and two images differ
    /// by 1 along some axis.
    across: bool,
}

/// Calls `f` with each of the 27 cells around `cell` (those inside the grid when it is not
/// periodic).
fn for_each_cell_near(dims: &[usize; 3], periodic: bool, cell: u32, mut f: impl FnMut(Cell)) {
    let c = cell as usize;
    let cx = (c % dims[0]) as isize;
    let cy = ((c / dims[0]) % dims[1]) as isize;
    let cz = (c / (dims[0] * dims[1])) as isize;
    for dz in -1..=1isize {
        for dy in -1..=1isize {
            for dx in -1..=1isize {
                let mut q = [cx + dx, cy + dy, cz + dz];
                let mut inside = true;
                let mut across = false;
                for a in 0..3 {
                    let d = dims[a] as isize;
                    let out = q[a] < 0 || q[a] >= d;
                    if periodic {
                        across |= out;
                        q[a] = q[a].rem_euclid(d);
                    } else if out {
                        inside = false;
                    }
                }
                if inside {
                    f(Cell {
                        index: (q[2] as usize * dims[1] + q[1] as usize) * dims[0] + q[0] as usize,
                        across,
                    });
                }
            }
        }
    }
}

/// The Cartesian offsets h·n of the 27 images, indexed by [`image_index`].
pub fn image_offsets(b: Option<&PeriodicBox>) -> [Vec3; 27] {
    let mut out = [Vec3::zeros(); 27];
    if let Some(b) = b {
        for (k, o) in out.iter_mut().enumerate() {
            *o = b.image_offset(image_of(k as u32));
        }
    }
    out
}

/// Carries per-entry values (the tangential springs) from an old list to a new one: a pair's
/// value survives when the pair is in both. `old_ids`/`new_ids` map internal indices to ids and
/// `source` is the permutation applied between the two builds (new k was old `source[k]`).
pub fn carry_over<T: Copy + Default + Send + Sync>(
    old: &NeighborList,
    old_values: &[T],
    old_ids: &[u32],
    new: &NeighborList,
    new_ids: &[u32],
    source: &[u32],
) -> Vec<T> {
    let n = new.offsets.len().saturating_sub(1);
    let mut out = vec![T::default(); new.entries.len()];
    if old.offsets.len() != n + 1 || old_values.len() != old.entries.len() {
        return out;
    }
    let per: Vec<(usize, &mut [T])> = {
        let mut rest: &mut [T] = &mut out;
        let mut v = Vec::with_capacity(n);
        for k in 0..n {
            let len = (new.offsets[k + 1] - new.offsets[k]) as usize;
            let (head, tail) = rest.split_at_mut(len);
            v.push((k, head));
            rest = tail;
        }
        v
    };
    per.into_par_iter().for_each(|(k, dst)| {
        let ok = source[k] as usize;
        let (os, oe) = (old.offsets[ok] as usize, old.offsets[ok + 1] as usize);
        let mut a = os;
        for (slot, e) in dst.iter_mut().zip(new.of(k)) {
            let partner = new_ids[e.j as usize];
            while a < oe && old_ids[old.entries[a].j as usize] < partner {
                a += 1;
            }
            if a < oe && old_ids[old.entries[a].j as usize] == partner {
                *slot = old_values[a];
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    fn scene(n: usize, seed: u64) -> (Vec<Vec3>, Vec<f64>, PeriodicBox) {
        let mut seed = seed;
        let b = PeriodicBox::cuboid(12.0, 13.0, 14.0).unwrap();
        let pos = (0..n)
            .map(|_| {
                Vec3::new(
                    12.0 * lcg(&mut seed),
                    13.0 * lcg(&mut seed),
                    14.0 * lcg(&mut seed),
                )
            })
            .collect();
        let rad = (0..n).map(|_| 0.3 + 0.4 * lcg(&mut seed)).collect();
        (pos, rad, b)
    }

    /// Builds the list after sorting; returns it with the internal→id map.
    fn build(
        pos: &[Vec3],
        rad: &[f64],
        boundary: &Boundary,
        skin: f64,
    ) -> (NeighborList, Vec<u32>, Vec<Vec3>) {
        let mut ids: Vec<u32> = (0..pos.len() as u32).collect();
        let order = spatial_order(pos, rad, &ids, boundary, skin).unwrap();
        let (mut p, mut r) = (pos.to_vec(), rad.to_vec());
        permute(&mut p, &order.source);
        permute(&mut r, &order.source);
        permute(&mut ids, &order.source);
        let mut list = NeighborList::new(skin);
        list.build(&order, &p, &r, &ids, boundary);
        (list, ids, p)
    }

    /// The scene of [`scene`] in a sheared copy of its box (positions at the same fractional
    /// coordinates).
    fn sheared(n: usize, seed: u64) -> (Vec<Vec3>, Vec<f64>, PeriodicBox) {
        let (pos, rad, b) = scene(n, seed);
        let mut h = *b.h();
        h[(0, 1)] = 3.0;
        h[(1, 2)] = -2.0;
        h[(0, 2)] = 1.5;
        let s = PeriodicBox::new(h).unwrap();
        let pos = pos.iter().map(|x| s.cartesian(&b.fractional(x))).collect();
        (pos, rad, s)
    }

    #[test]
    fn cell_lists_find_the_pairs_of_the_all_pairs_search() {
        let n = 600;
        for (pos, rad, b) in [scene(n, 7), sheared(n, 7)] {
            let boundary = Boundary::Periodic(b.clone());
            let ids: Vec<u32> = (0..n as u32).collect();
            let order = spatial_order(&pos, &rad, &ids, &boundary, 0.2);
            assert!(
                matches!(order.unwrap().search, Search::Cells { .. }),
                "the scene must be searched by cells"
            );
            let (list, ids, _) = build(&pos, &rad, &boundary, 0.2);
            let mut found = Vec::new();
            for k in 0..n {
                for e in list.of(k) {
                    let (i, j) = (ids[k], ids[e.j as usize]);
                    assert!(i < j);
                    found.push((i, j, image_of(e.image())));
                }
            }
            found.sort_unstable();
            let mut brute = Vec::new();
            for i in 0..n {
                for j in (i + 1)..n {
                    let image = b.minimum_image_shift(&pos[i], &pos[j]);
                    let d = pos[i] - pos[j] + b.image_offset(image);
                    if d.norm() < rad[i] + rad[j] + 0.2 {
                        brute.push((i as u32, j as u32, image));
                    }
                }
            }
            assert!(
                brute.iter().any(|p| p.2 != [0; 3]),
                "pairs across the faces"
            );
            assert_eq!(found, brute);
        }
    }

    #[test]
    fn every_mirror_slot_belongs_to_one_pair_between_blocks_in_partner_id_order_and_entries_name_their_owner(
    ) {
        // Blocks of the smallest size, and (20000 particles) of 2048.
        for n in [1500, 20000] {
            let (pos, rad, b) = scene(n, 3);
            let (list, ids, _) = build(&pos, &rad, &Boundary::Periodic(b), 0.2);
            let mut owner = vec![u32::MAX; list.slot_count()];
            let mut intra = 0;
            for k in 0..n {
                let partners: Vec<u32> = list.of(k).iter().map(|e| ids[e.j as usize]).collect();
                assert!(partners.windows(2).all(|w| w[0] < w[1]));
                for e in list.of(k) {
                    assert_eq!(
                        e.owner_in_block(),
                        k % list.block(),
                        "the entry names its owner"
                    );
                    assert!(e.image() < 27);
                    let j = e.j as usize;
                    if j / list.block() == k / list.block() {
                        assert_eq!(e.slot, INTRA);
                        intra += 1;
                        continue;
                    }
                    let slots = list.mirror_offsets[j]..list.mirror_offsets[j + 1];
                    assert!(slots.contains(&e.slot));
                    assert_eq!(owner[e.slot as usize], u32::MAX, "slot written twice");
                    owner[e.slot as usize] = ids[k];
                }
            }
            assert!(intra > 0 && !owner.is_empty());
            assert!(owner.iter().all(|&o| o != u32::MAX));
            for j in 0..n {
                let (s, e) = (
                    list.mirror_offsets[j] as usize,
                    list.mirror_offsets[j + 1] as usize,
                );
                assert!(owner[s..e].windows(2).all(|w| w[0] < w[1]));
                assert!(owner[s..e].iter().all(|&o| o < ids[j]));
            }
            assert_eq!(list.block(), block_size(n));
        }
    }

    #[test]
    fn blocks_are_a_power_of_two_of_an_eighth_of_the_scene_within_bounds() {
        let sizes: Vec<usize> = [1, 100, 4096, 8191, 8192, 32768, 100_000, 1 << 20]
            .iter()
            .map(|&n| block_size(n))
            .collect();
        assert_eq!(sizes, [512, 512, 512, 512, 1024, 4096, 8192, 32768]);
    }

    #[test]
    fn springs_survive_a_rebuild_for_pairs_that_remain() {
        let n = 400;
        let (pos, rad, b) = scene(n, 11);
        let boundary = Boundary::Periodic(b);
        let (old, old_ids, _) = build(&pos, &rad, &boundary, 0.2);
        // Tag each entry with its pair's ids.
        let tag = |i: u32, j: u32| (i.min(j) * 1000 + i.max(j)) as f64;
        let values: Vec<f64> = (0..n)
            .flat_map(|k| {
                old.of(k)
                    .iter()
                    .map(|e| tag(old_ids[k], old_ids[e.j as usize]))
                    .collect::<Vec<_>>()
            })
            .collect();
        // Move a few particles, rebuild from the old internal order.
        let mut moved = pos.clone();
        for x in moved.iter_mut().step_by(7) {
            *x += Vec3::new(0.15, -0.1, 0.05);
        }
        let old_order: Vec<usize> = old_ids.iter().map(|&i| i as usize).collect();
        let p_int: Vec<Vec3> = old_order.iter().map(|&i| moved[i]).collect();
        let r_int: Vec<f64> = old_order.iter().map(|&i| rad[i]).collect();
        let order = spatial_order(&p_int, &r_int, &old_ids, &boundary, 0.2).unwrap();
        let (mut p, mut r, mut ids) = (p_int.clone(), r_int.clone(), old_ids.clone());
        permute(&mut p, &order.source);
        permute(&mut r, &order.source);
        permute(&mut ids, &order.source);
        let mut new = NeighborList::new(0.2);
        new.build(&order, &p, &r, &ids, &boundary);
        let carried = carry_over(&old, &values, &old_ids, &new, &ids, &order.source);
        let old_pairs: std::collections::HashSet<(u32, u32)> = (0..n)
            .flat_map(|k| {
                old.of(k)
                    .iter()
                    .map(|e| (old_ids[k], old_ids[e.j as usize]))
                    .collect::<Vec<_>>()
            })
            .collect();
        let mut kept = 0;
        for k in 0..n {
            for (e, v) in new.of(k).iter().zip(&carried[new.offsets[k] as usize..]) {
                let (i, j) = (ids[k], ids[e.j as usize]);
                if old_pairs.contains(&(i, j)) {
                    assert_eq!(*v, tag(i, j));
                    kept += 1;
                } else {
                    assert_eq!(*v, 0.0);
                }
            }
        }
        assert!(kept > 0);
    }

    /// A box 10^7 times wider than the spheres asked for ~10^20 cells (a capacity-overflow
    /// panic); the grid is capped and finds the same pairs as the all-pairs search.
    #[test]
    fn a_box_far_wider_than_the_spheres_gets_a_bounded_grid() {
        let mut seed = 11;
        let n = 200;
        let b = PeriodicBox::cuboid(1.0, 1.0, 1.0).unwrap();
        let mut pos: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)))
            .collect();
        pos[1] = pos[0] + Vec3::new(1.5e-7, 0.0, 0.0); // one pair in contact
        let rad = vec![1e-7; n];
        let (list, ids, _) = build(&pos, &rad, &Boundary::Periodic(b), 1e-8);
        let pairs: Vec<(u32, u32)> = (0..n)
            .flat_map(|k| {
                list.of(k)
                    .iter()
                    .map(|e| (ids[k], ids[e.j as usize]))
                    .collect::<Vec<_>>()
            })
            .collect();
        assert_eq!(pairs, vec![(0, 1)]);
    }

    #[test]
    fn image_index_round_trips() {
        for x in -1..=1 {
            for y in -1..=1 {
                for z in -1..=1 {
                    assert_eq!(image_of(image_index([x, y, z])), [x, y, z]);
                }
            }
        }
        assert_eq!(image_index([0, 0, 0]), ZERO_IMAGE);
    }
}
