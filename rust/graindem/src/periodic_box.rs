//! The simulation domain: open space, or a periodic parallelepiped that may deform.
//!
//! A periodic box is the matrix h whose columns are the three box vectors; a point has
//! fractional coordinates s = h⁻¹ x. The box deforms under a prescribed velocity gradient L
//! (ḣ = L h): each step both h and every position are mapped by (I + L Δt), so fractional
//! coordinates are unchanged by the affine part of the motion. Stored particle velocities are
//! relative to the affine field L·x (Yade's "fluctuation velocity"): a contact sees the relative
//! velocity v_i − v_j + L·l, and background damping acts on v alone (thesis §3.2.5 in a deforming
//! cell, design §2). Branch vectors use the minimum image, valid while every perpendicular width
//! of the box exceeds twice the interaction range (checked at every neighbour rebuild).

use crate::error::{invalid, Result};
use crate::math::{Mat3, Vec3};

/// A periodic, possibly deforming, parallelepiped.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodicBox {
    h: Mat3,
    h_inv: Mat3,
    velocity_gradient: Mat3,
}

impl PeriodicBox {
    /// A box with columns of `h` as box vectors, at rest.
    pub fn new(h: Mat3) -> Result<Self> {
        for v in h.iter() {
            if !v.is_finite() {
                return Err(invalid("box", "must be finite"));
            }
        }
        let det = h.determinant();
        if det.is_nan() || det <= 0.0 {
            return Err(invalid(
                "box",
                format!("has determinant {det}; its columns must be a right-handed basis"),
            ));
        }
        if !det.is_finite() {
            return Err(invalid(
                "box",
                "has a volume beyond the floating-point range (det h overflows)",
            ));
        }
        let h_inv = h
            .try_inverse()
            .filter(|m| m.iter().all(|v| v.is_finite()))
            .ok_or_else(|| invalid("box", "is singular to machine precision"))?;
        Ok(PeriodicBox {
            h,
            h_inv,
            velocity_gradient: Mat3::zeros(),
        })
    }

    /// An axis-aligned box of edges `lx`, `ly`, `lz`.
    pub fn cuboid(lx: f64, ly: f64, lz: f64) -> Result<Self> {
        Self::new(Mat3::from_diagonal(&Vec3::new(lx, ly, lz)))
    }

    /// The box matrix h (columns are the box vectors).
    pub fn h(&self) -> &Mat3 {
        &self.h
    }

    /// Replaces h (positions are not touched).
    pub fn set_h(&mut self, h: Mat3) -> Result<()> {
        let gradient = self.velocity_gradient;
        *self = Self::new(h)?;
        self.velocity_gradient = gradient;
        Ok(())
    }

    /// The velocity gradient L; the box deforms as ḣ = L h.
    pub fn velocity_gradient(&self) -> &Mat3 {
        &self.velocity_gradient
    }

    /// Sets L; it applies from the next drift of the integrator.
    pub fn set_velocity_gradient(&mut self, l: Mat3) -> Result<()> {
        if l.iter().any(|v| !v.is_finite()) {
            return Err(invalid("velocity_gradient", "must be finite"));
        }
        self.velocity_gradient = l;
        Ok(())
    }

    /// True when L ≠ 0.
    pub fn is_deforming(&self) -> bool {
        self.velocity_gradient.iter().any(|v| *v != 0.0)
    }

    /// Volume det h.
    pub fn volume(&self) -> f64 {
        self.h.determinant()
    }

    /// Distances between opposite faces, V/|a × b| etc.
    pub fn perpendicular_widths(&self) -> Vec3 {
        let (a, b, c) = (
            self.h.column(0).into_owned(),
            self.h.column(1).into_owned(),
            self.h.column(2).into_owned(),
        );
        let v = self.volume();
        Vec3::new(
            v / b.cross(&c).norm(),
            v / c.cross(&a).norm(),
            v / a.cross(&b).norm(),
        )
    }

    /// Fractional coordinates of `x`.
    #[inline]
    pub fn fractional(&self, x: &Vec3) -> Vec3 {
        self.h_inv * x
    }

    /// Cartesian coordinates of fractional `s`.
    #[inline]
    pub fn cartesian(&self, s: &Vec3) -> Vec3 {
        self.h * s
    }

    /// `x` wrapped into the box, fractional coordinates in [0, 1).
    pub fn wrap(&self, x: &Vec3) -> Vec3 {
        let mut s = self.fractional(x);
        for a in 0..3 {
            s[a] -= s[a].floor();
            if s[a] >= 1.0 {
                s[a] = 0.0;
            }
        }
        self.cartesian(&s)
    }

    /// The integer image `n` that makes x_i − x_j + h n the minimum image: n = −round(s_i − s_j)
    /// in fractional coordinates, rounding half away from zero.
    #[inline]
    pub fn minimum_image_shift(&self, xi: &Vec3, xj: &Vec3) -> [i32; 3] {
        let ds = self.h_inv * (xi - xj);
        [-nearest(ds[0]), -nearest(ds[1]), -nearest(ds[2])]
    }

    /// Cartesian offset h n of an integer image.
    #[inline]
    pub fn image_offset(&self, n: [i32; 3]) -> Vec3 {
        self.h * Vec3::new(n[0] as f64, n[1] as f64, n[2] as f64)
    }

    /// The affine map I + L Δt applied each step.
    pub fn step_map(&self, dt: f64) -> Mat3 {
        Mat3::identity() + self.velocity_gradient * dt
    }

    /// Advances h by one step of the affine map.
    pub fn advance(&mut self, map: &Mat3) -> Result<()> {
        let h = map * self.h;
        self.set_h(h)
    }
}

/// The domain of a scene.
#[derive(Debug, Clone, PartialEq)]
pub enum Boundary {
    /// Open space: no walls, no images.
    Open,
    /// A periodic box.
    Periodic(PeriodicBox),
}

impl Boundary {
    /// The periodic box, if any.
    pub fn periodic(&self) -> Option<&PeriodicBox> {
        match self {
            Boundary::Open => None,
            Boundary::Periodic(b) => Some(b),
        }
    }
}

/// `x.round()` as an integer. Wrapped positions differ by less than one box in fractional
/// coordinates, where the nearest integer is −1, 0 or 1: two comparisons give it, rather than
/// the library call `f64::round` is on baseline x86-64 (a neighbour build tests some fifty
/// candidates per particle, and the call took a quarter of the test's instructions).
#[inline(always)]
fn nearest(x: f64) -> i32 {
    if x.abs() < 1.5 {
        i32::from(x >= 0.5) - i32::from(x <= -0.5)
    } else {
        x.round() as i32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rounds_half_away_from_zero() {
        let mut cases = vec![0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 1e9, -1e9];
        for x in [0.5f64, 1.5] {
            // The neighbours of x in the floating-point numbers, on both sides of ±x.
            let (below, above) = (
                f64::from_bits(x.to_bits() - 1),
                f64::from_bits(x.to_bits() + 1),
            );
            cases.extend([below, above, -below, -above]);
        }
        let mut seed = 1u64;
        for _ in 0..10_000 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            cases.push(((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 7.0);
        }
        for x in cases {
            assert_eq!(nearest(x), x.round() as i32, "x = {x:e}");
        }
    }

    #[test]
    fn minimum_image_in_a_sheared_box() {
        let mut h = Mat3::from_diagonal(&Vec3::new(10.0, 10.0, 10.0));
        h[(0, 1)] = 2.0;
        let b = PeriodicBox::new(h).unwrap();
        let xi = Vec3::new(0.5, 0.5, 0.5);
        let xj = Vec3::new(9.5 + 2.0 * 0.95, 9.5, 0.5);
        let n = b.minimum_image_shift(&xi, &xj);
        let d = xi - xj + b.image_offset(n);
        assert!(d.norm() < 2.0, "{d:?}");
    }

    #[test]
    fn wrap_lands_in_the_unit_cell() {
        let b = PeriodicBox::cuboid(2.0, 3.0, 4.0).unwrap();
        let w = b.wrap(&Vec3::new(-0.5, 7.0, 4.0));
        assert!((w - Vec3::new(1.5, 1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn affine_map_preserves_fractional_coordinates() {
        let mut b = PeriodicBox::cuboid(2.0, 2.0, 2.0).unwrap();
        b.set_velocity_gradient(Mat3::from_diagonal(&Vec3::new(-0.1, 0.1, 0.0)))
            .unwrap();
        let x = Vec3::new(0.3, 1.1, 1.9);
        let s0 = b.fractional(&x);
        let m = b.step_map(0.01);
        b.advance(&m).unwrap();
        let s1 = b.fractional(&(m * x));
        assert!((s1 - s0).norm() < 1e-14);
    }
}
