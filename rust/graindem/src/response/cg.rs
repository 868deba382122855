//! Preconditioned conjugate gradients (Hestenes & Stiefel 1952) for the symmetric stiffness of a
//! frictionless network, or of a frictional one without tangential pre-force, in the complement
//! of the rigid translations ([`super::system`]). From q₀ = 0 every iterate stays in the Krylov
//! space of g, which for a consistent singular positive semi-definite H lies in its range, so the
//! floppy modes that survive rattler removal are never excited.

use crate::math::Vec3;
use crate::response::system::{dot, SolveReport, System};

/// Solves H q = g to |g − H q| ≤ `rtol` |g| in at most `max_iter` products.
pub fn solve(sys: &System<'_>, g: &[Vec3], rtol: f64, max_iter: usize) -> (Vec<Vec3>, SolveReport) {
    let n = sys.nodes();
    let mut q = vec![Vec3::zeros(); n];
    // The translation part of g is round-off (every contact pushes both ways); it is dropped,
    // and the residual is measured against what is left.
    let mut g = g.to_vec();
    sys.project(&mut g);
    let mut r = g.clone();
    let g_norm = dot(&r, &r).sqrt();
    if g_norm == 0.0 {
        return (q, SolveReport::ZERO_LOAD);
    }
    let mut z = vec![Vec3::zeros(); n];
    sys.precondition(&r, &mut z);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut hp = vec![Vec3::zeros(); n];
    let mut iterations = 0;
    while iterations < max_iter {
        sys.apply(&p, &mut hp);
        iterations += 1;
        let php = dot(&p, &hp);
        if php <= 0.0 || php.is_nan() {
            break; // a direction of non-positive curvature: H is not semi-definite here
        }
        let a = rz / php;
        q.iter_mut().zip(p.iter()).for_each(|(q, p)| *q += p * a);
        r.iter_mut().zip(hp.iter()).for_each(|(r, h)| *r -= h * a);
        if dot(&r, &r).sqrt() <= rtol * g_norm {
            break;
        }
        sys.precondition(&r, &mut z);
        let rz_next = dot(&r, &z);
        let beta = rz_next / rz;
        rz = rz_next;
        p.iter_mut()
            .zip(z.iter())
            .for_each(|(p, z)| *p = z + *p * beta);
    }
    sys.project(&mut q);
    // The recursive residual may drift from the true one; the report judges by the true one.
    let report = sys.report(&g, &q, rtol, iterations);
    (q, report)
}
