//! The contact network of a relaxed state, as the linear response sees it: for every touching
//! pair its geometry, its elastic normal force and tangent stiffness, and (with friction) its
//! tangential force and stiffness; then the rattlers removed.
//!
//! Per contact c = (i, j) with branch l = x_i − x_j (+ image), n = l/|l|, overlap δ:
//! - normal force f_n and tangent stiffness k_n = ∂f_n/∂δ: linear law k (eq. 3.3), Hertz
//!   (3/2) k_H δ^{1/2} (eq. 3.12);
//! - tangential force f_t = −k_t ξ from the stored spring ξ (thesis §3.2.4; the dashpots are
//!   silent at rest), stiffness k_t and its slope k_t' = ∂k_t/∂δ (0 for a constant k_t,
//!   k_t/(2δ) for Mindlin's k_t ∝ δ^{1/2}) — for a pair with μ_s > 0 only. A pair with
//!   μ_s = 0 has a Coulomb bound μ_s f_n = 0: every tangential increment slides, so it carries
//!   neither tangential force nor stiffness, whatever the tangential law.
//!
//! Rotations are degrees of freedom when some contact can carry a tangential force: a
//! tangential law and a pair of the scene's materials with μ_s > 0 ([`frictional`]). A scene
//! whose every pair has μ_s = 0 responds as a frictionless one, with or without a tangential
//! law.
//!
//! Rattlers ([`crate::rattlers`]: fewer than 4 contacts without friction, 2 with) are removed
//! with their contacts, repeatedly; what is left is the load-bearing network.

use crate::contact::tangential::rotate_into_plane;
use crate::contact::{
    ContactGeometry, HertzKuwabaraKono, LinearSpringDashpot, NormalLaw, NormalModel,
    TangentialModel,
};
use crate::error::{invalid, Result};
use crate::math::Vec3;
use crate::periodic_box::Boundary;
use crate::rattlers::rattlers;
use crate::simulation::Simulation;

/// Relative distance below the Coulomb limit μ_s f_n at which a contact counts as sliding.
const COULOMB_MARGIN: f64 = 1e-6;

/// One contact of the network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkContact {
    pub i: usize,
    pub j: usize,
    /// l = x_i − x_j (+ image) [length].
    pub branch: Vec3,
    /// Elastic normal force f_n > 0 repulsive [force].
    pub normal_force: f64,
    /// k_n = ∂f_n/∂δ [force/length].
    pub normal_stiffness: f64,
    /// f_t = −k_t ξ, force on i [force].
    pub tangential_force: Vec3,
    /// k_t [force/length].
    pub tangential_stiffness: f64,
    /// k_t' / k_t [1/length].
    pub tangential_log_slope: f64,
    /// |f_t| has reached μ_s f_n.
    pub at_coulomb_limit: bool,
}

impl NetworkContact {
    /// |l|.
    pub fn length(&self) -> f64 {
        self.branch.norm()
    }
    /// n = l/|l|.
    pub fn normal(&self) -> Vec3 {
        self.branch / self.branch.norm()
    }
    /// Total contact force on i, f_n n + f_t.
    pub fn force(&self) -> Vec3 {
        self.normal() * self.normal_force + self.tangential_force
    }
}

/// The load-bearing contact network.
#[derive(Debug, Clone)]
pub struct Network {
    /// Contacts between retained particles.
    pub contacts: Vec<NetworkContact>,
    /// Per particle, its index among the retained ones, or `None` for a rattler.
    pub node: Vec<Option<u32>>,
    /// Removed particles, in increasing order.
    pub removed: Vec<u32>,
    /// Number of retained particles.
    pub retained: usize,
    /// Whether rotations are degrees of freedom (frictional contacts).
    pub rotation: bool,
    /// Radii of all particles [length].
    pub radius: Vec<f64>,
    /// Cell volume [length³].
    pub volume: f64,
}

impl Network {
    /// Extracts the network of the current state of `sim`.
    pub fn of(sim: &Simulation) -> Result<Self> {
        let Boundary::Periodic(cell) = &sim.boundary else {
            return Err(invalid(
                "box",
                "the linear response needs a periodic box; this scene has an open boundary",
            ));
        };
        let Some(model) = sim.model else {
            return Err(invalid("law", "the linear response needs a contact law"));
        };
        if !sim.bonds.is_empty() {
            return Err(invalid(
                "bonds",
                "the linear response covers contact networks only; this scene has bonds",
            ));
        }
        let p = &sim.particles;
        if let Some(i) = p.fixed.iter().position(|&f| f) {
            return Err(invalid(
                format!("fixed[{i}]"),
                "the linear response needs every particle mobile",
            ));
        }
        let rotation = frictional(sim);
        let mut contacts = Vec::new();
        {
            for (i, j, image, spring) in sim.pairs_by_id() {
                let (i, j) = (i as usize, j as usize);
                let branch = p.position[i] - p.position[j] + cell.image_offset(image);
                let (ri, rj) = (p.radius[i], p.radius[j]);
                let Some(g) = ContactGeometry::new(branch, ri, rj) else {
                    continue;
                };
                let pp = sim.table.get(p.material[i], p.material[j]);
                let (normal_force, normal_stiffness) = match model.normal {
                    NormalModel::Linear => (
                        LinearSpringDashpot::force(pp, g.overlap, 0.0, g.d_eff),
                        LinearSpringDashpot::stiffness(pp, g.overlap, g.d_eff),
                    ),
                    NormalModel::Hertz => (
                        HertzKuwabaraKono::force(pp, g.overlap, 0.0, g.d_eff),
                        HertzKuwabaraKono::stiffness(pp, g.overlap, g.d_eff),
                    ),
                };
                // A pair with μ_s = 0 slides at any tangential increment (module doc).
                let sticks = rotation && pp.friction_static > 0.0;
                let kt = model.tangential.sticking_stiffness(pp, g.overlap, g.d_eff);
                let log_slope = match model.tangential {
                    TangentialModel::Mindlin if sticks => 0.5 / g.overlap,
                    _ => 0.0,
                };
                let tangential_force = if sticks {
                    -rotate_into_plane(&spring, &g.normal) * kt
                } else {
                    Vec3::zeros()
                };
                let limit = pp.friction_static * normal_force.max(0.0);
                contacts.push(NetworkContact {
                    i,
                    j,
                    branch,
                    normal_force,
                    normal_stiffness,
                    tangential_force,
                    tangential_stiffness: kt,
                    tangential_log_slope: log_slope,
                    at_coulomb_limit: sticks
                        && tangential_force.norm() >= (1.0 - COULOMB_MARGIN) * limit,
                });
            }
        }
        let pairs: Vec<(u32, u32)> = contacts.iter().map(|c| (c.i as u32, c.j as u32)).collect();
        let (node, removed) = numbered(&rattlers(p.len(), &pairs, if rotation { 2 } else { 4 }));
        contacts.retain(|c| node[c.i].is_some() && node[c.j].is_some());
        Ok(Network {
            contacts,
            retained: p.len() - removed.len(),
            node,
            removed,
            rotation,
            radius: p.radius.clone(),
            volume: cell.volume(),
        })
    }

    /// Number of contacts at the Coulomb limit.
    pub fn at_coulomb_limit(&self) -> usize {
        self.contacts.iter().filter(|c| c.at_coulomb_limit).count()
    }
}

/// Whether the contacts of `sim` can carry tangential forces: a tangential law, and a pair of
/// the materials its particles have with μ_s > 0.
pub fn frictional(sim: &Simulation) -> bool {
    let has_law = sim.model.is_some_and(|m| m.has_friction());
    let n = sim.table.n_materials();
    let mut present = vec![false; n];
    for &m in &sim.particles.material {
        present[m as usize] = true;
    }
    let present: Vec<u32> = (0..n as u32).filter(|&m| present[m as usize]).collect();
    has_law
        && present.iter().any(|&a| {
            present
                .iter()
                .any(|&b| sim.table.get(a, b).friction_static > 0.0)
        })
}

/// Per particle its index among those kept (`None` for a rattler), and the rattlers in
/// increasing order.
fn numbered(rattler: &[bool]) -> (Vec<Option<u32>>, Vec<u32>) {
    let mut node = vec![None; rattler.len()];
    let mut removed = Vec::new();
    let mut next = 0u32;
    for (p, &r) in rattler.iter().enumerate() {
        if r {
            removed.push(p as u32);
        } else {
            node[p] = Some(next);
            next += 1;
        }
    }
    (node, removed)
}
