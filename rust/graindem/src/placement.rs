//! Random sequential addition of spheres in a periodic cube: the random gas the preparation
//! starts from (thesis §5.3.1, appendix A.5).
//!
//! Each sphere, in the order given (the caller takes the largest first), tries candidate
//! centres in turn and keeps the first that overlaps no sphere placed before it:
//! |d|² ≥ (r_a + r_b)² for the minimum image d = x_a − x_b − L round(x_a − x_b)/L) of every
//! placed b. The candidates come from the caller, uniform in [0, L)³, so that the random
//! stream is the caller's; [`RandomAddition::add`] takes them a batch at a time and says how
//! many it used. A cell grid of width ≥ 2 r_max holds the placed spheres, so a candidate is
//! compared with those of its 27 neighbouring cells only (in a grid of fewer than three cells
//! a side some of them coincide, which only repeats a comparison); each cell is a linked list
//! of its spheres, so no cell can overflow. Lengths in any one unit.

/// How a batch of candidates ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Addition {
    /// Every sphere is placed; the rest of the batch is unused.
    Complete,
    /// The batch is used up; more candidates are needed.
    Pending,
    /// Sphere `sphere` (its index in the placement order) found no free place in `draws`
    /// candidates: the volume fraction is too high for random sequential addition.
    NoRoom { sphere: usize, draws: usize },
}

const NONE: u32 = u32::MAX;

/// The placement in progress: the spheres placed so far and the grid that finds neighbours.
#[derive(Debug, Clone)]
pub struct RandomAddition {
    radius: Vec<f64>,
    edge: f64,
    cells: usize,
    width: f64,
    /// The last sphere filed in each cell, or [`NONE`].
    head: Vec<u32>,
    /// The sphere filed before each one in its cell, or [`NONE`].
    next: Vec<u32>,
    position: Vec<[f64; 3]>,
    draws: usize,
    max_draws: usize,
}

impl RandomAddition {
    /// The spheres of `radius` (in placement order, all > 0) in a cube of edge `edge` > 0,
    /// each allowed `max_draws` ≥ 1 candidates.
    pub fn new(radius: Vec<f64>, edge: f64, max_draws: usize) -> Self {
        let r_max = radius.iter().copied().fold(0.0, f64::max);
        // At most as many cells a side as there are spheres: a cube of huge edge around a few
        // spheres needs no finer grid.
        let most = (radius.len() as f64).cbrt().ceil();
        let cells = (edge / (2.0 * r_max)).floor().clamp(1.0, most) as usize;
        Self {
            position: Vec::with_capacity(radius.len()),
            next: Vec::with_capacity(radius.len()),
            head: vec![NONE; cells * cells * cells],
            radius,
            edge,
            cells,
            width: edge / cells as f64,
            draws: 0,
            max_draws,
        }
    }

    /// The centres placed so far, in placement order.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.position
    }

    /// Tries `candidates` in order for the spheres not yet placed; returns how many it used
    /// and how it ended.
    pub fn add(&mut self, candidates: &[[f64; 3]]) -> (usize, Addition) {
        for (used, p) in candidates.iter().enumerate() {
            let sphere = self.position.len();
            if sphere == self.radius.len() {
                return (used, Addition::Complete);
            }
            self.draws += 1;
            if self.is_free(p, self.radius[sphere]) {
                self.file(*p);
                self.draws = 0;
            } else if self.draws == self.max_draws {
                let draws = self.draws;
                return (used + 1, Addition::NoRoom { sphere, draws });
            }
        }
        let state = if self.position.len() == self.radius.len() {
            Addition::Complete
        } else {
            Addition::Pending
        };
        (candidates.len(), state)
    }

    fn cell_of(&self, p: &[f64; 3]) -> [usize; 3] {
        p.map(|x| ((x / self.width).floor() as usize).min(self.cells - 1))
    }

    fn slot(&self, c: [usize; 3]) -> usize {
        (c[0] * self.cells + c[1]) * self.cells + c[2]
    }

    /// Whether a sphere of radius `r` centred at `p` overlaps no placed sphere.
    fn is_free(&self, p: &[f64; 3], r: f64) -> bool {
        let c = self.cell_of(p);
        let n = self.cells;
        for a in [n - 1, 0, 1] {
            for b in [n - 1, 0, 1] {
                for e in [n - 1, 0, 1] {
                    let mut j =
                        self.head[self.slot([(c[0] + a) % n, (c[1] + b) % n, (c[2] + e) % n])];
                    while j != NONE {
                        if self.overlaps(p, r, j as usize) {
                            return false;
                        }
                        j = self.next[j as usize];
                    }
                }
            }
        }
        true
    }

    fn overlaps(&self, p: &[f64; 3], r: f64, j: usize) -> bool {
        let q = self.position[j];
        let d: [f64; 3] = std::array::from_fn(|k| {
            let d = p[k] - q[k];
            d - self.edge * (d / self.edge).round_ties_even()
        });
        let reach = r + self.radius[j];
        d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < reach * reach
    }

    fn file(&mut self, p: [f64; 3]) {
        let s = self.slot(self.cell_of(&p));
        self.next.push(self.head[s]);
        self.head[s] = self.position.len() as u32;
        self.position.push(p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic stream uniform in [0, edge)³ (SplitMix64).
    fn candidates(seed: u64, count: usize, edge: f64) -> Vec<[f64; 3]> {
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * edge
        };
        (0..count).map(|_| [next(), next(), next()]).collect()
    }

    fn min_image_distance(a: &[f64; 3], b: &[f64; 3], edge: f64) -> f64 {
        (0..3)
            .map(|k| {
                let d = (a[k] - b[k]).rem_euclid(edge);
                d.min(edge - d).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn placed_spheres_do_not_overlap_and_each_took_the_first_free_candidate() {
        let radius: Vec<f64> = (0..300).map(|i| 1.5 - (i as f64) / 300.0).collect();
        let edge = (radius.iter().map(|r| 4.19 * r * r * r).sum::<f64>() / 0.3).cbrt();
        let pool = candidates(7, 20_000, edge);
        let mut rsa = RandomAddition::new(radius.clone(), edge, 10_000);
        let (used, state) = rsa.add(&pool);
        assert_eq!(state, Addition::Complete);
        let x = rsa.positions();
        assert_eq!(x.len(), radius.len());
        // The same decisions by brute force over all pairs, candidate by candidate.
        let mut placed: Vec<[f64; 3]> = Vec::new();
        let mut k = 0;
        while placed.len() < radius.len() {
            let i = placed.len();
            let p = pool[k];
            k += 1;
            if placed
                .iter()
                .enumerate()
                .all(|(j, q)| min_image_distance(&p, q, edge) >= radius[i] + radius[j])
            {
                placed.push(p);
            }
        }
        assert_eq!(k, used);
        assert_eq!(placed, x);
    }

    #[test]
    fn batches_give_the_placement_of_one_stream() {
        let radius = vec![1.0; 200];
        let edge = 16.0; // ν = 0.2
        let pool = candidates(3, 5_000, edge);
        let mut whole = RandomAddition::new(radius.clone(), edge, 1_000);
        let (used, state) = whole.add(&pool);
        assert_eq!(state, Addition::Complete);
        let mut parts = RandomAddition::new(radius, edge, 1_000);
        let mut at = 0;
        for size in [1, 7, 50, 1, 300].into_iter().cycle() {
            assert!(at < pool.len(), "the pool ran out");
            let (n, state) = parts.add(&pool[at..(at + size).min(pool.len())]);
            at += n;
            if state == Addition::Complete {
                break;
            }
        }
        assert_eq!(at, used);
        assert_eq!(parts.positions(), whole.positions());
    }

    #[test]
    fn a_cube_too_full_reports_the_sphere_and_its_draws() {
        // Two spheres of radius 1 in a cube of edge 2.2: any second centre lies within 1.91
        // (the half diagonal) of the first's nearest image, closer than the 2 they need.
        let mut rsa = RandomAddition::new(vec![1.0, 1.0], 2.2, 40);
        let (used, state) = rsa.add(&candidates(1, 100, 2.2));
        assert_eq!(
            state,
            Addition::NoRoom {
                sphere: 1,
                draws: 40
            }
        );
        assert_eq!(used, 41);
    }
}
