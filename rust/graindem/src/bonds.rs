//! Bonded springs of the introductory models (thesis chapter 2, eqs. 2.4, 2.7): a spring of
//! stiffness k [force/length] and rest length l₀ with a dashpot γ [mass/time] between two
//! particles,
//!
//! f_i = −[k (|l| − l₀) + γ (v_i − v_j)·n] n,  n = l/|l|, l = x_i − x_j,
//!
//! energy ½ k (|l| − l₀)². Bonds are few and summed serially, in their given order.

use crate::error::{invalid, non_negative, positive, Result};
use crate::math::Vec3;

/// One spring between particles `i` and `j`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bond {
    pub i: u32,
    pub j: u32,
    pub stiffness: f64,
    pub rest_length: f64,
    pub damping: f64,
}

impl Bond {
    /// Validates a bond against the particle count `n`.
    pub fn validate(&self, k: usize, n: usize) -> Result<()> {
        if self.i as usize >= n || self.j as usize >= n || self.i == self.j {
            return Err(invalid(
                format!("bonds[{k}]"),
                format!(
                    "joins particles {} and {}; both must differ and be below {n}",
                    self.i, self.j
                ),
            ));
        }
        positive(|| format!("bonds[{k}].stiffness"), self.stiffness)?;
        non_negative(|| format!("bonds[{k}].rest_length"), self.rest_length)?;
        non_negative(|| format!("bonds[{k}].damping"), self.damping)
    }

    /// Force on i (the force on j is its opposite) for branch `l` and relative velocity `v_ij`.
    #[inline]
    pub fn force(&self, l: &Vec3, v_ij: &Vec3) -> Vec3 {
        let len = l.norm();
        if len == 0.0 {
            return Vec3::zeros();
        }
        let n = l / len;
        -n * (self.stiffness * (len - self.rest_length) + self.damping * v_ij.dot(&n))
    }

    /// ½ k (|l| − l₀)².
    pub fn energy(&self, l: &Vec3) -> f64 {
        let s = l.norm() - self.rest_length;
        0.5 * self.stiffness * s * s
    }
}
