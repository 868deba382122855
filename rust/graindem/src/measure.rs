//! Measurements as pure functions of a [`Simulation`] (thesis §5.2, eqs. 3.10, 5.4–5.5).

use crate::contact::{HertzKuwabaraKono, LinearSpringDashpot, NormalLaw, NormalModel};
use crate::math::{Mat3, Vec3};
use crate::neighbor::image_of;
use crate::periodic_box::Boundary;
use crate::simulation::Simulation;

/// Energies of the current state [energy].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Energies {
    /// Σ ½ m |v|² over mobile particles (v relative to the affine field).
    pub kinetic_translational: f64,
    /// Σ ½ I |ω|² over mobile particles.
    pub kinetic_rotational: f64,
    /// Normal elastic energy: Σ ½ k δ² (linear) or Σ (2/5) k_H δ^{5/2} (Hertz, eq. 3.10).
    pub elastic_normal: f64,
    /// Tangential springs: Σ ½ k_t |ξ|² with the current k_t, over the pairs with μ_s > 0
    /// (`TangentialModel::sticking_stiffness`: the springs of the others exert no force).
    pub elastic_tangential: f64,
    /// Bonded springs: Σ ½ k (|l| − l₀)².
    pub bonded: f64,
}

impl Energies {
    /// Sum of all parts.
    pub fn total(&self) -> f64 {
        self.kinetic_translational
            + self.kinetic_rotational
            + self.elastic_normal
            + self.elastic_tangential
            + self.bonded
    }
}

/// One overlapping pair of the last force evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub i: u32,
    pub j: u32,
    /// Branch vector l = x_i − x_j (with image).
    pub branch: Vec3,
    pub overlap: f64,
    /// Scalar normal force (positive = repulsive), dashpot included.
    pub normal_force: f64,
    /// Total force on i.
    pub force: Vec3,
    /// Tangential spring ξ (zero when frictionless).
    pub spring: Vec3,
}

/// The overlapping pairs of the last force evaluation, sorted by (i, j).
pub fn contacts(sim: &Simulation) -> Vec<Contact> {
    let p = sim.particles();
    let periodic = sim.boundary().periodic();
    sim.contact_records()
        .iter()
        .map(|c| {
            let mut branch = p.position[c.i as usize] - p.position[c.j as usize];
            if let Some(b) = periodic {
                branch += b.image_offset(image_of(c.image));
            }
            Contact {
                i: c.i,
                j: c.j,
                branch,
                overlap: c.force.overlap,
                normal_force: c.force.normal_force,
                force: c.force.force,
                spring: c.spring,
            }
        })
        .collect()
}

/// Energies of the current state.
pub fn energies(sim: &Simulation) -> Energies {
    let p = sim.particles();
    let mut e = Energies::default();
    for i in 0..p.len() {
        if p.fixed[i] {
            continue;
        }
        e.kinetic_translational += 0.5 * p.mass[i] * p.velocity[i].norm_squared();
        e.kinetic_rotational += 0.5 * p.inertia[i] * p.angular_velocity[i].norm_squared();
    }
    if let Some(model) = sim.model() {
        for c in contacts(sim) {
            let (i, j) = (c.i as usize, c.j as usize);
            let (ri, rj) = (p.radius[i], p.radius[j]);
            let d_eff = 4.0 * ri * rj / (ri + rj);
            let pp = sim.table().get(p.material[i], p.material[j]);
            e.elastic_normal += match model.normal {
                NormalModel::Linear => LinearSpringDashpot::energy(pp, c.overlap, d_eff),
                NormalModel::Hertz => HertzKuwabaraKono::energy(pp, c.overlap, d_eff),
            };
            let kt = model.tangential.sticking_stiffness(pp, c.overlap, d_eff);
            e.elastic_tangential += 0.5 * kt * c.spring.norm_squared();
        }
    }
    for b in sim.bonds() {
        let (i, j) = (b.i as usize, b.j as usize);
        let mut l = p.position[i] - p.position[j];
        if let Boundary::Periodic(bx) = sim.boundary() {
            l += bx.image_offset(bx.minimum_image_shift(&p.position[i], &p.position[j]));
        }
        e.bonded += b.energy(&l);
    }
    e
}

/// Contact stress σ = (1/V) Σ_c l^c ⊗ f^c (eq. 5.4), compression positive; `None` in an open
/// domain (no volume).
pub fn contact_stress(sim: &Simulation) -> Option<Mat3> {
    let b = sim.boundary().periodic()?;
    let mut s = Mat3::zeros();
    for c in contacts(sim) {
        s += c.branch * c.force.transpose();
    }
    Some(s / b.volume())
}

/// Kinetic stress (1/V) Σ m v ⊗ v of the fluctuating velocities.
pub fn kinetic_stress(sim: &Simulation) -> Option<Mat3> {
    let b = sim.boundary().periodic()?;
    let p = sim.particles();
    let mut s = Mat3::zeros();
    for i in 0..p.len() {
        s += p.velocity[i] * p.velocity[i].transpose() * p.mass[i];
    }
    Some(s / b.volume())
}

/// Volume fraction ν = Σ V_i / V (eq. 5.1).
pub fn volume_fraction(sim: &Simulation) -> Option<f64> {
    let b = sim.boundary().periodic()?;
    Some(sim.particles.solid_volume() / b.volume())
}

/// Total linear momentum Σ m v of mobile particles.
pub fn momentum(sim: &Simulation) -> Vec3 {
    let p = sim.particles();
    (0..p.len())
        .filter(|&i| !p.fixed[i])
        .map(|i| p.velocity[i] * p.mass[i])
        .fold(Vec3::zeros(), |a, b| a + b)
}
