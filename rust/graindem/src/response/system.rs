//! The linear system H q = g of the non-affine relaxation, as the Krylov solvers see it: the
//! stiffness matrix, a Jacobi preconditioner, and the projection that removes the null space of
//! rigid translations.
//!
//! A periodic network can be translated as a whole at no cost: H t = 0 for t = (e, …, e, 0) (the
//! same displacement e of every retained particle, no rotation), and tᵀ H = 0 too, because every
//! contact pushes its two particles with opposite forces. The system is singular but consistent
//! (tᵀ g = 0 for the same reason). The solvers work in the complement of these translations:
//! every vector they produce is projected, x ← x − ⟨x⟩_translation, which also keeps round-off
//! from drifting along the null space.
//!
//! Other floppy modes can survive the rattler removal: a frictional sphere held by two contacts
//! turns freely about the line through them. When the load has a part outside the range of H
//! along such a mode, no q balances it, and the residual stops at that part however long the
//! solver runs, while q, and the stress it carries, have converged. A solve therefore also
//! counts as converged when q solves the least-squares problem min |g − H q|, by the stopping
//! rule of LSQR (Paige & Saunders 1982): |P Hᵀ r| ≤ tol ‖H‖_F |r| for the residual r.

use std::sync::OnceLock;

use crate::math::Vec3;
use crate::reduce;
use crate::response::bsr::BlockMatrix;

/// H with its preconditioner and null-space projection.
pub struct System<'a> {
    matrix: &'a BlockMatrix,
    inverse_diagonal: Vec<Vec3>,
    translations: usize,
    /// ‖H‖_F.
    norm: f64,
    /// Hᵀ, built at the first least-squares test.
    transpose: OnceLock<BlockMatrix>,
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveReport {
    /// Matrix–vector products.
    pub iterations: usize,
    /// |g − H q| / |g| of the returned q (0 for g = 0).
    pub relative_residual: f64,
    /// |P Hᵀ r| / (‖H‖_F |r|) for r = g − H q (0 for r = 0): how far q is from solving the
    /// least-squares problem (module doc).
    pub normal_residual: f64,
    /// Whether either residual is within 10 `rtol` (the room is for the drift of the solvers'
    /// recursive residuals from the true one).
    pub converged: bool,
}

impl SolveReport {
    /// The report of a solve of g = 0.
    pub const ZERO_LOAD: SolveReport = SolveReport {
        iterations: 0,
        relative_residual: 0.0,
        normal_residual: 0.0,
        converged: true,
    };
}

/// Σ_a x_a · y_a in a thread-count independent order.
pub fn dot(x: &[Vec3], y: &[Vec3]) -> f64 {
    reduce::sum(x.len(), |a| x[a].dot(&y[a]))
}

impl<'a> System<'a> {
    /// `translations`: the first `translations` nodes are particle translations.
    pub fn new(matrix: &'a BlockMatrix, translations: usize) -> Self {
        let inverse_diagonal = matrix
            .diagonal()
            .iter()
            .map(|d| d.map(|v| if v > 0.0 { 1.0 / v } else { 1.0 }))
            .collect();
        System {
            matrix,
            inverse_diagonal,
            translations,
            norm: matrix.frobenius_norm(),
            transpose: OnceLock::new(),
        }
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.matrix.nodes()
    }

    /// Removes the mean translation.
    pub fn project(&self, x: &mut [Vec3]) {
        let t = self.translations;
        if t == 0 {
            return;
        }
        let [sx, sy, sz] = reduce::sums(t, |a| [x[a].x, x[a].y, x[a].z]);
        let mean = Vec3::new(sx, sy, sz) / t as f64;
        x[..t].iter_mut().for_each(|v| *v -= mean);
    }

    /// y = P H x.
    pub fn apply(&self, x: &[Vec3], y: &mut [Vec3]) {
        self.matrix.apply(x, y);
        self.project(y);
    }

    /// z = P D⁻¹ r.
    pub fn precondition(&self, r: &[Vec3], z: &mut [Vec3]) {
        z.iter_mut()
            .zip(r.iter().zip(self.inverse_diagonal.iter()))
            .for_each(|(z, (r, d))| *z = r.component_mul(d));
        self.project(z);
    }

    /// r = g − P H q.
    pub fn residual(&self, g: &[Vec3], q: &[Vec3]) -> Vec<Vec3> {
        let mut r = vec![Vec3::zeros(); g.len()];
        self.apply(q, &mut r);
        r.iter_mut().zip(g.iter()).for_each(|(r, g)| *r = g - *r);
        r
    }

    /// |P Hᵀ r| / (‖H‖_F |r|) for a residual `r` (0 for r = 0 or H = 0): zero when r is
    /// orthogonal to the range of P H, that is, when q solves min |g − P H q|.
    pub fn normal_residual(&self, r: &[Vec3]) -> f64 {
        let r_norm = dot(r, r).sqrt();
        if r_norm == 0.0 || self.norm == 0.0 {
            return 0.0;
        }
        let transpose = self.transpose.get_or_init(|| self.matrix.transpose());
        let mut s = vec![Vec3::zeros(); r.len()];
        transpose.apply(r, &mut s);
        self.project(&mut s);
        dot(&s, &s).sqrt() / (self.norm * r_norm)
    }

    /// How the solve of P H q = `g` (projected, |g| > 0) ended at `q` after `iterations`
    /// products, judged by the true residuals.
    pub fn report(&self, g: &[Vec3], q: &[Vec3], rtol: f64, iterations: usize) -> SolveReport {
        let r = self.residual(g, q);
        let relative_residual = dot(&r, &r).sqrt() / dot(g, g).sqrt();
        let normal_residual = self.normal_residual(&r);
        SolveReport {
            iterations,
            relative_residual,
            normal_residual,
            converged: relative_residual <= 10.0 * rtol || normal_residual <= 10.0 * rtol,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Mat3;
    use crate::response::{cg, gmres};

    /// A ring of `n` nodes, each coupled to the next by a random 3×3 block `c_k` (and its
    /// transpose, or a perturbed one when not `symmetric`), plus a diagonal that makes the
    /// matrix diagonally dominant.
    fn ring(n: usize, symmetric: bool) -> BlockMatrix {
        BlockMatrix::from_triplets(n, ring_blocks(n, symmetric))
    }

    /// The blocks of [`ring`].
    fn ring_blocks(n: usize, symmetric: bool) -> Vec<(u32, u32, Mat3)> {
        let mut s = 17u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut t = Vec::new();
        for k in 0..n {
            let c = Mat3::from_fn(|_, _| r());
            let back = if symmetric {
                c.transpose()
            } else {
                c.transpose() + Mat3::from_fn(|_, _| 0.3 * r())
            };
            let (a, b) = (k as u32, ((k + 1) % n) as u32);
            t.push((a, b, c));
            t.push((b, a, back));
            t.push((a, a, Mat3::identity() * 8.0));
        }
        t
    }

    fn solves(symmetric: bool) {
        let m = ring(50, symmetric);
        let sys = System::new(&m, 0);
        let x: Vec<Vec3> = (0..50).map(|k| Vec3::new(k as f64, 1.0, -0.5)).collect();
        let mut g = vec![Vec3::zeros(); 50];
        m.apply(&x, &mut g);
        let (q, report) = if symmetric {
            cg::solve(&sys, &g, 1e-12, 1000)
        } else {
            gmres::solve(&sys, &g, 1e-12, 1000)
        };
        assert!(
            report.converged && report.relative_residual < 1e-11,
            "{report:?}"
        );
        let err = q
            .iter()
            .zip(x.iter())
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max);
        // A diagonally dominant matrix has a condition number of a few: the error is of the
        // order of the residual.
        assert!(err < 1e-9 * 50.0, "error {err}");
    }

    #[test]
    fn conjugate_gradients_solve_a_symmetric_system() {
        solves(true);
    }

    #[test]
    fn gmres_solves_a_non_symmetric_system() {
        solves(false);
    }

    /// A ring of 50 nodes and a 51st coupled to nothing (a floppy mode), loaded where the ring
    /// is balanced by a known x and also on the 51st: that part lies outside the range of H.
    /// x solves the least-squares problem; the report must count it converged, with the load on
    /// the floppy node as the residual left, and must not count a q off x by 1e-6.
    #[test]
    fn a_load_partly_outside_the_range_is_solved_in_the_least_squares_sense() {
        let m = BlockMatrix::from_triplets(51, ring_blocks(50, false));
        let sys = System::new(&m, 0);
        let mut x: Vec<Vec3> = (0..50).map(|k| Vec3::new(k as f64, 1.0, -0.5)).collect();
        x.push(Vec3::zeros());
        let mut g = vec![Vec3::zeros(); 51];
        m.apply(&x, &mut g);
        g[50] = Vec3::new(1.0, -2.0, 0.5) * 1e-3;
        let outside = g[50].norm() / dot(&g, &g).sqrt();
        let report = sys.report(&g, &x, 1e-12, 7);
        assert!(report.converged, "{report:?}");
        assert!(report.normal_residual < 1e-13, "{report:?}");
        assert!(
            (report.relative_residual - outside).abs() < 1e-9 * outside,
            "{report:?}, outside {outside}"
        );
        let mut off = x.clone();
        off[7].y += 1e-6;
        let report = sys.report(&g, &off, 1e-12, 7);
        assert!(
            !report.converged && report.normal_residual > 1e-9,
            "{report:?}"
        );
        // A consistent load is judged by its residual as before.
        let mut consistent = g.clone();
        consistent[50] = Vec3::zeros();
        let report = sys.report(&consistent, &x, 1e-12, 7);
        assert!(
            report.converged && report.relative_residual < 1e-14,
            "{report:?}"
        );
    }

    #[test]
    fn the_translation_is_projected_out() {
        let m = ring(4, true);
        let sys = System::new(&m, 3);
        let mut x = vec![Vec3::new(1.0, 2.0, 3.0); 4];
        sys.project(&mut x);
        assert!(x[..3].iter().all(|v| v.amax() == 0.0));
        assert_eq!(x[3], Vec3::new(1.0, 2.0, 3.0));
    }
}
