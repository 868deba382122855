//! # graindem
//!
//! A discrete element engine for dense packings of spheres, after the thesis "The effective
//! elastic stiffness of glass–rubber granular mixtures" (Padova 2016), whose section numbers the
//! doc comments cite.
//!
//! What one step does (velocity Verlet; see [`integrate`] for the others):
//!
//! ```text
//! kick ½:  v += ½Δt F/m,  ω += ½Δt T/I          (ω only when the contact law has friction)
//! drift:   x ← (I + LΔt) x + Δt v,  h ← (I + LΔt) h     (L: velocity gradient of the box)
//! rebuild: if the neighbour list may have missed a pair, wrap positions and rebuild it
//! forces:  every candidate pair → geometry → normal law → tangential spring, in parallel;
//!          per-particle sums in fixed order; bonds; gravity; background damping −γ_b v
//! kick ½:  v += ½Δt F/m,  ω += ½Δt T/I
//! ```
//!
//! A change of the velocity gradient or of any state takes effect at the next drift.
//!
//! Units: the engine has none of its own; any consistent set works. The Python layer converts SI
//! with the thesis's chapter 4 scaling (mm, µg, µs).

pub mod bonds;
pub mod contact;
pub mod cpu;
pub mod error;
pub mod fire;
pub mod forces;
pub mod guard;
pub mod integrate;
pub mod math;
pub mod measure;
pub mod neighbor;
pub mod particles;
pub mod periodic_box;
pub mod placement;
pub mod rattlers;
pub mod reduce;
mod region;
pub mod response;
pub mod simulation;
pub mod tune;
pub mod workers;
mod workspace;

pub use error::{Error, Result};
pub use math::{Mat3, Real, Vec3};
pub use simulation::{SceneState, Simulation, StepParams};
