//! Restarted GMRES (Saad & Schultz 1986) with right Jacobi preconditioning, for the stiffness of
//! a frictional network that carries tangential forces. There the incremental law of a Coulomb
//! spring is not the Hessian of an energy: turning a loaded spring with its contact (the
//! (1/|l|) n f_tᵀ term) and the lever of a loaded spring about a turning normal are one-sided,
//! so H ≠ Hᵀ and conjugate gradients do not apply. The rigid translations are still a null
//! space on both sides (every contact pushes its particles with opposite forces), and are
//! projected out as in [`super::system`]. At every restart the solve also stops when q solves
//! the least-squares problem (`System::normal_residual`): the rest of the load lies outside the
//! range of H, and further cycles would not reduce it.

use crate::math::Vec3;
use crate::response::system::{dot, SolveReport, System};

/// Fewest Krylov vectors kept before a restart.
const MIN_RESTART: usize = 80;

/// Bytes the Krylov vectors of one cycle may take.
const BASIS_BYTES: usize = 256 << 20;

/// Krylov vectors kept before a restart for a system of `nodes` nodes: as many as there are
/// unknowns (GMRES without restarts, which cannot stagnate) while they fit in [`BASIS_BYTES`],
/// and never fewer than [`MIN_RESTART`]. With 80, the six solves of a glass packing of 256
/// spheres at 0.2 MPa (μ = 0.5) stopped at relative residuals of 4e-7–4e-6 and made no progress
/// from 50000 products to 800000 (restarted GMRES can stagnate completely), their moduli off by
/// 0.1–0.2 %; kept whole, the solves converge to 1e-10 in 1000 products.
fn restart_length(nodes: usize) -> usize {
    let unknowns = 3 * nodes;
    let fit = BASIS_BYTES / (unknowns * std::mem::size_of::<f64>()).max(1);
    unknowns.min(fit).max(MIN_RESTART)
}

/// Solves H q = g to |g − H q| ≤ `rtol` |g| in at most `max_iter` products.
pub fn solve(sys: &System<'_>, g: &[Vec3], rtol: f64, max_iter: usize) -> (Vec<Vec3>, SolveReport) {
    let n = sys.nodes();
    let mut g = g.to_vec();
    sys.project(&mut g);
    let g_norm = dot(&g, &g).sqrt();
    let mut q = vec![Vec3::zeros(); n];
    if g_norm == 0.0 {
        return (q, SolveReport::ZERO_LOAD);
    }
    let mut iterations = 0;
    let mut scratch = vec![Vec3::zeros(); n];
    let restart = restart_length(n);
    while iterations < max_iter {
        let r = sys.residual(&g, &q);
        let beta = dot(&r, &r).sqrt();
        if beta <= rtol * g_norm || (iterations > 0 && sys.normal_residual(&r) <= rtol) {
            break;
        }
        let mut basis: Vec<Vec<Vec3>> = vec![r.iter().map(|v| v / beta).collect()];
        // Hessenberg columns, rotated into triangular form as they come.
        let mut h: Vec<Vec<f64>> = Vec::new();
        let (mut cs, mut sn): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
        let mut rhs = vec![beta];
        while basis.len() <= restart && iterations < max_iter {
            let j = basis.len() - 1;
            sys.precondition(&basis[j], &mut scratch);
            let mut w = vec![Vec3::zeros(); n];
            sys.apply(&scratch, &mut w);
            iterations += 1;
            let mut col = vec![0.0; j + 2];
            for (i, v) in basis.iter().enumerate() {
                col[i] = dot(&w, v);
                w.iter_mut()
                    .zip(v.iter())
                    .for_each(|(w, v)| *w -= v * col[i]);
            }
            col[j + 1] = dot(&w, &w).sqrt();
            for i in 0..j {
                let t = cs[i] * col[i] + sn[i] * col[i + 1];
                col[i + 1] = -sn[i] * col[i] + cs[i] * col[i + 1];
                col[i] = t;
            }
            let d = col[j].hypot(col[j + 1]);
            let (c, s) = if d > 0.0 {
                (col[j] / d, col[j + 1] / d)
            } else {
                (1.0, 0.0)
            };
            let next_norm = col[j + 1];
            col[j] = d;
            col[j + 1] = 0.0;
            cs.push(c);
            sn.push(s);
            rhs.push(-s * rhs[j]);
            rhs[j] *= c;
            h.push(col);
            if rhs[j + 1].abs() <= rtol * g_norm || next_norm == 0.0 {
                break;
            }
            basis.push(w.iter().map(|v| v / next_norm).collect());
        }
        // Back substitution for the k coefficients y, then q += D⁻¹ Σ y_i v_i.
        let k = h.len();
        let mut y = vec![0.0; k];
        for i in (0..k).rev() {
            let s: f64 = ((i + 1)..k).map(|m| h[m][i] * y[m]).sum();
            y[i] = (rhs[i] - s) / h[i][i];
        }
        let mut step = vec![Vec3::zeros(); n];
        for (yi, v) in y.iter().zip(basis.iter()) {
            step.iter_mut()
                .zip(v.iter())
                .for_each(|(s, v)| *s += v * *yi);
        }
        sys.precondition(&step, &mut scratch);
        q.iter_mut().zip(scratch.iter()).for_each(|(q, s)| *q += s);
        if rhs[k].abs() <= rtol * g_norm {
            break;
        }
    }
    sys.project(&mut q);
    let report = sys.report(&g, &q, rtol, iterations);
    (q, report)
}
