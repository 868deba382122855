//! Tangential contact law with history (thesis §3.2.4, eqs. 3.14, 3.15; Luding 2008 §2.2):
//!
//! f_t = −k_t ξ − γ_t v_t, capped at |f_t| ≤ μ_s f_n; on sliding the spring is reset so that
//! |f_t| = μ_d f_n.
//!
//! ξ is the tangential spring, accumulated over the life of the contact: each step it is first
//! turned into the current tangent plane keeping its length (ξ ← |ξ| (ξ − (ξ·n)n)/|ξ − (ξ·n)n|,
//! so a contact that rotates rigidly carries its spring along), then incremented by v_t Δt, with
//! v_t the tangential part of the contact-point velocity. On sliding,
//! ξ = −(μ_d f_n t̂ + γ_t v_t)/k_t. The spring is dropped when the contact opens.
//!
//! k_t [force/length] is either a constant ([`LinearTangential`], the thesis's tables) or
//! Mindlin's k_t = kt·sqrt(R_eff δ) ([`MindlinTangential`], kt = 8G* in LAMMPS's
//! `gran/hertz/history`); γ_t [mass/time].

use super::PairParams;
use crate::math::Vec3;

/// A tangential law: how k_t depends on the contact, and whether it has a spring at all.
pub trait TangentialLaw: Copy + Send + Sync {
    /// False for [`Frictionless`]: the force loop then skips history, torques and rotation.
    const ACTIVE: bool;
    /// Tangential stiffness k_t of the contact [force/length].
    fn stiffness(p: &PairParams, overlap: f64, d_eff: f64) -> f64;
}

/// No tangential force.
#[derive(Debug, Clone, Copy, Default)]
pub struct Frictionless;

impl TangentialLaw for Frictionless {
    const ACTIVE: bool = false;
    #[inline(always)]
    fn stiffness(_p: &PairParams, _overlap: f64, _d_eff: f64) -> f64 {
        0.0
    }
}

/// Constant k_t = `tangential_stiffness`.
#[derive(Debug, Clone, Copy, Default)]
pub struct LinearTangential;

impl TangentialLaw for LinearTangential {
    const ACTIVE: bool = true;
    #[inline(always)]
    fn stiffness(p: &PairParams, _overlap: f64, _d_eff: f64) -> f64 {
        p.tangential_stiffness
    }
}

/// Mindlin k_t = `tangential_stiffness` · sqrt(R_eff δ), R_eff = d_eff/4, evaluated as
/// kt · ½ sqrt(d_eff δ) (the same bits, since scaling by 1/4 and 1/2 is exact) so that it shares
/// the square root of the Hertz law.
#[derive(Debug, Clone, Copy, Default)]
pub struct MindlinTangential;

impl TangentialLaw for MindlinTangential {
    const ACTIVE: bool = true;
    #[inline(always)]
    fn stiffness(p: &PairParams, overlap: f64, d_eff: f64) -> f64 {
        p.tangential_stiffness * (0.5 * (d_eff * overlap).sqrt())
    }
}

/// Turns ξ into the tangent plane of `n`, keeping its length.
#[inline(always)]
pub fn rotate_into_plane(xi: &Vec3, n: &Vec3) -> Vec3 {
    let len2 = xi.norm_squared();
    if len2 == 0.0 {
        return *xi;
    }
    let projected = xi - n * xi.dot(n);
    let p2 = projected.norm_squared();
    if p2 == 0.0 {
        Vec3::zeros()
    } else {
        projected * (len2 / p2).sqrt()
    }
}

/// The spring and force of one step before Coulomb's limit is applied. A step of the law is
/// [`trial`], then [`slip`] where the trial force exceeds the limit (`contact::pair`).
#[derive(Debug, Clone, Copy)]
pub struct Trial {
    /// ξ turned into the tangent plane and advanced by v_slip Δt (m).
    pub spring: Vec3,
    /// f_t = −k_t ξ − γ_t v_damp (N).
    pub force: Vec3,
    /// Whether |f_t| exceeds μ_s max(f_n, 0).
    pub slides: bool,
}

/// The elastic trial of one step: `xi` rotated into the plane normal to `n`, advanced by
/// `v_slip` (the tangential contact-point velocity) over `dt`, and the force it exerts with the
/// dashpot on `v_damp` (the same velocity unless the integrator predicts velocities); the limit
/// uses max(f_n, 0) of the normal force `f_n`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn trial(
    xi: &Vec3,
    n: &Vec3,
    v_slip: &Vec3,
    v_damp: &Vec3,
    kt: f64,
    p: &PairParams,
    f_n: f64,
    dt: f64,
) -> Trial {
    let mut spring = rotate_into_plane(xi, n);
    spring += v_slip * dt;
    let force = -(spring * kt) - v_damp * p.tangential_damping;
    let limit = p.friction_static * f_n.max(0.0);
    Trial {
        spring,
        force,
        slides: force.norm_squared() > limit * limit,
    }
}

/// A sliding contact (thesis §3.2.4): the trial force scaled to μ_d max(f_n, 0), and the
/// spring that, with the dashpot on `v_damp`, exerts that force (unchanged when k_t = 0).
/// Returns (spring, force).
#[inline(always)]
pub fn slip(t: &Trial, v_damp: &Vec3, kt: f64, p: &PairParams, f_n: f64) -> (Vec3, Vec3) {
    let fmag = t.force.norm_squared().sqrt();
    let slide = t.force * (p.friction_dynamic * f_n.max(0.0) / fmag);
    let spring = if kt > 0.0 {
        -(slide + v_damp * p.tangential_damping) / kt
    } else {
        t.spring
    };
    (spring, slide)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(mu: f64) -> PairParams {
        PairParams {
            stiffness: 1.0,
            tangential_stiffness: 2.0,
            friction_static: mu,
            friction_dynamic: mu,
            ..Default::default()
        }
    }

    #[test]
    fn spring_grows_elastically_then_caps_at_mu_fn() {
        let p = params(0.5);
        let n = Vec3::new(1.0, 0.0, 0.0);
        let v = Vec3::new(0.0, 1.0, 0.0);
        let mut xi = Vec3::zeros();
        let (dt, f_n) = (0.01, 1.0);
        for step in 1..=100 {
            let t = trial(&xi, &n, &v, &Vec3::zeros(), 2.0, &p, f_n, dt);
            let (spring, force) = if t.slides {
                slip(&t, &Vec3::zeros(), 2.0, &p, f_n)
            } else {
                (t.spring, t.force)
            };
            xi = spring;
            let elastic = 2.0 * step as f64 * dt;
            if (elastic - 0.5).abs() < 1e-9 {
                continue; // at the limit itself round-off decides
            } else if elastic < 0.5 {
                assert!(!t.slides);
                assert!((force.y + elastic).abs() < 1e-12);
            } else {
                assert!(t.slides);
                assert!((force.norm() - 0.5).abs() < 1e-12);
                assert!((xi.norm() * 2.0 - 0.5).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn rotation_keeps_the_spring_length() {
        let xi = Vec3::new(0.0, 3.0, 0.0);
        let a: f64 = 0.3;
        let n = Vec3::new(a.cos(), a.sin(), 0.0);
        let r = rotate_into_plane(&xi, &n);
        assert!((r.norm() - 3.0).abs() < 1e-12);
        assert!(r.dot(&n).abs() < 1e-12);
    }
}
