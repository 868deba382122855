//! A sparse matrix of 3×3 blocks in compressed-row form (BSR): the stiffness of a contact network
//! couples the three translations (and, with friction, the three rotations) of two particles, so
//! every non-zero comes as a dense 3×3 block between two "nodes" (a particle's translation or its
//! rotation). Vectors are one [`Vec3`] per node.

use rayon::prelude::*;

use crate::math::{Mat3, Vec3};

/// Block rows of at least this many nodes go to one thread.
const MIN_ROWS: usize = 256;

/// A square matrix of `n × n` blocks.
#[derive(Debug, Clone)]
pub struct BlockMatrix {
    n: usize,
    row_start: Vec<usize>,
    column: Vec<u32>,
    block: Vec<Mat3>,
}

impl BlockMatrix {
    /// Sums the triplets (row, column, block) into a matrix of `n × n` blocks. Duplicates are
    /// added in the order given, so the result does not depend on anything but the input.
    pub fn from_triplets(n: usize, mut triplets: Vec<(u32, u32, Mat3)>) -> Self {
        triplets.sort_by_key(|t| (t.0, t.1));
        let mut row_start = vec![0usize; n + 1];
        let mut column = Vec::with_capacity(triplets.len());
        let mut block: Vec<Mat3> = Vec::with_capacity(triplets.len());
        let mut last: Option<(u32, u32)> = None;
        for (r, c, b) in triplets {
            if last == Some((r, c)) {
                *block.last_mut().expect("a block was pushed for this key") += b;
            } else {
                column.push(c);
                block.push(b);
                row_start[r as usize + 1] += 1;
                last = Some((r, c));
            }
        }
        for r in 0..n {
            row_start[r + 1] += row_start[r];
        }
        BlockMatrix {
            n,
            row_start,
            column,
            block,
        }
    }

    /// Number of block rows (nodes).
    pub fn nodes(&self) -> usize {
        self.n
    }

    /// y = A x.
    pub fn apply(&self, x: &[Vec3], y: &mut [Vec3]) {
        y.par_iter_mut()
            .enumerate()
            .with_min_len(MIN_ROWS)
            .for_each(|(r, yr)| {
                let mut s = Vec3::zeros();
                for k in self.row_start[r]..self.row_start[r + 1] {
                    s += self.block[k] * x[self.column[k] as usize];
                }
                *yr = s;
            });
    }

    /// Aᵀ, built from the blocks transposed (each block of Aᵀ comes from one block of A, so
    /// nothing is summed).
    pub fn transpose(&self) -> BlockMatrix {
        let triplets = (0..self.n)
            .flat_map(|r| {
                (self.row_start[r]..self.row_start[r + 1])
                    .map(move |k| (self.column[k], r as u32, self.block[k].transpose()))
            })
            .collect();
        BlockMatrix::from_triplets(self.n, triplets)
    }

    /// ‖A‖_F = (Σ a_ij²)^½, summed in the order of the blocks.
    pub fn frobenius_norm(&self) -> f64 {
        self.block
            .iter()
            .map(|b| b.norm_squared())
            .sum::<f64>()
            .sqrt()
    }

    /// The diagonal entries, three per node.
    pub fn diagonal(&self) -> Vec<Vec3> {
        (0..self.n)
            .map(|r| {
                (self.row_start[r]..self.row_start[r + 1])
                    .find(|&k| self.column[k] as usize == r)
                    .map_or(Vec3::zeros(), |k| self.block[k].diagonal())
            })
            .collect()
    }

    /// max |A − Aᵀ| / max |A| over the entries (0 for a symmetric matrix).
    pub fn asymmetry(&self) -> f64 {
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for r in 0..self.n {
            for k in self.row_start[r]..self.row_start[r + 1] {
                let c = self.column[k] as usize;
                scale = scale.max(self.block[k].abs().max());
                let t = (self.row_start[c]..self.row_start[c + 1])
                    .find(|&m| self.column[m] as usize == r)
                    .map_or(Mat3::zeros(), |m| self.block[m].transpose());
                worst = worst.max((self.block[k] - t).abs().max());
            }
        }
        if scale > 0.0 {
            worst / scale
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets_are_summed_and_applied() {
        let a = Mat3::new(1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 3.0);
        let m = BlockMatrix::from_triplets(
            2,
            vec![
                (1, 0, a),
                (0, 0, Mat3::identity()),
                (1, 0, a),
                (1, 1, Mat3::identity() * 2.0),
            ],
        );
        let x = vec![Vec3::new(1.0, 1.0, 1.0), Vec3::new(0.0, 1.0, 0.0)];
        let mut y = vec![Vec3::zeros(); 2];
        m.apply(&x, &mut y);
        assert_eq!(y[0], Vec3::new(1.0, 1.0, 1.0));
        assert_eq!(y[1], Vec3::new(6.0, 4.0, 6.0));
        assert_eq!(m.diagonal()[1], Vec3::new(2.0, 2.0, 2.0));
        assert!(m.asymmetry() > 0.5);
        // xᵀ (A y) = (Aᵀ x)ᵀ y, and ‖A‖_F² = 1·3 + (2a)ᵀ(2a) + 4·3 = 3 + 4·15 + 12.
        let t = m.transpose();
        let (mut ax, mut tx) = (vec![Vec3::zeros(); 2], vec![Vec3::zeros(); 2]);
        let z = vec![Vec3::new(0.5, -1.0, 2.0), Vec3::new(3.0, 0.25, -1.5)];
        m.apply(&z, &mut ax);
        t.apply(&x, &mut tx);
        let dot = |a: &[Vec3], b: &[Vec3]| a.iter().zip(b).map(|(a, b)| a.dot(b)).sum::<f64>();
        assert_eq!(dot(&x, &ax), dot(&tx, &z));
        assert_eq!(m.frobenius_norm(), 75f64.sqrt());
    }
}
