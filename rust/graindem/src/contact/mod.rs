//! Contact mechanics of two spheres (thesis §3.2).
//!
//! A contact is computed in three parts: the geometry of the pair ([`geometry`]: overlap
//! δ = r_i + r_j − |x_i − x_j| > 0, normal n from j to i, relative velocity at the contact
//! point), a normal law ([`linear`] or [`hertz`]) giving the scalar normal force f_n along n, and
//! a tangential law ([`tangential`]) with its spring history ξ and Coulomb limit.
//!
//! A [`ContactModel`] is the composition of one normal and one tangential law, chosen once per
//! scene; the force loop is generic over both so that no law is dispatched per contact, and a
//! frictionless scene carries no history and no torques. Parameters differ per material pair and
//! live in a [`PairTable`] built once.

pub mod geometry;
pub mod hertz;
pub mod linear;
pub mod pair;
pub mod pair_table;
pub mod tangential;

pub use geometry::ContactGeometry;
pub use hertz::HertzKuwabaraKono;
pub use linear::LinearSpringDashpot;
pub use pair_table::{PairParams, PairTable};
pub use tangential::{Frictionless, LinearTangential, MindlinTangential, TangentialLaw};

/// A normal contact law: scalar force along n (positive = repulsive), its tangent stiffness and
/// its stored elastic energy, as functions of the overlap δ, its rate δ̇ and the effective
/// diameter d_eff = 4 R_i R_j /(R_i + R_j).
pub trait NormalLaw: Copy + Send + Sync {
    /// f_n(δ, δ̇) [force].
    fn force(p: &PairParams, delta: f64, delta_dot: f64, d_eff: f64) -> f64;
    /// ∂f_n/∂δ of the elastic part [force/length].
    fn stiffness(p: &PairParams, delta: f64, d_eff: f64) -> f64;
    /// Elastic energy stored at overlap δ [energy].
    fn energy(p: &PairParams, delta: f64, d_eff: f64) -> f64;
}

/// Which normal law a scene uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NormalModel {
    /// Linear spring-dashpot, eq. 3.3.
    Linear,
    /// Hertz with Kuwabara–Kono damping, eq. 3.12.
    Hertz,
}

/// Which tangential law a scene uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TangentialModel {
    /// No tangential force, no rotation, no history.
    Frictionless,
    /// Constant tangential stiffness k_t (thesis §3.2.4, Tables 5.1, 5.2, 6.2).
    Linear,
    /// Mindlin stiffness k_t = kt · sqrt(R_eff δ) (LAMMPS `gran/hertz/history`, kt = 8 G*).
    Mindlin,
}

impl TangentialModel {
    /// k_t of a contact that can stick [force/length], by the law's [`TangentialLaw::stiffness`]
    /// at overlap δ: 0 without a tangential law, and for a pair with μ_s = 0, whose Coulomb
    /// bound μ_s f_n is zero, so that every tangential increment slides and its spring exerts no
    /// force. The measurements, the stability limit and the linear response take it from here.
    pub fn sticking_stiffness(self, p: &PairParams, overlap: f64, d_eff: f64) -> f64 {
        match self {
            _ if p.friction_static == 0.0 => 0.0,
            TangentialModel::Frictionless => 0.0,
            TangentialModel::Linear => LinearTangential::stiffness(p, overlap, d_eff),
            TangentialModel::Mindlin => MindlinTangential::stiffness(p, overlap, d_eff),
        }
    }
}

/// What happens when the dashpot would pull the spheres together at the end of a contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attraction {
    /// The thesis's model (Fig. 3.17): the total normal force may become attractive while δ > 0.
    /// This is what makes e = exp(−η₀ t_c) exact for the linear law.
    Allowed,
    /// f_n = max(f_n, 0) (MercuryDPM, LAMMPS): the contact ends at zero force.
    Clamped,
}

/// The composition chosen for a scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContactModel {
    pub normal: NormalModel,
    pub tangential: TangentialModel,
    pub attraction: Attraction,
}

impl ContactModel {
    /// True when the model needs rotation and tangential history.
    pub fn has_friction(&self) -> bool {
        self.tangential != TangentialModel::Frictionless
    }
}

/// Everything the force pass produced for one pair of the neighbour list: the force on i (the
/// force on j is its opposite), the torques on i and j, and the scalar normal force. All zero
/// when the pair does not overlap.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairForce {
    pub force: crate::math::Vec3,
    pub torque_i: crate::math::Vec3,
    pub torque_j: crate::math::Vec3,
    pub normal_force: f64,
    pub overlap: f64,
}
