//! The stiffness of a contact network under a small motion, and the stress it gives.
//!
//! Degrees of freedom: the displacement u_p of every retained particle and, with friction, its
//! small rotation θ_p. The box deforms affinely by the displacement gradient E (x ← (I + E) x,
//! images included). For a contact c = (i, j), l = x_i − x_j (+ image), n = l/|l|,
//! P = I − n nᵀ, [a]× the matrix of a × ·:
//!
//! ```text
//! δl = E l + u_i − u_j                       change of the branch vector
//! W  = r_i θ_i + r_j θ_j                     rolling of the contact point (lever = radius)
//! δs = δl + [n]× W                           contact-point displacement (thesis §3.2.4)
//! ```
//!
//! Linearising the contact force f = f_n n + f_t on i (normal law; Coulomb spring in sticking,
//! turned with n keeping its length and incremented by P δs; torques T_i = −r_i n × f_t,
//! T_j = −r_j n × f_t) gives
//!
//! ```text
//! δf   = −A δl − k_t [n]× W
//! A    = k_n n nᵀ − (f_n/|l|) P + k_t P + (1/|l|) n f_tᵀ + (k_t'/k_t) f_t nᵀ
//! δT_i = r_i M δl − r_i k_t P W,   δT_j = r_j M δl − r_j k_t P W
//! M    = (1/|l|) [f_t]× P + k_t [n]× + (k_t'/k_t) [n]× f_t nᵀ
//! ```
//!
//! −(f_n/|l|) P is the geometric term of the pre-existing normal force (a loaded contact that
//! turns keeps its force along the new normal); the f_t terms are the same for the tangential
//! pre-force, and make the matrix non-symmetric. Summing over contacts gives the generalised
//! forces as −H q + g(E): H is assembled from the blocks of A, M, k_t [n]× and k_t P, g(E) from
//! the same with δl = E l. The relaxed (non-affine) motion solves H q = g(E).
//!
//! Stress (eq. 5.4, compression positive): σ = (1/V) Σ_c l ⊗ f, so with δV/V = tr E,
//!
//! ```text
//! δσ = −tr(E) σ + (1/V) Σ_c (δl ⊗ f + l ⊗ δf),
//! ```
//!
//! which is the tangent modulus of the periodic cell under affine deformation of the box,
//! pre-stress included. The affine (Voigt) estimate is the same with q = 0.

use crate::math::{Mat3, Vec3};
use crate::response::bsr::BlockMatrix;
use crate::response::network::{Network, NetworkContact};

/// [a]×, the matrix of a × ·.
fn cross_matrix(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// The 3×3 pieces of one contact (module doc).
#[derive(Debug, Clone, Copy)]
struct ContactBlocks {
    ti: u32,
    tj: u32,
    ri: f64,
    rj: f64,
    a: Mat3,
    m: Mat3,
    /// k_t [n]×
    kt_cross: Mat3,
    /// k_t P
    kt_p: Mat3,
}

impl ContactBlocks {
    fn new(c: &NetworkContact, net: &Network) -> Self {
        let n = c.normal();
        let len = c.length();
        let p = Mat3::identity() - n * n.transpose();
        let (kt, ft) = (c.tangential_stiffness, c.tangential_force);
        let nx = cross_matrix(&n);
        let a = n * n.transpose() * c.normal_stiffness - p * (c.normal_force / len)
            + p * kt
            + n * ft.transpose() / len
            + ft * n.transpose() * c.tangential_log_slope;
        let m = cross_matrix(&ft) * p / len
            + nx * kt
            + nx * ft * n.transpose() * c.tangential_log_slope;
        let node = |q: usize| net.node[q].expect("contacts join retained particles");
        ContactBlocks {
            ti: node(c.i),
            tj: node(c.j),
            ri: net.radius[c.i],
            rj: net.radius[c.j],
            a,
            m,
            kt_cross: nx * kt,
            kt_p: p * kt,
        }
    }
}

/// H, g(E) and δσ of a network.
pub struct Hessian<'a> {
    net: &'a Network,
    blocks: Vec<ContactBlocks>,
    /// The assembled H.
    pub matrix: BlockMatrix,
}

impl<'a> Hessian<'a> {
    /// Assembles H: nodes 0..N_r are the translations of the retained particles, N_r..2N_r their
    /// rotations (with friction).
    pub fn assemble(net: &'a Network) -> Self {
        let blocks: Vec<ContactBlocks> = net
            .contacts
            .iter()
            .map(|c| ContactBlocks::new(c, net))
            .collect();
        let nr = net.retained as u32;
        let nodes = if net.rotation { 2 * nr } else { nr };
        let mut t = Vec::with_capacity(blocks.len() * if net.rotation { 16 } else { 4 });
        for b in &blocks {
            let (ui, uj) = (b.ti, b.tj);
            t.push((ui, ui, b.a));
            t.push((ui, uj, -b.a));
            t.push((uj, ui, -b.a));
            t.push((uj, uj, b.a));
            if net.rotation {
                let (wi, wj) = (nr + b.ti, nr + b.tj);
                let (ri, rj) = (b.ri, b.rj);
                t.push((ui, wi, b.kt_cross * ri));
                t.push((ui, wj, b.kt_cross * rj));
                t.push((uj, wi, -b.kt_cross * ri));
                t.push((uj, wj, -b.kt_cross * rj));
                t.push((wi, ui, -b.m * ri));
                t.push((wi, uj, b.m * ri));
                t.push((wj, ui, -b.m * rj));
                t.push((wj, uj, b.m * rj));
                t.push((wi, wi, b.kt_p * (ri * ri)));
                t.push((wi, wj, b.kt_p * (ri * rj)));
                t.push((wj, wi, b.kt_p * (ri * rj)));
                t.push((wj, wj, b.kt_p * (rj * rj)));
            }
        }
        Hessian {
            net,
            blocks,
            matrix: BlockMatrix::from_triplets(nodes as usize, t),
        }
    }

    /// Number of translation nodes (the retained particles).
    pub fn translations(&self) -> usize {
        self.net.retained
    }

    /// True when H is symmetric by construction: no tangential pre-force anywhere.
    pub fn symmetric(&self) -> bool {
        self.net
            .contacts
            .iter()
            .all(|c| c.tangential_force == Vec3::zeros())
    }

    /// g(E): the generalised forces of the affine motion under the displacement gradient `e`.
    pub fn load(&self, e: &Mat3) -> Vec<Vec3> {
        let mut g = vec![Vec3::zeros(); self.matrix.nodes()];
        let nr = self.net.retained;
        for (b, c) in self.blocks.iter().zip(self.net.contacts.iter()) {
            let el = e * c.branch;
            let f = b.a * el;
            g[b.ti as usize] -= f;
            g[b.tj as usize] += f;
            if self.net.rotation {
                let t = b.m * el;
                g[nr + b.ti as usize] += t * b.ri;
                g[nr + b.tj as usize] += t * b.rj;
            }
        }
        g
    }

    /// σ = (1/V) Σ l ⊗ f of the retained contacts.
    pub fn stress(&self) -> Mat3 {
        let s: Mat3 = self
            .net
            .contacts
            .iter()
            .map(|c| c.branch * c.force().transpose())
            .sum();
        s / self.net.volume
    }

    /// δσ under the displacement gradient `e` with the relaxation `q` (None: affine motion).
    pub fn stress_change(&self, e: &Mat3, q: Option<&[Vec3]>) -> Mat3 {
        let nr = self.net.retained;
        let mut s = Mat3::zeros();
        for (b, c) in self.blocks.iter().zip(self.net.contacts.iter()) {
            let mut dl = e * c.branch;
            let mut w = Vec3::zeros();
            if let Some(q) = q {
                dl += q[b.ti as usize] - q[b.tj as usize];
                if self.net.rotation {
                    w = q[nr + b.ti as usize] * b.ri + q[nr + b.tj as usize] * b.rj;
                }
            }
            let df = -(b.a * dl) - b.kt_cross * w;
            s += dl * c.force().transpose() + c.branch * df.transpose();
        }
        s / self.net.volume - self.stress() * e.trace()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_matrix_is_the_cross_product() {
        let a = Vec3::new(0.3, -1.2, 2.0);
        let b = Vec3::new(-0.7, 0.4, 1.1);
        assert!((cross_matrix(&a) * b - a.cross(&b)).norm() < 1e-15);
    }
}
