//! One contact's force, torques and spring update (thesis §3.2): the normal law on the overlap
//! δ and its rate δ̇ = −v_d·n, f_n n, and with friction the tangential spring ξ advanced by the
//! slip velocity of the contact point, v_s = (I − n n)(v − (r_a ω_a + r_b ω_b) × n), capped at
//! Coulomb's limit (`tangential::trial`, `tangential::slip`); the torques are −r_a n × f_t on a and −r_b n × f_t on
//! b. Forces in N, torques in N·m, velocities in m/s.
//!
//! The force pass evaluates pairs one at a time ([`evaluate`]) or several at once
//! (`forces::lanes`, which runs [`stick`] and [`outcome`] in every lane and [`coulomb`] in
//! those that slide); both perform the same operations, so they give the same bits.

use super::geometry::ContactGeometry;
use super::tangential::{self, TangentialLaw, Trial};
use super::{Attraction, NormalLaw, PairForce, PairParams};
use crate::math::Vec3;

/// The velocities one contact sees.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    /// Relative centre velocity v_a − v_b + L·l (m/s).
    pub velocity: Vec3,
    /// r_a ω_a + r_b ω_b (m/s); read only with friction.
    pub spin: Vec3,
    /// The relative velocity and spin the dashpots see when the integrator predicts them; read
    /// only when the kernel is told so (`PREDICTED`).
    pub damping: (Vec3, Vec3),
}

/// A touching pair evaluated up to Coulomb's test: what [`outcome`] and `tangential::slip`
/// need.
#[derive(Debug, Clone, Copy)]
pub struct Stick {
    /// Unit normal n from b to a.
    pub normal: Vec3,
    /// The overlap δ (m).
    pub overlap: f64,
    /// The normal force f_n (after clamping, when the model clamps), N.
    pub normal_force: f64,
    /// The elastic trial of the spring (zero without friction).
    pub trial: Trial,
    /// The tangential velocity the dashpot sees (m/s).
    pub damping_velocity: Vec3,
    /// k_t at this overlap (N/m).
    pub tangential_stiffness: f64,
}

/// The normal force and the tangential trial of the touching pair of geometry `g`, whose
/// spring is `spring` and slips over `dt` (s). With `PREDICTED` the dashpots see `k.damping`,
/// otherwise `k.velocity` and `k.spin`.
#[inline(always)]
pub fn stick<N: NormalLaw, T: TangentialLaw, const PREDICTED: bool>(
    p: &PairParams,
    g: &ContactGeometry,
    k: &Kinematics,
    spring: &Vec3,
    attraction: Attraction,
    dt: f64,
) -> Stick {
    let v_damp = if PREDICTED { k.damping.0 } else { k.velocity };
    let mut f_n = N::force(p, g.overlap, g.overlap_rate(&v_damp), g.d_eff);
    if attraction == Attraction::Clamped {
        f_n = f_n.max(0.0);
    }
    let n = g.normal;
    let mut s = Stick {
        normal: n,
        overlap: g.overlap,
        normal_force: f_n,
        trial: Trial {
            spring: Vec3::zeros(),
            force: Vec3::zeros(),
            slides: false,
        },
        damping_velocity: Vec3::zeros(),
        tangential_stiffness: 0.0,
    };
    if T::ACTIVE {
        let tangential_part = |v: Vec3| v - n * v.dot(&n);
        let v_slip = tangential_part(k.velocity - k.spin.cross(&n));
        let v_td = if PREDICTED {
            tangential_part(k.damping.0 - k.damping.1.cross(&n))
        } else {
            v_slip
        };
        let kt = T::stiffness(p, g.overlap, g.d_eff);
        s.trial = tangential::trial(spring, &n, &v_slip, &v_td, kt, p, f_n, dt);
        s.damping_velocity = v_td;
        s.tangential_stiffness = kt;
    }
    s
}

/// The force and torques of a pair evaluated as `s`, whose tangential force is `f_t`: the
/// force f_n n + f_t on a (i), the torques −r_a n × f_t on a and −r_b n × f_t on b (j).
#[inline(always)]
pub fn outcome<T: TangentialLaw>(s: &Stick, f_t: Vec3, ra: f64, rb: f64) -> PairForce {
    let mut force = s.normal * s.normal_force;
    let (mut torque_a, mut torque_b) = (Vec3::zeros(), Vec3::zeros());
    if T::ACTIVE {
        force += f_t;
        let arm = s.normal.cross(&f_t);
        torque_a = -arm * ra;
        torque_b = -arm * rb;
    }
    PairForce {
        force,
        torque_i: torque_a,
        torque_j: torque_b,
        normal_force: s.normal_force,
        overlap: s.overlap,
    }
}

/// The spring and tangential force of a pair evaluated as `s`: the trial's, or
/// `tangential::slip`'s where the trial exceeds Coulomb's limit.
#[inline(always)]
pub fn coulomb<T: TangentialLaw>(s: &Stick, p: &PairParams) -> (Vec3, Vec3) {
    if T::ACTIVE && s.trial.slides {
        tangential::slip(
            &s.trial,
            &s.damping_velocity,
            s.tangential_stiffness,
            p,
            s.normal_force,
        )
    } else {
        (s.trial.spring, s.trial.force)
    }
}

/// The force and torques of the touching pair of geometry `g` and radii `ra`, `rb`, advancing
/// its `spring` over `dt` (s) when the tangential law is active: [`stick`], then
/// [`coulomb`] and [`outcome`].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn evaluate<N: NormalLaw, T: TangentialLaw, const PREDICTED: bool>(
    p: &PairParams,
    g: &ContactGeometry,
    k: &Kinematics,
    ra: f64,
    rb: f64,
    spring: &mut Vec3,
    attraction: Attraction,
    dt: f64,
) -> PairForce {
    let s = stick::<N, T, PREDICTED>(p, g, k, spring, attraction, dt);
    let (xi, f_t) = coulomb::<T>(&s, p);
    if T::ACTIVE {
        *spring = xi;
    }
    outcome::<T>(&s, f_t, ra, rb)
}
