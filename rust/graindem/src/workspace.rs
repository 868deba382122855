//! The particle state in the internal order the step loop works in.
//!
//! The neighbour list sorts particles spatially at every build (`neighbor.rs`) so that the force
//! pass reads memory nearly in order. The step loop keeps every per-particle array in that order;
//! [`crate::particles::Particles`] keeps the caller's order and is brought up to date at the end
//! of each run and by every setter. Nothing computed depends on the internal order: it only
//! decides where in memory a particle lives.

use rayon::prelude::*;

use crate::forces::{ActiveEntries, BlockResults, Mirrors};
use crate::integrate::ChunkReports;
use crate::math::Vec3;
use crate::neighbor::permute;
use crate::particles::Particles;

/// Fewest particles one task takes in the copies between the orders and in the reductions over
/// the particles outside the step loop: below that, waking a second thread costs more than the
/// loop.
pub(crate) const SYNC_PIECE: usize = 4096;

/// Per-particle arrays in internal order, plus the springs of the neighbour list's entries.
#[derive(Debug, Clone, Default)]
pub(crate) struct Workspace {
    /// Particle id of each internal index.
    pub ids: Vec<u32>,
    /// Internal index of each particle id.
    pub rank: Vec<u32>,
    pub position: Vec<Vec3>,
    pub velocity: Vec<Vec3>,
    pub angular_velocity: Vec<Vec3>,
    pub force: Vec<Vec3>,
    pub torque: Vec<Vec3>,
    /// Dashpot velocities of the predicting integrator (empty otherwise).
    pub damping_velocity: Vec<Vec3>,
    pub damping_angular_velocity: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inertia: Vec<f64>,
    pub inv_mass: Vec<f64>,
    pub inv_inertia: Vec<f64>,
    pub material: Vec<u32>,
    /// Tangential springs ξ, one per neighbour-list entry (empty when frictionless).
    pub springs: Vec<Vec3>,
    /// The springs before the last evaluation that may be repeated with records
    /// (`Simulation::record_last_evaluation`).
    pub springs_before: Vec<Vec3>,
    /// Zero dashpot velocities, swapped in for an elastic evaluation.
    pub at_rest: (Vec<Vec3>, Vec<Vec3>),
    /// The mirror slots of the neighbour list.
    pub mirrors: Mirrors,
    /// The entries of the neighbour list that may touch (invalidated at every build).
    pub active: ActiveEntries,
    /// What the blocks of the last pair pass returned, and the chunks of the last sweep:
    /// refilled in place, so that a step allocates nothing.
    pub block_results: BlockResults,
    pub chunk_reports: ChunkReports,
}

impl Workspace {
    /// The state of `p` in the caller's order.
    pub fn new(p: &Particles, predicted: bool) -> Self {
        let n = p.len();
        Workspace {
            ids: (0..n as u32).collect(),
            rank: (0..n as u32).collect(),
            position: p.position.clone(),
            velocity: p.velocity.clone(),
            angular_velocity: p.angular_velocity.clone(),
            force: p.force.clone(),
            torque: p.torque.clone(),
            damping_velocity: if predicted {
                p.velocity.clone()
            } else {
                Vec::new()
            },
            damping_angular_velocity: if predicted {
                p.angular_velocity.clone()
            } else {
                Vec::new()
            },
            radius: p.radius.clone(),
            mass: p.mass.clone(),
            inertia: p.inertia.clone(),
            inv_mass: p.inv_mass.clone(),
            inv_inertia: p.inv_inertia.clone(),
            material: p.material.clone(),
            springs: Vec::new(),
            springs_before: Vec::new(),
            at_rest: (Vec::new(), Vec::new()),
            mirrors: Mirrors::default(),
            active: ActiveEntries::default(),
            block_results: BlockResults::default(),
            chunk_reports: ChunkReports::default(),
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Moves particle `source[k]` to place k in every per-particle array.
    pub fn permute(&mut self, source: &[u32]) {
        permute(&mut self.ids, source);
        permute(&mut self.position, source);
        permute(&mut self.velocity, source);
        permute(&mut self.angular_velocity, source);
        permute(&mut self.force, source);
        permute(&mut self.torque, source);
        permute(&mut self.damping_velocity, source);
        permute(&mut self.damping_angular_velocity, source);
        permute(&mut self.radius, source);
        permute(&mut self.mass, source);
        permute(&mut self.inertia, source);
        permute(&mut self.inv_mass, source);
        permute(&mut self.inv_inertia, source);
        permute(&mut self.material, source);
        for (k, &id) in self.ids.iter().enumerate() {
            self.rank[id as usize] = k as u32;
        }
    }

    /// `user` (caller's order) in internal order.
    pub fn to_internal<T: Copy + Send + Sync>(&self, user: &[T]) -> Vec<T> {
        let mut internal = Vec::with_capacity(user.len());
        gather_into(&self.ids, user, &mut internal);
        internal
    }

    /// Takes the dynamic state of `p` (positions, velocities, forces, torques; caller's order)
    /// into the workspace, reusing its memory.
    pub fn sync_in(&mut self, p: &Particles) {
        self.sync_motion_in(p);
        gather_into(&self.ids, &p.force, &mut self.force);
        gather_into(&self.ids, &p.torque, &mut self.torque);
    }

    /// Takes what a force evaluation reads of `p` (caller's order): positions and velocities.
    pub fn sync_motion_in(&mut self, p: &Particles) {
        let ids = &self.ids;
        gather_into(ids, &p.position, &mut self.position);
        gather_into(ids, &p.velocity, &mut self.velocity);
        gather_into(ids, &p.angular_velocity, &mut self.angular_velocity);
    }

    /// Gives `p` what a force evaluation writes: forces and torques, and positions when
    /// `wrapped` (a neighbour build wraps them into the box).
    pub fn sync_forces_out(&self, p: &mut Particles, wrapped: bool) {
        p.force
            .par_iter_mut()
            .zip(p.torque.par_iter_mut())
            .zip(self.rank.par_iter())
            .with_min_len(SYNC_PIECE)
            .for_each(|((f, t), &k)| {
                *f = self.force[k as usize];
                *t = self.torque[k as usize];
            });
        if wrapped {
            self.to_user(&self.position, &mut p.position);
        }
    }

    /// Writes `internal` into `user` (caller's order).
    pub fn to_user<T: Copy + Send + Sync>(&self, internal: &[T], user: &mut [T]) {
        user.par_iter_mut()
            .zip(self.rank.par_iter())
            .with_min_len(SYNC_PIECE)
            .for_each(|(u, &k)| *u = internal[k as usize]);
    }

    /// Copies the dynamic state (positions, velocities, forces, torques) into `p`: one gather
    /// per particle id, in parallel pieces. (Scattering each array in internal order, one after
    /// the other on one thread, was a sixth of a one-step run at N = 10⁶.)
    pub fn sync_out(&self, p: &mut Particles) {
        let internal = (
            &self.position[..],
            &self.velocity[..],
            &self.angular_velocity[..],
            &self.force[..],
            &self.torque[..],
        );
        p.position
            .par_iter_mut()
            .zip(p.velocity.par_iter_mut())
            .zip(p.angular_velocity.par_iter_mut())
            .zip(p.force.par_iter_mut().zip(p.torque.par_iter_mut()))
            .zip(self.rank.par_iter())
            .with_min_len(SYNC_PIECE)
            .for_each(|((((x, v), w), (f, t)), &k)| {
                let k = k as usize;
                *x = internal.0[k];
                *v = internal.1[k];
                *w = internal.2[k];
                *f = internal.3[k];
                *t = internal.4[k];
            });
    }
}

/// `internal[k] = user[ids[k]]`, refilling `internal` in place.
fn gather_into<T: Copy + Send + Sync>(ids: &[u32], user: &[T], internal: &mut Vec<T>) {
    internal.clear();
    internal.par_extend(
        ids.par_iter()
            .with_min_len(SYNC_PIECE)
            .map(|&id| user[id as usize]),
    );
}
