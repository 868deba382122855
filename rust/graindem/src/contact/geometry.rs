//! Geometry of a sphere pair (thesis eq. 3.2): branch vector l = x_i − x_j (with the periodic
//! image of j), distance |l|, overlap δ = r_i + r_j − |l|, unit normal n = l/|l| from j to i,
//! effective diameter d_eff = 4 R_i R_j/(R_i + R_j) (eq. 3.6), and the relative velocity of the
//! contact point, v_c = v_i − v_j + L·l − (r_i ω_i + r_j ω_j) × n, where L is the velocity
//! gradient of a deforming periodic cell (the stored velocities are relative to the affine field
//! L·x, see `periodic_box.rs`). The lever arm of the tangential force is the full radius r_i, as
//! in LAMMPS's granular pair styles.

use crate::math::Vec3;

/// Geometry of one overlapping pair.
#[derive(Debug, Clone, Copy)]
pub struct ContactGeometry {
    /// Unit normal from j to i.
    pub normal: Vec3,
    /// Overlap δ > 0.
    pub overlap: f64,
    /// d_eff = 4 R_i R_j/(R_i + R_j).
    pub d_eff: f64,
    /// Branch vector l = x_i − x_j (+ image).
    pub branch: Vec3,
}

impl ContactGeometry {
    /// The geometry of spheres of radii `ri`, `rj` whose centres differ by `branch`, or `None`
    /// when they do not overlap.
    #[inline(always)]
    pub fn new(branch: Vec3, ri: f64, rj: f64) -> Option<Self> {
        let d2 = branch.norm_squared();
        Self::touches(d2, ri, rj).then(|| Self::unchecked(branch, d2, ri, rj))
    }

    /// Whether spheres of radii `ri`, `rj` whose centres lie |l|² = `d2` apart overlap (coincident
    /// centres do not count: they have no normal).
    #[inline(always)]
    pub fn touches(d2: f64, ri: f64, rj: f64) -> bool {
        let sum = ri + rj;
        !(d2 >= sum * sum || d2 == 0.0)
    }

    /// The formulas of [`ContactGeometry::new`] without its test, for `d2` = |`branch`|²: the
    /// values are meaningless unless [`ContactGeometry::touches`] holds. The pair kernel
    /// evaluates several pairs at once this way and discards the ones that do not touch.
    #[inline(always)]
    pub fn unchecked(branch: Vec3, d2: f64, ri: f64, rj: f64) -> Self {
        let sum = ri + rj;
        let dist = d2.sqrt();
        ContactGeometry {
            normal: branch * (1.0 / dist),
            overlap: sum - dist,
            d_eff: 4.0 * ri * rj / sum,
            branch,
        }
    }

    /// δ̇ = −(v_i − v_j)·n for the relative centre velocity `v_ij` (thesis §3.2.1).
    #[inline(always)]
    pub fn overlap_rate(&self, v_ij: &Vec3) -> f64 {
        -v_ij.dot(&self.normal)
    }
}

/// Reduced mass m_ij = m_i m_j/(m_i + m_j).
#[inline]
pub fn reduced_mass(mi: f64, mj: f64) -> f64 {
    mi * mj / (mi + mj)
}
