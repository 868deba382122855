//! The entries of the neighbour list that may touch: the only ones the lane pass reads.
//!
//! The list holds every pair closer than r_a + r_b + skin at its build; in a dense static
//! packing a quarter of them do not touch (S-Hertz: 3.82 entries and 2.84 contacts per sphere)
//! and, until the particles move by a fraction of the skin, cannot. A pass that reads such an
//! entry only finds it apart and settles it (spring and mirror slot zero). This set leaves out,
//! once, every entry that is certainly apart as long as no particle has moved far, and the lane
//! pass reads the others only.
//!
//! **The bound.** The neighbour reference r (positions at the build, mapped with the box since)
//! gives each entry a reference branch l_r = r_a − r_b + H·image. With d = max_k |x_k − r_k| the
//! largest displacement from the reference, the current branch is l = l_r + (x_a − r_a) − (x_b −
//! r_b), so |l| ≥ |l_r| − 2d. An entry left out at a refresh, |l_r| > r_a + r_b + B, is apart
//! while 2d + s·D_out + ε < B, where s bounds ‖H H_refresh⁻¹ − I‖ (the reference is mapped
//! with the box, so a box changed since the refresh changes l_r by at most s |l_r|) and D_out is
//! the largest |l_r| among the entries left out. ε = 1e-6 of the list's range covers round-off:
//! the bound is tested on other floating-point values than the pass's own contact test. At a
//! refresh B = 4d + skin/16 + 2ε, so the next one comes when d has doubled and grown by skin/32:
//! a static packing pays one refresh, a moving one about five per neighbour build (rebuilds
//! come at 2d = skin), each costing about a pass.
//!
//! **Same bits.** An entry left out is apart at every pass until the next refresh. Refreshing
//! settles it at once, as the pass would (spring and mirror slot zero), and no pass writes it
//! again; its zeros enter no sum. So the pass with the set gives the bits of the pass without
//! it (`tests/lane_kernel_parity.rs` compares lane runs with one-by-one steps, which read every
//! entry).

use crate::math::{norm_bound, Mat3, Vec3};
use crate::neighbor::{NeighborList, INTRA};

use super::Mirrors;

/// The part of the skin a refresh adds to 4d (see the module doc).
const MARGIN_OF_SKIN: f64 = 1.0 / 16.0;

/// Round-off allowance, relative to the list's range.
const ROUND_OFF: f64 = 1e-6;

/// The entries of each block that may touch, valid for one neighbour list until particles
/// move too far (module doc).
#[derive(Debug, Clone, Default)]
pub struct ActiveEntries {
    /// Block c's entries that may touch, as indices from its first entry
    /// (`offsets[c·block]`), in list order: `index[first..first + count[c]]`.
    index: Vec<u32>,
    count: Vec<u32>,
    /// B (length): every entry left out had |l_r| > r_a + r_b + B at the refresh.
    bound: f64,
    /// D_out: the largest |l_r| of an entry left out.
    farthest: f64,
    /// ε (length), the round-off allowance.
    eps: f64,
    /// The inverse of the box at the refresh (`None` when the domain is not periodic).
    h_inverse: Option<Mat3>,
    /// Whether the set belongs to the current list.
    valid: bool,
}

/// What a refresh reads.
pub struct RefreshInputs<'a> {
    pub list: &'a NeighborList,
    pub radius: &'a [f64],
    /// Cartesian offsets of the 27 images in the current box.
    pub images: &'a [Vec3; 27],
    /// The current box, `None` when the domain is not periodic.
    pub h: Option<Mat3>,
    /// d², the largest squared displacement from the reference.
    pub displacement2: f64,
}

impl ActiveEntries {
    /// Forgets the set (a new list, or a change the bound does not follow).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// Whether every entry left out is still certainly apart at displacement² `d2` in box `h`.
    pub fn covers(&self, d2: f64, h: Option<&Mat3>) -> bool {
        if !self.valid {
            return false;
        }
        let strain = match (h, &self.h_inverse) {
            (Some(h), Some(inv)) => norm_bound(&(h * inv - Mat3::identity())),
            (None, None) => 0.0,
            _ => f64::INFINITY,
        };
        // Written so that a NaN displacement or strain fails the test.
        2.0 * d2.sqrt() + strain * self.farthest + self.eps < self.bound
    }

    /// Recomputes the set for the positions of `inp` when [`Self::covers`] fails, settling
    /// every entry it leaves out: its spring (when `springs` is not empty) and its mirror slot
    /// become zero.
    pub fn refresh_if_needed(
        &mut self,
        inp: &RefreshInputs<'_>,
        springs: &mut [Vec3],
        mirrors: &mut Mirrors,
    ) {
        if self.covers(inp.displacement2, inp.h.as_ref()) {
            return;
        }
        let list = inp.list;
        let n = inp.radius.len();
        let reference = list.reference();
        if reference.len() != n {
            self.valid = false;
            return;
        }
        self.eps = ROUND_OFF * list.range();
        self.bound = 4.0 * inp.displacement2.sqrt() + MARGIN_OF_SKIN * list.skin() + 2.0 * self.eps;
        self.h_inverse = match inp.h.map(|h| h.try_inverse()) {
            Some(Some(inv)) => Some(inv),
            Some(None) => {
                self.valid = false;
                return;
            }
            None => None,
        };
        let mut farthest2: f64 = 0.0;
        let entries = list.entries();
        self.index.resize(entries.len(), 0);
        self.count.clear();
        let offsets = list.offsets();
        let block = list.block();
        for lo in (0..n).step_by(block) {
            let hi = (lo + block).min(n);
            let first = offsets[lo] as usize;
            let mut kept = 0;
            for a in lo..hi {
                for q in offsets[a] as usize..offsets[a + 1] as usize {
                    let e = entries[q];
                    let b = e.j as usize;
                    let l = reference[a] - reference[b] + inp.images[e.image() as usize];
                    let d2 = l.norm_squared();
                    let reach = inp.radius[a] + inp.radius[b] + self.bound;
                    if d2 > reach * reach {
                        farthest2 = farthest2.max(d2);
                        if !springs.is_empty() {
                            springs[q] = Vec3::zeros();
                        }
                        if e.slot != INTRA {
                            mirrors.clear(e.slot as usize);
                        }
                    } else {
                        self.index[first + kept] = (q - first) as u32;
                        kept += 1;
                    }
                }
            }
            self.count.push(kept as u32);
        }
        // A NaN distance keeps its entry, so `farthest` is finite: NaN enters only through d
        // or the box, which `covers` refuses.
        self.farthest = farthest2.sqrt();
        self.valid = self.bound.is_finite();
    }

    /// Block c's entries that may touch (indices from its first entry, in list order), or
    /// `None` when the set is not valid. `first` is the index of the block's first entry.
    pub fn of_block(&self, c: usize, first: usize) -> Option<&[u32]> {
        self.valid
            .then(|| &self.index[first..first + self.count[c] as usize])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::{image_offsets, permute, spatial_order};
    use crate::periodic_box::{Boundary, PeriodicBox};

    const SKIN: f64 = 0.2;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// 1500 spheres of radii 0.3–0.7 at random in a sheared periodic box, sorted and listed
    /// with a skin of 0.2: (list, radii in internal order, box).
    fn listed() -> (NeighborList, Vec<f64>, PeriodicBox) {
        let mut seed = 5;
        let mut h = Mat3::from_diagonal(&Vec3::new(12.0, 13.0, 14.0));
        h[(0, 1)] = 3.0;
        h[(1, 2)] = -2.0;
        let b = PeriodicBox::new(h).unwrap();
        let n = 1500;
        let mut pos: Vec<Vec3> = (0..n)
            .map(|_| b.cartesian(&Vec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed))))
            .collect();
        let mut rad: Vec<f64> = (0..n).map(|_| 0.3 + 0.4 * lcg(&mut seed)).collect();
        let mut ids: Vec<u32> = (0..n as u32).collect();
        let boundary = Boundary::Periodic(b.clone());
        let order = spatial_order(&pos, &rad, &ids, &boundary, SKIN).unwrap();
        permute(&mut pos, &order.source);
        permute(&mut rad, &order.source);
        permute(&mut ids, &order.source);
        let mut list = NeighborList::new(SKIN);
        list.build(&order, &pos, &rad, &ids, &boundary);
        (list, rad, b)
    }

    fn refreshed(list: &NeighborList, rad: &[f64], b: &PeriodicBox, d2: f64) -> ActiveEntries {
        let images = image_offsets(Some(b));
        let mut springs = vec![Vec3::new(1.0, 2.0, 3.0); list.entries().len()];
        let mut mirrors = Mirrors::default();
        mirrors.resize(list, true);
        let mut set = ActiveEntries::default();
        let inp = RefreshInputs {
            list,
            radius: rad,
            images: &images,
            h: Some(*b.h()),
            displacement2: d2,
        };
        set.refresh_if_needed(&inp, &mut springs, &mut mirrors);
        set
    }

    /// Whether each entry was kept, in list order.
    fn kept(set: &ActiveEntries, list: &NeighborList) -> Vec<bool> {
        let mut out = vec![false; list.entries().len()];
        let n = list.offsets().len() - 1;
        for (c, lo) in (0..n).step_by(list.block()).enumerate() {
            let first = list.offsets()[lo] as usize;
            for &q in set.of_block(c, first).expect("valid") {
                out[first + q as usize] = true;
            }
        }
        out
    }

    /// |l| − r_a − r_b of every entry at positions `x` in box `b`, in list order.
    fn gaps(list: &NeighborList, x: &[Vec3], rad: &[f64], b: &PeriodicBox) -> Vec<f64> {
        let images = image_offsets(Some(b));
        let n = rad.len();
        let mut out = Vec::new();
        for a in 0..n {
            for e in list.of(a) {
                let j = e.j as usize;
                let l = x[a] - x[j] + images[e.image() as usize];
                out.push(l.norm() - rad[a] - rad[j]);
            }
        }
        out
    }

    /// The worst case of the bound: the two spheres of every entry left out moved straight
    /// at each other by d each, with d just inside what the set covers. None may touch; and
    /// some must lie within 2B of contact, so that a bound of half the width would fail.
    #[test]
    fn entries_left_out_stay_apart_under_the_worst_motion_the_set_covers() {
        let (list, rad, b) = listed();
        let set = refreshed(&list, &rad, &b, 0.0);
        let keep = kept(&set, &list);
        let g0 = gaps(&list, list.reference(), &rad, &b);
        assert!(keep.iter().any(|k| !k) && keep.iter().any(|k| *k));
        let d = 0.999 * (set.bound - set.eps) / 2.0;
        assert!(set.covers(d * d, Some(b.h())));
        assert!(!set.covers((1.001 * (set.bound - set.eps) / 2.0).powi(2), Some(b.h())));
        let mut near = 0;
        for (q, (&k, &g)) in keep.iter().zip(&g0).enumerate() {
            if k {
                continue;
            }
            assert!(g > set.bound, "entry {q} left out at a gap of {g}");
            near += usize::from(g < 2.0 * set.bound);
            // Both spheres move towards each other by d: the gap shrinks by 2d.
            assert!(g - 2.0 * d > 0.0, "entry {q} would touch");
        }
        assert!(
            near > 0,
            "no entry left out near the bound: the test would not bite"
        );
        // Every entry that touches, or lies within 2d of touching, is kept.
        for (q, &g) in g0.iter().enumerate() {
            if g <= 2.0 * d {
                assert!(keep[q], "entry {q} at a gap of {g} was left out");
            }
        }
    }

    /// A box changed since the refresh (the reference and positions mapped with it) is covered
    /// only while the strain times the farthest entry left out fits in the bound, and the
    /// entries left out are apart in the mapped box as long as it is.
    #[test]
    fn a_box_change_is_covered_only_while_the_entries_left_out_stay_apart() {
        let (list, rad, b) = listed();
        let set = refreshed(&list, &rad, &b, 0.0);
        let keep = kept(&set, &list);
        let mut covered = 0;
        for k in 1..200 {
            let s = 5e-5 * k as f64;
            let mut m = Mat3::identity();
            m[(0, 0)] -= s;
            m[(1, 1)] -= s;
            m[(2, 2)] -= s;
            let mapped_box = PeriodicBox::new(m * b.h()).unwrap();
            let x: Vec<Vec3> = list.reference().iter().map(|r| m * r).collect();
            if !set.covers(0.0, Some(mapped_box.h())) {
                let strain = norm_bound(&(m - Mat3::identity()));
                assert!(strain * set.farthest + set.eps >= set.bound * (1.0 - 1e-9));
                continue;
            }
            covered += 1;
            let g = gaps(&list, &x, &rad, &mapped_box);
            for (q, (&kq, &gq)) in keep.iter().zip(&g).enumerate() {
                assert!(kq || gq > 0.0, "entry {q} left out touches at strain {s}");
            }
        }
        assert!(
            covered > 0 && covered < 199,
            "the strain range crosses the limit"
        );
    }

    /// A refresh settles what it leaves out (spring and slot zero) and leaves the rest alone;
    /// a NaN displacement leaves the set invalid, so that the pass reads every entry.
    #[test]
    fn a_refresh_settles_what_it_leaves_out_and_a_nan_keeps_everything() {
        let (list, rad, b) = listed();
        let images = image_offsets(Some(&b));
        let mut springs = vec![Vec3::new(1.0, 2.0, 3.0); list.entries().len()];
        let mut mirrors = Mirrors::default();
        mirrors.resize(&list, true);
        let mut set = ActiveEntries::default();
        let mut inp = RefreshInputs {
            list: &list,
            radius: &rad,
            images: &images,
            h: Some(*b.h()),
            displacement2: 0.0,
        };
        set.refresh_if_needed(&inp, &mut springs, &mut mirrors);
        let keep = kept(&set, &list);
        for (q, &k) in keep.iter().enumerate() {
            let zero = springs[q] == Vec3::zeros();
            assert_eq!(zero, !k, "entry {q}");
        }
        inp.displacement2 = f64::NAN;
        set.refresh_if_needed(&inp, &mut springs, &mut mirrors);
        assert!(set.of_block(0, 0).is_none());
        set.invalidate();
        assert!(!set.covers(0.0, Some(b.h())));
    }
}
