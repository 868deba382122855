//! Small fixed-size algebra: the engine's vectors and matrices are nalgebra's 3-vectors and 3×3
//! matrices of `f64`. Every quantity is in the caller's consistent unit system (see `lib.rs`).

/// Scalar type of the engine.
pub type Real = f64;
/// A 3-vector (position, velocity, force, torque, ...).
pub type Vec3 = nalgebra::Vector3<Real>;
/// A 3×3 matrix (box matrix, velocity gradient, stress, fabric).
pub type Mat3 = nalgebra::Matrix3<Real>;

/// Builds a [`Vec3`] from an array.
#[inline]
pub fn vec3(a: [Real; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// Spectral norm bound used by the neighbour-list criterion: the Frobenius norm, which is an
/// upper bound of the largest singular value and cheap to evaluate.
#[inline]
pub fn norm_bound(m: &Mat3) -> Real {
    m.norm()
}

/// Whether every component of `v` is finite, tested without a branch per value (the compiler
/// turns it into vector instructions; stopping at the first that is not, as `Iterator::all`
/// does, kept a scalar loop with three branches per vector).
#[inline(always)]
pub fn all_finite(v: &[Vec3]) -> bool {
    v.iter().fold(true, |ok, x| {
        ok & x.x.is_finite() & x.y.is_finite() & x.z.is_finite()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_finds_any_component_that_is_not() {
        let mut x: Vec<Vec3> = (0..70)
            .map(|k| Vec3::new(k as f64, -0.5 * k as f64, 1.0 / (k + 1) as f64))
            .collect();
        x[3] = Vec3::new(f64::MAX, -f64::MAX, f64::MIN_POSITIVE / 4.0);
        x[5] = Vec3::new(-0.0, 0.0, -f64::MIN_POSITIVE);
        assert!(all_finite(&x));
        assert!(all_finite(&[]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for k in [0, 8, 69] {
                for c in 0..3 {
                    let mut y = x.clone();
                    y[k][c] = bad;
                    assert!(!all_finite(&y), "{bad} in component {c} of vector {k}");
                }
            }
        }
    }
}
