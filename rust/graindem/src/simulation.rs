//! The simulation: the scene (particles, domain, pair table, contact model, bonds, springs) with
//! its workspace (particle arrays in internal order, neighbour list, thread pool) and the step
//! loop.
//!
//! Step order, velocity Verlet (the other integrators reuse the same pieces, see [`crate::integrate`]):
//! kick ½ → drift with affine remap and box advance → neighbour check/rebuild → forces → kick ½.
//! The closing kick ½ of a step is carried out in the sweep that opens the next one (and at the
//! end of a run), so a step makes two parallel sweeps: kick-kick-drift, then forces.
//! `set_velocity_gradient` and every state setter take effect at the next drift.
//!
//! The particles live in a spatially sorted internal order during a run (`workspace.rs`); the
//! caller's order is restored in [`Simulation::particles`] after every run and every setter.
//! The contacts of the last evaluation of a run are recorded for measurements.
//!
//! What must be saved for an exact restart is [`SceneState`]: positions, velocities, the box,
//! the springs, the forces of the last evaluation and the neighbour reference (so the rebuild
//! schedule after a restart is the one the uninterrupted run had).

use std::sync::Arc;

use rayon::prelude::*;

use crate::bonds::Bond;
use crate::contact::{
    ContactModel, Frictionless, HertzKuwabaraKono, LinearSpringDashpot, LinearTangential,
    MindlinTangential, NormalLaw, NormalModel, PairForce, PairTable, TangentialModel,
};
use crate::cpu::VectorUnit;
use crate::error::{finite, invalid, non_negative, positive, Error, Result};
use crate::forces::{
    complete, evaluates_lanes, pair_pass, ActiveEntries, BlockResults, BodyForces, ContactRecord,
    ForceInputs, Mirrors, PassSummary, Prefetch, RefreshInputs, CLEAN,
};
use crate::guard::{overlap_reason, KineticGuard};
use crate::integrate::{self, Completion, Integrator, KineticAt, Sweep, SweepArrays};
use crate::math::{Mat3, Vec3};
use crate::neighbor::{
    carry_over, check_box_width, image_of, image_offsets, spatial_order, NeighborList, ZERO_IMAGE,
};
use crate::particles::{check_finite_vectors, Particles, ParticlesInit};
use crate::periodic_box::{Boundary, PeriodicBox};
use crate::tune::Autotuner;
use crate::workers::Workers;
use crate::workspace::{Workspace, SYNC_PIECE};

/// Most worker threads a simulation may ask for (more only spawns idle threads; a runaway
/// value would exhaust the process's thread limit).
pub const MAX_THREADS: usize = 1024;

/// Parameters of the step loop.
#[derive(Debug, Clone, PartialEq)]
pub struct StepParams {
    /// Time step Δt [time].
    pub dt: f64,
    pub integrator: Integrator,
    /// Background damping γ_b [mass/time] on the velocity relative to the affine field (§3.2.5).
    pub background_damping: f64,
    /// Background damping γ_b,rot [mass·length²/time] on ω (0 by default).
    pub rotational_damping: f64,
    /// Gravity [length/time²].
    pub gravity: Vec3,
    /// Neighbour-list skin [length].
    pub skin: f64,
    /// A step stops with [`Error::Unstable`] when an overlap exceeds this fraction of a radius.
    pub max_overlap_fraction: f64,
    /// Worker threads; 0 takes rayon's default.
    pub threads: usize,
}

impl Default for StepParams {
    fn default() -> Self {
        StepParams {
            dt: 1e-3,
            integrator: Integrator::VelocityVerlet,
            background_damping: 0.0,
            rotational_damping: 0.0,
            gravity: Vec3::zeros(),
            skin: 0.0,
            max_overlap_fraction: 0.5,
            threads: 0,
        }
    }
}

impl StepParams {
    fn validate(&self) -> Result<()> {
        positive("dt", self.dt)?;
        non_negative("background_damping", self.background_damping)?;
        non_negative("rotational_damping", self.rotational_damping)?;
        for a in 0..3 {
            finite(|| format!("gravity[{a}]"), self.gravity[a])?;
        }
        non_negative("skin", self.skin)?;
        if self.threads > MAX_THREADS {
            return Err(invalid(
                "threads",
                format!("= {} must lie in 0..={MAX_THREADS}", self.threads),
            ));
        }
        positive("max_overlap_fraction", self.max_overlap_fraction)
    }
}

/// Everything an exact restart needs.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneState {
    pub position: Vec<Vec3>,
    pub velocity: Vec<Vec3>,
    pub angular_velocity: Vec<Vec3>,
    pub force: Vec<Vec3>,
    pub torque: Vec<Vec3>,
    pub h: Option<Mat3>,
    pub velocity_gradient: Mat3,
    pub time: f64,
    pub step: u64,
    /// Tangential springs (i, j, ξ) of the pairs in contact.
    pub springs: Vec<(u32, u32, Vec3)>,
    /// Positions at the last neighbour build, mapped with the box since then.
    pub neighbor_reference: Vec<Vec3>,
    pub neighbor_reference_h: Option<Mat3>,
    /// Per-contact results of the last force evaluation (i, j, result), overlapping pairs only.
    pub contacts: Vec<(u32, u32, PairForce)>,
    /// Whether `force` and `torque` hold the forces of the current state.
    pub forces_valid: bool,
    /// Whether a drift is still to be accounted for in the springs.
    pub slip_pending: bool,
}

/// The engine.
pub struct Simulation {
    /// The particles in the caller's order, brought up to date after every run and setter (read
    /// them here; change them through the setters).
    pub particles: Particles,
    pub(crate) boundary: Boundary,
    pub(crate) table: PairTable,
    pub(crate) model: Option<ContactModel>,
    pub(crate) bonds: Vec<Bond>,
    pub(crate) params: StepParams,
    pub(crate) time: f64,
    pub(crate) step: u64,
    /// The state the step loop works on, in internal order.
    pub(crate) work: Workspace,
    pub(crate) neighbors: Option<NeighborList>,
    /// The touching pairs of the last recorded force evaluation, sorted by (i, j).
    pub(crate) contacts: Vec<ContactRecord>,
    pub(crate) forces_valid: bool,
    /// A drift happened since the springs were last advanced: the next force evaluation
    /// increments them by v_t Δt. Evaluations without a drift (after a state edit, or for a
    /// measurement) leave them where they are: no time passed, so nothing slipped.
    pub(crate) slip_pending: bool,
    /// The blow-up test on the kinetic energy of each step ([`crate::guard`]).
    pub(crate) kinetic_guard: KineticGuard,
    /// During [`Simulation::evaluate_particles`] with `elastic`: dashpots and background
    /// damping see zero velocities.
    pub(crate) dashpots_at_rest: bool,
    /// Σ |f| and the number of the touching pairs of the last evaluation that was asked for
    /// them ([`Keep::ContactSum`]); `None` after any other.
    pub(crate) contact_sum: Option<(f64, u64)>,
    /// How to repeat the last [`Keep::ContactSum`] evaluation with records
    /// ([`Simulation::record_last_evaluation`]).
    replay: Option<Replay>,
    /// The last force evaluation still has to add the mirror slots and the body forces (done by
    /// the next integrator sweep; never true outside a run).
    pub(crate) incomplete: bool,
    /// Whether the pair pass prefetches, chosen by timing it ([`crate::tune`]).
    pub(crate) prefetch: Autotuner<Prefetch, 2>,
    /// The instructions the hot loops run on: the widest the processor has, unless pinned.
    pub(crate) vector: VectorUnit,
    pub(crate) pool: Arc<Workers>,
}

impl Simulation {
    /// Validates the inputs and builds the simulation. `model = None` means no contacts at all
    /// (bonded scenes): no neighbour search is done.
    pub fn new(
        particles: ParticlesInit,
        boundary: Boundary,
        table: PairTable,
        model: Option<ContactModel>,
        bonds: Vec<Bond>,
        params: StepParams,
    ) -> Result<Self> {
        params.validate()?;
        let mut particles = Particles::new(particles, table.n_materials())?;
        for (k, b) in bonds.iter().enumerate() {
            b.validate(k, particles.len())?;
        }
        if let Boundary::Periodic(b) = &boundary {
            for x in particles.position.iter_mut() {
                *x = b.wrap(x);
            }
        }
        let pool = Workers::new(params.threads, particles.len())
            .map_err(|e| invalid("threads", e.to_string()))?;
        let predicted = params.integrator == Integrator::VelocityVerletPredicted;
        let work = Workspace::new(&particles, predicted);
        let kinetic_guard = KineticGuard::new(&particles);
        let mut sim = Simulation {
            particles,
            boundary,
            table,
            model,
            bonds,
            params,
            time: 0.0,
            step: 0,
            work,
            neighbors: None,
            contacts: Vec::new(),
            forces_valid: false,
            slip_pending: false,
            kinetic_guard,
            dashpots_at_rest: false,
            contact_sum: None,
            replay: None,
            incomplete: false,
            prefetch: Autotuner::new(Prefetch::ALL),
            vector: VectorUnit::detect(),
            pool: Arc::new(pool),
        };
        sim.rebuild_neighbors()?;
        sim.sync_out();
        Ok(sim)
    }

    // ---- accessors -------------------------------------------------------------------------

    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn step_count(&self) -> u64 {
        self.step
    }
    pub fn params(&self) -> &StepParams {
        &self.params
    }
    pub fn boundary(&self) -> &Boundary {
        &self.boundary
    }
    pub fn table(&self) -> &PairTable {
        &self.table
    }
    pub fn model(&self) -> Option<ContactModel> {
        self.model
    }
    pub fn bonds(&self) -> &[Bond] {
        &self.bonds
    }
    /// The particles, in the caller's order.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }
    /// The neighbour list (in internal order, see `neighbor.rs`).
    pub fn neighbors(&self) -> Option<&NeighborList> {
        self.neighbors.as_ref()
    }
    /// Number of candidate pairs of the neighbour list.
    pub fn pair_count(&self) -> usize {
        self.neighbors.as_ref().map_or(0, |l| l.pair_count())
    }
    /// The touching pairs of the last force evaluation, sorted by (i, j), with their results
    /// and springs.
    pub fn contact_records(&self) -> &[ContactRecord] {
        &self.contacts
    }
    /// Number of neighbour-list builds so far.
    pub fn neighbor_builds(&self) -> u64 {
        self.neighbors.as_ref().map_or(0, |n| n.builds())
    }
    /// Whether the pair pass prefetches, as chosen by timing it so far (see [`Prefetch`]).
    pub fn prefetch(&self) -> Prefetch {
        self.prefetch.current()
    }
    /// Makes the pair pass always run `p`, not the faster choice; results do not change, only
    /// the speed (for tests and benchmarks of the choice itself).
    pub fn pin_prefetch(&mut self, p: Prefetch) {
        self.prefetch = Autotuner::new([p, p]);
    }
    /// The vector instructions the pair pass and the integrator sweep run on.
    pub fn vector_unit(&self) -> VectorUnit {
        self.vector
    }
    /// Makes the hot loops run on `unit`, or on the widest unit of this processor where that is
    /// narrower; results do not change, only the speed (for tests and benchmarks).
    pub fn pin_vector_unit(&mut self, unit: VectorUnit) {
        self.vector = unit.at_most();
    }
    fn rotation(&self) -> bool {
        self.model.is_some_and(|m| m.has_friction())
    }
    fn predicted(&self) -> bool {
        self.params.integrator == Integrator::VelocityVerletPredicted
    }
    /// Whether the dashpots see `damping_velocity` rather than the velocities themselves: with
    /// the predicting integrator, and during an elastic evaluation (where they are zero).
    fn separate_dashpots(&self) -> bool {
        self.predicted() || self.dashpots_at_rest
    }

    /// Changes the time step.
    pub fn set_dt(&mut self, dt: f64) -> Result<()> {
        positive("dt", dt)?;
        self.params.dt = dt;
        self.kinetic_guard.reset();
        Ok(())
    }

    /// Changes the background damping γ_b.
    pub fn set_background_damping(&mut self, gamma: f64) -> Result<()> {
        non_negative("background_damping", gamma)?;
        self.params.background_damping = gamma;
        self.forces_valid = false;
        self.kinetic_guard.reset();
        Ok(())
    }
    /// Changes the rotational background damping γ_b,rot [mass·length²/time] (torque −γ_b,rot ω).
    pub fn set_rotational_damping(&mut self, gamma: f64) -> Result<()> {
        non_negative("rotational_damping", gamma)?;
        self.params.rotational_damping = gamma;
        self.forces_valid = false;
        self.kinetic_guard.reset();
        Ok(())
    }

    /// Sets the velocity gradient L of the periodic box (from the next drift).
    pub fn set_velocity_gradient(&mut self, l: Mat3) -> Result<()> {
        self.kinetic_guard.reset();
        match &mut self.boundary {
            Boundary::Periodic(b) => b.set_velocity_gradient(l),
            Boundary::Open => Err(invalid(
                "velocity_gradient",
                "needs a periodic box; this scene has an open boundary",
            )),
        }
    }

    /// Replaces the box matrix and maps every position affinely with it.
    pub fn deform_box_to(&mut self, h: Mat3) -> Result<()> {
        let Boundary::Periodic(b) = &mut self.boundary else {
            return Err(invalid(
                "box",
                "needs a periodic box; this scene has an open boundary",
            ));
        };
        let old_inv = b
            .h()
            .try_inverse()
            .ok_or_else(|| invalid("box", "is singular"))?;
        // Refuse a box the neighbour list cannot use before anything is changed.
        let new_box = PeriodicBox::new(h)?;
        if self.model.is_some() {
            check_box_width(
                &new_box,
                2.0 * self.particles.max_radius() + self.params.skin,
            )?;
        }
        let map = h * old_inv;
        let old_box = b.clone();
        b.set_h(h)?;
        self.load_springs_affinely(&old_box, &map);
        for x in self.work.position.iter_mut() {
            *x = map * *x;
        }
        self.forces_valid = false;
        self.kinetic_guard.reset();
        let built = self.rebuild_neighbors();
        self.sync_out();
        built
    }

    /// An affine jump x ← M x moves contact i relative to j by Δl = (M − I) l: a sticking
    /// spring takes up its tangential part, ξ += Δl − (Δl·n′) n′ with n′ the new normal, exactly
    /// as a strain applied over many steps through the velocity gradient would load it. The
    /// Coulomb cap applies at the next force evaluation. The contacts are those recorded by the
    /// last force evaluation since the last neighbour build.
    fn load_springs_affinely(&mut self, old_box: &PeriodicBox, map: &Mat3) {
        if !self.rotation() {
            return;
        }
        let Some(list) = &self.neighbors else { return };
        let strain = map - Mat3::identity();
        let w = &mut self.work;
        for c in &self.contacts {
            let (i, j) = (c.i, c.j);
            let Some(e) = list.find(i, j, &w.rank, &w.ids) else {
                continue;
            };
            let (ki, kj) = (w.rank[i as usize] as usize, w.rank[j as usize] as usize);
            let l = w.position[ki] - w.position[kj] + old_box.image_offset(image_of(c.image));
            let dl = strain * l;
            let n = (l + dl).normalize();
            w.springs[e] += dl - n * dl.dot(&n);
        }
    }

    /// Overwrites positions (validated) and rebuilds the neighbour list.
    pub fn set_positions(&mut self, position: Vec<Vec3>) -> Result<()> {
        self.check_vectors("position", &position)?;
        self.work.position = self.work.to_internal(&position);
        self.forces_valid = false;
        self.kinetic_guard.reset();
        let built = self.rebuild_neighbors();
        self.sync_out();
        built
    }

    /// Overwrites velocities (relative to the affine field).
    pub fn set_velocities(&mut self, velocity: Vec<Vec3>) -> Result<()> {
        self.check_vectors("velocity", &velocity)?;
        self.work.velocity = self.work.to_internal(&velocity);
        self.particles.velocity = velocity;
        self.forces_valid = false;
        self.kinetic_guard.reset();
        Ok(())
    }

    /// Overwrites angular velocities.
    pub fn set_angular_velocities(&mut self, w: Vec<Vec3>) -> Result<()> {
        self.check_vectors("angular_velocity", &w)?;
        self.work.angular_velocity = self.work.to_internal(&w);
        self.particles.angular_velocity = w;
        self.forces_valid = false;
        self.kinetic_guard.reset();
        Ok(())
    }

    /// Drops every tangential spring (a fresh contact network).
    pub fn clear_springs(&mut self) {
        self.work
            .springs
            .iter_mut()
            .for_each(|s| *s = Vec3::zeros());
        self.contacts
            .iter_mut()
            .for_each(|c| c.spring = Vec3::zeros());
        self.forces_valid = false;
        self.kinetic_guard.reset();
    }

    fn check_vectors(&self, field: &str, v: &[Vec3]) -> Result<()> {
        if v.len() != self.particles.len() {
            return Err(invalid(
                field,
                format!("has length {}, expected {}", v.len(), self.particles.len()),
            ));
        }
        check_finite_vectors(field, v)
    }

    /// Takes over the dynamic state of `particles` (positions, velocities, forces, torques)
    /// into the workspace, after code of the crate changed it there directly.
    pub(crate) fn sync_in(&mut self) {
        let pool = Arc::clone(&self.pool);
        pool.install(|| self.work.sync_in(&self.particles));
    }

    /// Evaluates the forces of the state held in `particles` (the caller's order), for the
    /// minimiser and the linear response, which move the particles there: positions and
    /// velocities are taken over, the neighbour list is rebuilt when `rebuild` and the motion
    /// calls for it, the springs slip by v_t Δt when `slip_pending`, and with `elastic` the
    /// dashpots and the background damping see zero velocities. The forces come back in
    /// `particles`; `keep` says what else is kept. With [`Keep::ContactSum`] the springs before
    /// the pass are kept too, so that [`Simulation::record_last_evaluation`] can repeat it with
    /// records.
    pub(crate) fn evaluate_particles(
        &mut self,
        rebuild: bool,
        elastic: bool,
        keep: Keep,
    ) -> Result<()> {
        self.replay = None;
        let pool = Arc::clone(&self.pool);
        let mut built = false;
        let out = pool.install(|| -> Result<()> {
            self.work.sync_motion_in(&self.particles);
            let mut moved = None;
            if let (true, Some(list)) = (rebuild, &self.neighbors) {
                let max_d2 = largest_displacement2(&self.work.position, list.reference());
                moved = Some(max_d2);
                if list.needs_rebuild(max_d2, &self.boundary) {
                    built = true;
                    self.rebuild_neighbors()?;
                    moved = Some(0.0);
                }
            }
            if keep == Keep::ContactSum {
                let w = &mut self.work;
                w.springs_before.resize(w.springs.len(), Vec3::zeros());
                w.springs_before.copy_from_slice(&w.springs);
                self.replay = Some(Replay {
                    elastic,
                    slip: self.slip_pending,
                });
            }
            if !elastic {
                return self.compute_forces(keep, false, moved);
            }
            let n = self.work.len();
            let w = &mut self.work;
            w.at_rest.0.resize(n, Vec3::zeros());
            w.at_rest.1.resize(n, Vec3::zeros());
            std::mem::swap(&mut w.damping_velocity, &mut w.at_rest.0);
            std::mem::swap(&mut w.damping_angular_velocity, &mut w.at_rest.1);
            self.dashpots_at_rest = true;
            let out = self.compute_forces(keep, false, moved);
            self.dashpots_at_rest = false;
            let w = &mut self.work;
            std::mem::swap(&mut w.damping_velocity, &mut w.at_rest.0);
            std::mem::swap(&mut w.damping_angular_velocity, &mut w.at_rest.1);
            out
        });
        pool.install(|| self.work.sync_forces_out(&mut self.particles, built));
        out
    }

    /// Repeats the last [`Keep::ContactSum`] evaluation of [`Simulation::evaluate_particles`]
    /// with records, from the springs it started from: the same forces, springs and error, and
    /// now the touching pairs. Nothing to do if there was none since.
    pub(crate) fn record_last_evaluation(&mut self) -> Result<()> {
        let Some(r) = self.replay.take() else {
            return Ok(());
        };
        std::mem::swap(&mut self.work.springs, &mut self.work.springs_before);
        self.slip_pending = r.slip;
        self.evaluate_particles(false, r.elastic, Keep::Contacts)
    }

    /// Every candidate pair (i < j, ids) of the neighbour list with the image of j and its
    /// spring, sorted by (i, j).
    pub(crate) fn pairs_by_id(&self) -> Vec<(u32, u32, [i32; 3], Vec3)> {
        let Some(list) = &self.neighbors else {
            return Vec::new();
        };
        let w = &self.work;
        let mut out = Vec::with_capacity(list.pair_count());
        for i in 0..w.len() {
            let k = w.rank[i] as usize;
            let first = list.offsets()[k] as usize;
            for (m, e) in list.of(k).iter().enumerate() {
                let spring = w
                    .springs
                    .get(first + m)
                    .copied()
                    .unwrap_or_else(Vec3::zeros);
                out.push((i as u32, w.ids[e.j as usize], image_of(e.image()), spring));
            }
        }
        out
    }

    /// Brings the caller-order particle arrays up to date with the workspace.
    pub(crate) fn sync_out(&mut self) {
        let pool = Arc::clone(&self.pool);
        pool.install(|| self.work.sync_out(&mut self.particles));
    }

    // ---- neighbour list ----------------------------------------------------------------------

    /// Wraps positions into the box, sorts the particles spatially and rebuilds the list,
    /// carrying the springs of the pairs that remain.
    pub(crate) fn rebuild_neighbors(&mut self) -> Result<()> {
        let Some(model) = self.model else {
            return Ok(());
        };
        let pool = Arc::clone(&self.pool);
        pool.install(|| {
            if let Boundary::Periodic(b) = &self.boundary {
                let b = b.clone();
                self.work
                    .position
                    .par_iter_mut()
                    .for_each(|x| *x = b.wrap(x));
            }
            let w = &self.work;
            let order = spatial_order(
                &w.position,
                &w.radius,
                &w.ids,
                &self.boundary,
                self.params.skin,
            )?;
            let old_ids = self.work.ids.clone();
            self.work.permute(&order.source);
            let mut list = NeighborList::new(self.params.skin);
            let w = &self.work;
            list.build(&order, &w.position, &w.radius, &w.ids, &self.boundary);
            let old = self.neighbors.replace(list);
            self.work.active.invalidate();
            // Its springs belong to the old list.
            self.replay = None;
            if model.has_friction() {
                let list = self.neighbors.as_ref().expect("built above");
                self.work.springs = match &old {
                    Some(old) => carry_over(
                        old,
                        &self.work.springs,
                        &old_ids,
                        list,
                        &self.work.ids,
                        &order.source,
                    ),
                    None => vec![Vec3::zeros(); list.entries().len()],
                };
            }
            if let (Some(old), Some(list)) = (old, self.neighbors.as_mut()) {
                list.count_builds_from(&old);
            }
            let list = self.neighbors.as_ref().expect("built above");
            self.work.mirrors.resize(list, model.has_friction());
            // The recorded contacts belong to the old list; the next evaluation records anew.
            self.contacts.clear();
            Ok(())
        })
    }

    // ---- forces ------------------------------------------------------------------------------

    /// Evaluates all forces at the current state (in the caller's thread pool), keeping what
    /// `keep` says besides. With `defer` (and no bonds) the mirror slots and body forces are
    /// left for the next integrator sweep to add (`incomplete`). `displacement2` is the largest
    /// squared displacement from the neighbour reference when the caller knows it (the sweep's
    /// report); it bounds which entries may touch (`ActiveEntries`).
    fn compute_forces(
        &mut self,
        keep: Keep,
        defer: bool,
        displacement2: Option<f64>,
    ) -> Result<()> {
        let record = keep == Keep::Contacts;
        let predicted = self.separate_dashpots();
        let defer = defer && self.bonds.is_empty();
        let mut summary = CLEAN;
        let images = image_offsets(self.boundary.periodic());
        if !record && evaluates_lanes(self.vector) {
            self.refresh_active(displacement2, &images);
        }
        let w = &mut self.work;
        let contacts = match (self.model, self.neighbors.as_ref()) {
            (Some(model), Some(list)) => {
                let gradient = self
                    .boundary
                    .periodic()
                    .filter(|b| b.is_deforming())
                    .map(|b| *b.velocity_gradient());
                let inp = ForceInputs {
                    position: &w.position,
                    velocity: &w.velocity,
                    angular_velocity: &w.angular_velocity,
                    damping: predicted.then_some((
                        w.damping_velocity.as_slice(),
                        w.damping_angular_velocity.as_slice(),
                    )),
                    radius: &w.radius,
                    material: &w.material,
                    ids: &w.ids,
                    rank: &w.rank,
                    table: &self.table,
                    images: &images,
                    velocity_gradient: gradient,
                    attraction: model.attraction,
                    slip_dt: if self.slip_pending {
                        self.params.dt
                    } else {
                        0.0
                    },
                    sum_contact_forces: keep == Keep::ContactSum,
                };
                let vector = self.vector;
                let contacts = &mut self.contacts;
                let mut pass = |prefetch| {
                    let out = Outputs {
                        springs: &mut w.springs,
                        force: &mut w.force,
                        torque: &mut w.torque,
                        mirrors: &mut w.mirrors,
                        records: record.then_some(contacts),
                        results: &mut w.block_results,
                        active: &w.active,
                        prefetch,
                        vector,
                    };
                    match (model.normal, predicted) {
                        (NormalModel::Linear, false) => {
                            dispatch_t::<LinearSpringDashpot, false>(model, &inp, list, out)
                        }
                        (NormalModel::Linear, true) => {
                            dispatch_t::<LinearSpringDashpot, true>(model, &inp, list, out)
                        }
                        (NormalModel::Hertz, false) => {
                            dispatch_t::<HertzKuwabaraKono, false>(model, &inp, list, out)
                        }
                        (NormalModel::Hertz, true) => {
                            dispatch_t::<HertzKuwabaraKono, true>(model, &inp, list, out)
                        }
                    }
                };
                // A recording pass is slower for reasons of its own: it is not timed.
                summary = if record {
                    pass(self.prefetch.current())
                } else {
                    self.prefetch.timed(pass)
                };
                true
            }
            _ => {
                w.force.iter_mut().for_each(|f| *f = Vec3::zeros());
                if record {
                    self.contacts.clear();
                }
                false
            }
        };
        self.slip_pending = false;
        self.contact_sum =
            (keep == Keep::ContactSum).then_some((summary.contact_force, summary.contacts));
        if keep == Keep::ContactSum {
            // They belong to an earlier state.
            self.contacts.clear();
        }
        let mut unstable = !summary.finite || summary.worst > self.params.max_overlap_fraction;
        if contacts && defer && !unstable {
            self.incomplete = true;
        } else {
            if contacts {
                self.complete_forces(self.bonds.is_empty());
            }
            if !self.bonds.is_empty() {
                self.add_bonds();
            }
            if !(contacts && self.bonds.is_empty()) {
                self.add_body_forces();
            }
            if !self.bonds.is_empty() || self.body_forces().active() {
                // Bonds and body forces are added after the pair sums were checked.
                let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
                let w = &self.work;
                let ok = w.force.par_iter().all(finite) && w.torque.par_iter().all(finite);
                summary.finite &= ok;
                unstable |= !ok;
            }
        }
        if unstable {
            self.forces_valid = false;
            return Err(self.instability(summary.worst, summary.finite));
        }
        self.forces_valid = true;
        Ok(())
    }

    /// Brings the entries the lane pass reads up to date with the current positions, given (or
    /// else measuring) their largest squared displacement from the neighbour reference;
    /// `images` are the offsets of the images in the current box.
    fn refresh_active(&mut self, displacement2: Option<f64>, images: &[Vec3; 27]) {
        let (Some(_), Some(list)) = (self.model, self.neighbors.as_ref()) else {
            return;
        };
        let w = &mut self.work;
        let d2 =
            displacement2.unwrap_or_else(|| largest_displacement2(&w.position, list.reference()));
        let inp = RefreshInputs {
            list,
            radius: &w.radius,
            images,
            h: self.boundary.periodic().map(|b| *b.h()),
            displacement2: d2,
        };
        w.active
            .refresh_if_needed(&inp, &mut w.springs, &mut w.mirrors);
    }

    /// The body forces of the current state (gravity, background damping), with the dashpot
    /// velocities of the integrator.
    fn body_forces(&self) -> BodyForces<'_> {
        let w = &self.work;
        let (v, om) = if self.separate_dashpots() {
            (&w.damping_velocity, &w.damping_angular_velocity)
        } else {
            (&w.velocity, &w.angular_velocity)
        };
        BodyForces {
            gravity: self.params.gravity,
            damping: self.params.background_damping,
            rotational_damping: self.params.rotational_damping,
            mass: &w.mass,
            velocity: v,
            angular_velocity: om,
        }
    }

    /// Adds the mirror slots (and, `with_body`, the body forces) to the own-pair sums.
    fn complete_forces(&mut self, with_body: bool) {
        let Some(list) = self.neighbors.as_ref() else {
            return;
        };
        let mut force = std::mem::take(&mut self.work.force);
        let mut torque = std::mem::take(&mut self.work.torque);
        {
            let body = self.body_forces();
            let body = (with_body && body.active()).then_some(&body);
            complete(list, &self.work.mirrors, &mut force, &mut torque, body);
        }
        self.work.force = force;
        self.work.torque = torque;
        self.incomplete = false;
    }

    fn add_body_forces(&mut self) {
        let mut force = std::mem::take(&mut self.work.force);
        let mut torque = std::mem::take(&mut self.work.torque);
        {
            let body = self.body_forces();
            if body.active() {
                body.add(&mut force, &mut torque);
            }
        }
        self.work.force = force;
        self.work.torque = torque;
    }

    /// Adds the bonded springs; their dashpots see the predicted velocities when the
    /// integrator predicts them, like the contact dashpots.
    fn add_bonds(&mut self) {
        let predicted = self.separate_dashpots();
        let w = &mut self.work;
        let v = if predicted {
            &w.damping_velocity
        } else {
            &w.velocity
        };
        for b in &self.bonds {
            let (i, j) = (w.rank[b.i as usize] as usize, w.rank[b.j as usize] as usize);
            let mut l = w.position[i] - w.position[j];
            if let Boundary::Periodic(bx) = &self.boundary {
                l += bx.image_offset(bx.minimum_image_shift(&w.position[i], &w.position[j]));
            }
            let f = b.force(&l, &(v[i] - v[j]));
            w.force[i] += f;
            w.force[j] -= f;
        }
    }

    fn instability(&self, worst: f64, finite_sums: bool) -> Error {
        let w = &self.work;
        let mut involved: Vec<usize> = (0..w.len())
            .filter(|&k| !w.force[k].iter().all(|v| v.is_finite()))
            .map(|k| w.ids[k] as usize)
            .collect();
        if let Some(list) = &self.neighbors {
            let images = image_offsets(self.boundary.periodic());
            for k in 0..w.len() {
                for e in list.of(k) {
                    let j = e.j as usize;
                    let mut branch = w.position[k] - w.position[j];
                    if e.image() != ZERO_IMAGE {
                        branch += images[e.image() as usize];
                    }
                    let overlap = w.radius[k] + w.radius[j] - branch.norm();
                    let rmin = w.radius[k].min(w.radius[j]);
                    if overlap > self.params.max_overlap_fraction * rmin || !overlap.is_finite() {
                        involved.push(w.ids[k] as usize);
                        involved.push(w.ids[j] as usize);
                    }
                }
            }
        }
        involved.sort_unstable();
        involved.dedup();
        let suggested_dt = self.stability_limit().map(|l| l.suggested_dt());
        let (reason, suggested_dt) = if finite_sums {
            overlap_reason(
                worst,
                self.params.max_overlap_fraction,
                self.params.dt,
                suggested_dt,
            )
        } else {
            ("a force became non-finite".to_string(), suggested_dt)
        };
        Error::Unstable {
            step: self.step,
            reason,
            particles: involved,
            suggested_dt,
        }
    }

    /// The shortest contact duration among the material pairs present (linear: eq. 3.4 for the
    /// lightest particles; Hertz: eq. 3.9 at twice the largest speed). `None` without contacts.
    pub fn min_contact_time(&self) -> Option<f64> {
        let model = self.model?;
        let p = &self.particles;
        let m = self.table.n_materials();
        let mut lightest = vec![f64::INFINITY; m];
        let mut smallest = vec![f64::INFINITY; m];
        for i in 0..p.len() {
            let a = p.material[i] as usize;
            lightest[a] = lightest[a].min(p.mass[i]);
            smallest[a] = smallest[a].min(p.radius[i]);
        }
        let vmax = self
            .work
            .velocity
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        let mut best = f64::INFINITY;
        for a in 0..m {
            for b in 0..m {
                if !lightest[a].is_finite() || !lightest[b].is_finite() {
                    continue;
                }
                let pp = self.table.get(a as u32, b as u32);
                let m_ij = lightest[a] * lightest[b] / (lightest[a] + lightest[b]);
                let t = match model.normal {
                    NormalModel::Linear => {
                        crate::contact::linear::contact_time(pp.stiffness, pp.damping, m_ij)
                            .unwrap_or(std::f64::consts::PI * (m_ij / pp.stiffness).sqrt())
                    }
                    NormalModel::Hertz => {
                        let (ra, rb) = (smallest[a], smallest[b]);
                        let k_h = pp.stiffness * (4.0 * ra * rb / (ra + rb)).sqrt();
                        let v = (2.0 * vmax).max(1e-300);
                        crate::contact::hertz::contact_time(k_h, m_ij, v)
                    }
                };
                best = best.min(t);
            }
        }
        best.is_finite().then_some(best)
    }

    // ---- stepping ----------------------------------------------------------------------------

    /// The fused completion/kick/drift sweep (`integrate::Sweep`), then the checks of its
    /// report: non-finite positions or forces stop the run, the kinetic energy goes to the
    /// blow-up guard (as the energy of step `kinetic_step`), and the neighbour list is rebuilt
    /// when it may have missed a pair.
    #[allow(clippy::too_many_arguments)]
    fn sweep(
        &mut self,
        pending_kick: Option<f64>,
        kick: f64,
        drift: bool,
        predict: Option<f64>,
        kinetic: KineticAt,
        kinetic_step: u64,
    ) -> Result<Option<f64>> {
        let dt = self.params.dt;
        let map = match &self.boundary {
            Boundary::Periodic(b) if b.is_deforming() && drift => Some(b.step_map(dt)),
            _ => None,
        };
        let body = {
            let b = self.body_forces();
            b.active()
                .then_some((b.gravity, b.damping, b.rotational_damping))
        };
        let predicted = self.predicted();
        let rotation = self.rotation();
        let completing = self.incomplete;
        let w = &mut self.work;
        let mut none: Vec<Vec3> = Vec::new();
        let (mirror_offsets, reference) = match &mut self.neighbors {
            Some(list) => {
                let (offsets, reference) = list.split_reference();
                (Some(offsets), if drift { reference } else { &mut none[..] })
            }
            None => (None, &mut none[..]),
        };
        let sweep = Sweep {
            dt,
            completion: match (completing, mirror_offsets) {
                (true, Some(mirror_offsets)) => Some(Completion {
                    mirror_offsets,
                    mirrors: &w.mirrors,
                    body,
                    mass: &w.mass,
                    predicted,
                }),
                _ => None,
            },
            pending_kick,
            kick,
            drift,
            map,
            rotation,
            predict,
            kinetic,
            vector: self.vector,
        };
        let report = sweep.run(
            SweepArrays {
                position: &mut w.position,
                velocity: &mut w.velocity,
                angular_velocity: &mut w.angular_velocity,
                force: &mut w.force,
                torque: &mut w.torque,
                damping: (&mut w.damping_velocity, &mut w.damping_angular_velocity),
                mass: &w.mass,
                inertia: &w.inertia,
                inv_mass: &w.inv_mass,
                inv_inertia: &w.inv_inertia,
                reference,
            },
            &mut w.chunk_reports,
        );
        self.incomplete = false;
        if !report.forces_finite {
            return Err(
                self.unstable_state(self.step, "a force became non-finite", |p, i| {
                    !(p.force[i].iter().chain(p.torque[i].iter())).all(|c| c.is_finite())
                }),
            );
        }
        if let Some(energy) = report.kinetic {
            self.check_kinetic(energy, kinetic_step)?;
        }
        if !drift {
            return Ok(None);
        }
        self.slip_pending = true;
        if !report.positions_finite {
            // x + v Δt can overflow while the kinetic energy still fits in a float (light
            // particles, a huge Δt), and a non-finite position would pass every later test.
            return Err(
                self.unstable_state(self.step, "a position became non-finite", |p, i| {
                    !p.position[i].iter().all(|c| c.is_finite())
                }),
            );
        }
        if let (Some(m), Boundary::Periodic(b)) = (&map, &mut self.boundary) {
            b.advance(m)?;
        }
        if let Some(list) = &self.neighbors {
            if list.needs_rebuild(report.max_displacement2, &self.boundary) {
                self.rebuild_neighbors()?;
                // The reference is the positions now.
                return Ok(Some(0.0));
            }
        }
        Ok(Some(report.max_displacement2))
    }

    /// An [`Error::Unstable`] at `step` naming (up to 8 of) the particles `bad` picks, after
    /// bringing the caller-order state up to date.
    fn unstable_state(
        &mut self,
        step: u64,
        reason: &str,
        bad: impl Fn(&Particles, usize) -> bool,
    ) -> Error {
        self.sync_out();
        let p = &self.particles;
        Error::Unstable {
            step,
            reason: reason.to_string(),
            particles: (0..p.len()).filter(|&i| bad(p, i)).take(8).collect(),
            suggested_dt: self.stability_limit().map(|l| l.suggested_dt()),
        }
    }

    /// Advances `n` steps in this simulation's thread pool. On [`Error::Unstable`] the state is
    /// the one of the failing step, except for the kinetic-energy guard, which sees a velocity
    /// Verlet step's energy in the sweep that opens the next step (the state is then half a step
    /// further).
    pub fn run(&mut self, n: u64) -> Result<()> {
        let pool = Arc::clone(&self.pool);
        let result = pool.install(|| self.run_steps(n));
        self.sync_out();
        result
    }

    fn run_steps(&mut self, n: u64) -> Result<()> {
        let dt = self.params.dt;
        let h = 0.5 * dt;
        let mut pending = false;
        let result = (|| {
            for s in 0..n {
                let last = s + 1 == n;
                match self.params.integrator {
                    Integrator::VelocityVerlet | Integrator::VelocityVerletPredicted => {
                        let predicted = self.predicted();
                        if !self.forces_valid {
                            if predicted {
                                self.work.damping_velocity.clone_from(&self.work.velocity);
                                self.work
                                    .damping_angular_velocity
                                    .clone_from(&self.work.angular_velocity);
                            }
                            self.compute_forces(Keep::Nothing, true, None)?;
                        }
                        let kinetic = if pending {
                            KineticAt::AfterPendingKick
                        } else {
                            KineticAt::None
                        };
                        let previous = self.step.saturating_sub(1);
                        // The sweep applies the pending kick whatever happens next.
                        let closing = std::mem::take(&mut pending).then_some(h);
                        let moved = self.sweep(
                            closing,
                            h,
                            true,
                            predicted.then_some(h),
                            kinetic,
                            previous,
                        )?;
                        self.compute_forces(Keep::when_last(last), true, moved)?;
                        pending = true;
                    }
                    Integrator::SymplecticEuler => {
                        if !self.forces_valid {
                            self.compute_forces(Keep::Nothing, true, None)?;
                        }
                        self.sweep(None, dt, true, None, KineticAt::AfterKick, self.step)?;
                        self.forces_valid = false;
                    }
                }
                self.step += 1;
                self.time += dt;
            }
            Ok(())
        })();
        if pending {
            // The closing half kick (completing the forces first).
            let done = self.step.saturating_sub(1);
            let closed = self.sweep(None, h, false, None, KineticAt::AfterKick, done);
            return result.and(closed.map(|_| ()));
        }
        if self.incomplete {
            self.complete_forces(self.bonds.is_empty());
        }
        result
    }

    /// Makes `force` and `torque` hold the forces of the current state (for measurements
    /// before the first step). Springs are not advanced twice: this evaluates only when the
    /// stored forces are stale.
    pub fn ensure_forces(&mut self) -> Result<()> {
        if self.forces_valid {
            return Ok(());
        }
        let pool = Arc::clone(&self.pool);
        if self.predicted() {
            self.work.damping_velocity.clone_from(&self.work.velocity);
            self.work
                .damping_angular_velocity
                .clone_from(&self.work.angular_velocity);
        }
        let result = pool.install(|| self.compute_forces(Keep::Contacts, false, None));
        self.sync_out();
        result
    }

    // ---- state -------------------------------------------------------------------------------

    /// The springs in contact, as (i, j, ξ).
    pub fn spring_list(&self) -> Vec<(u32, u32, Vec3)> {
        self.contacts
            .iter()
            .filter(|c| c.spring != Vec3::zeros())
            .map(|c| (c.i, c.j, c.spring))
            .collect()
    }

    /// Everything an exact restart needs.
    pub fn export_state(&self) -> SceneState {
        let p = &self.particles;
        let (reference, reference_h) = match &self.neighbors {
            Some(l) => {
                let mut r = vec![Vec3::zeros(); p.len()];
                self.pool
                    .install(|| self.work.to_user(l.reference(), &mut r));
                (r, l.reference_h())
            }
            None => (Vec::new(), None),
        };
        SceneState {
            position: p.position.clone(),
            velocity: p.velocity.clone(),
            angular_velocity: p.angular_velocity.clone(),
            force: p.force.clone(),
            torque: p.torque.clone(),
            h: self.boundary.periodic().map(|b| *b.h()),
            velocity_gradient: self
                .boundary
                .periodic()
                .map_or(Mat3::zeros(), |b| *b.velocity_gradient()),
            time: self.time,
            step: self.step,
            springs: self.spring_list(),
            neighbor_reference: reference,
            neighbor_reference_h: reference_h,
            contacts: self.contacts.iter().map(|c| (c.i, c.j, c.force)).collect(),
            forces_valid: self.forces_valid,
            slip_pending: self.slip_pending,
        }
    }

    /// Restores a state written by [`Simulation::export_state`] of a simulation built with the
    /// same particles, materials and parameters.
    pub fn import_state(&mut self, s: SceneState) -> Result<()> {
        let n = self.particles.len();
        self.check_vectors("position", &s.position)?;
        self.check_vectors("velocity", &s.velocity)?;
        self.check_vectors("angular_velocity", &s.angular_velocity)?;
        self.check_vectors("force", &s.force)?;
        self.check_vectors("torque", &s.torque)?;
        finite("time", s.time)?;
        for (k, (_, _, xi)) in s.springs.iter().enumerate() {
            if !xi.iter().all(|v| v.is_finite()) {
                return Err(invalid(format!("springs[{k}]"), "must be finite"));
            }
        }
        for (k, (_, _, pf)) in s.contacts.iter().enumerate() {
            let vectors = [pf.force, pf.torque_i, pf.torque_j];
            if !(vectors.iter().all(|v| v.iter().all(|c| c.is_finite()))
                && pf.normal_force.is_finite()
                && pf.overlap.is_finite())
            {
                return Err(invalid(
                    format!("contacts[{k}]"),
                    "must hold finite forces, torques and overlaps",
                ));
            }
        }
        match (&mut self.boundary, s.h) {
            (Boundary::Periodic(b), Some(h)) => {
                b.set_h(h)?;
                b.set_velocity_gradient(s.velocity_gradient)?;
            }
            (Boundary::Open, None) => {}
            _ => return Err(invalid("box", "does not match the scene's boundary")),
        }
        let predicted = self.predicted();
        if let Some(model) = self.model {
            // Rebuild from the reference exactly as the original build saw it.
            if s.neighbor_reference.len() != n {
                return Err(invalid(
                    "neighbor_reference",
                    format!("has length {}, expected {n}", s.neighbor_reference.len()),
                ));
            }
            // A non-finite reference would never trigger a rebuild: contacts would be missed.
            self.check_vectors("neighbor_reference", &s.neighbor_reference)?;
            if s.neighbor_reference_h
                .is_some_and(|h| h.iter().any(|v| !v.is_finite()))
            {
                return Err(invalid("neighbor_reference_box", "must be finite"));
            }
            let mut work = Workspace::new(&self.particles, predicted);
            work.position = s.neighbor_reference.clone();
            let pool = Arc::clone(&self.pool);
            let (list, work) = pool.install(|| -> Result<(NeighborList, Workspace)> {
                let order = spatial_order(
                    &work.position,
                    &work.radius,
                    &work.ids,
                    &self.boundary,
                    self.params.skin,
                )?;
                work.permute(&order.source);
                let mut list = NeighborList::new(self.params.skin);
                list.build(
                    &order,
                    &work.position,
                    &work.radius,
                    &work.ids,
                    &self.boundary,
                );
                Ok((list, work))
            })?;
            let mut list = list;
            let mut work = work;
            list.restore_reference_h(s.neighbor_reference_h);
            let entry = |field: String, i: u32, j: u32| -> Result<usize> {
                let missing = || {
                    invalid(
                        field.clone(),
                        format!("pair ({i}, {j}) is not a neighbour pair of this state"),
                    )
                };
                if i as usize >= n || j as usize >= n || i >= j {
                    return Err(missing());
                }
                list.find(i, j, &work.rank, &work.ids).ok_or_else(missing)
            };
            if model.has_friction() {
                work.springs = vec![Vec3::zeros(); list.entries().len()];
                for (k, (i, j, xi)) in s.springs.iter().enumerate() {
                    let a = entry(format!("springs[{k}]"), *i, *j)?;
                    work.springs[a] = *xi;
                }
            }
            work.mirrors.resize(&list, model.has_friction());
            let mut contacts = Vec::with_capacity(s.contacts.len());
            for (k, (i, j, pf)) in s.contacts.iter().enumerate() {
                let a = entry(format!("contacts[{k}]"), *i, *j)?;
                contacts.push(ContactRecord {
                    i: *i,
                    j: *j,
                    image: list.entries()[a].image(),
                    force: *pf,
                    spring: work.springs.get(a).copied().unwrap_or_else(Vec3::zeros),
                });
            }
            contacts.sort_unstable_by_key(|c| (c.i, c.j));
            work.position = work.to_internal(&s.position);
            self.neighbors = Some(list);
            self.contacts = contacts;
            self.work = work;
            self.replay = None;
        } else {
            self.work = Workspace::new(&self.particles, predicted);
            self.work.position = s.position.clone();
        }
        let w = &mut self.work;
        w.velocity = w.to_internal(&s.velocity);
        w.angular_velocity = w.to_internal(&s.angular_velocity);
        w.force = w.to_internal(&s.force);
        w.torque = w.to_internal(&s.torque);
        self.time = s.time;
        self.step = s.step;
        self.forces_valid = s.forces_valid;
        self.slip_pending = s.slip_pending;
        self.incomplete = false;
        self.kinetic_guard.reset();
        self.sync_out();
        Ok(())
    }
}

/// What a force evaluation keeps besides the forces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Keep {
    Nothing,
    /// The touching pairs (`Simulation::contacts`), for measurements.
    Contacts,
    /// Only Σ |f| and the number of the touching pairs (`Simulation::contact_sum`), which the
    /// pass adds as it goes: the minimiser's criterion at every iteration.
    ContactSum,
}

impl Keep {
    /// The step loop records the last step of a run.
    fn when_last(last: bool) -> Keep {
        if last {
            Keep::Contacts
        } else {
            Keep::Nothing
        }
    }
}

/// How to repeat an evaluation (`Simulation::record_last_evaluation`); the springs it started
/// from are in `Workspace::springs_before`.
#[derive(Debug, Clone, Copy)]
struct Replay {
    elastic: bool,
    /// `slip_pending` before it.
    slip: bool,
}

/// Where a force pass writes.
struct Outputs<'a> {
    springs: &'a mut [Vec3],
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    mirrors: &'a mut Mirrors,
    /// Where the touching pairs go, on a recording evaluation.
    records: Option<&'a mut Vec<ContactRecord>>,
    results: &'a mut BlockResults,
    active: &'a ActiveEntries,
    prefetch: Prefetch,
    vector: VectorUnit,
}

/// max_k |x_k − r_k|², the largest squared displacement from the neighbour reference `r`, in
/// the caller's pool: the sweep's [`integrate::largest_displacement2`] piece by piece.
fn largest_displacement2(x: &[Vec3], r: &[Vec3]) -> f64 {
    x.par_chunks(SYNC_PIECE)
        .zip(r.par_chunks(SYNC_PIECE))
        .map(|(x, r)| integrate::largest_displacement2(x, r))
        .reduce(|| 0.0, f64::max)
}

fn dispatch_t<N: NormalLaw, const P: bool>(
    model: ContactModel,
    inp: &ForceInputs<'_>,
    list: &NeighborList,
    o: Outputs<'_>,
) -> PassSummary {
    let (s, f, t, m, r, b, a, p, v) = (
        o.springs, o.force, o.torque, o.mirrors, o.records, o.results, o.active, o.prefetch,
        o.vector,
    );
    match model.tangential {
        TangentialModel::Frictionless => {
            pair_pass::<N, Frictionless, P>(inp, list, s, f, t, m, r, b, a, p, v)
        }
        TangentialModel::Linear => {
            pair_pass::<N, LinearTangential, P>(inp, list, s, f, t, m, r, b, a, p, v)
        }
        TangentialModel::Mindlin => {
            pair_pass::<N, MindlinTangential, P>(inp, list, s, f, t, m, r, b, a, p, v)
        }
    }
}
