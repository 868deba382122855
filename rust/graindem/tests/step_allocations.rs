//! A step allocates nothing.
//!
//! Every buffer a step writes is sized when the scene is built or the neighbour list rebuilt,
//! so a run's allocations (its fixed cost: the contact records of its last step, the copy back
//! to the caller's order) must not grow with its number of steps. A counting global allocator
//! counts them, on every thread, in a run of 10 and one of 400 steps of the same scene, between
//! which the list is not rebuilt; the two counts must be equal.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use common::{lattice_scene, HERTZ_MINDLIN};
use graindem::contact::{Attraction, ContactModel, NormalModel, PairTable, TangentialModel};
use graindem::integrate::Integrator;
use graindem::{Simulation, StepParams};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `sim.run(steps)`.
fn allocations(sim: &mut Simulation, steps: u64) -> u64 {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    sim.run(steps).expect("stable run");
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn a_run_allocates_the_same_whatever_its_length() {
    let cases = [
        (TangentialModel::Mindlin, Integrator::VelocityVerlet, 1),
        (TangentialModel::Mindlin, Integrator::VelocityVerlet, 2),
        (
            TangentialModel::Frictionless,
            Integrator::VelocityVerletPredicted,
            2,
        ),
    ];
    for (tangential, integrator, threads) in cases {
        // 1728 spheres: four pair-pass blocks, so that two threads share the pass.
        let (init, boundary) = lattice_scene(5, 12, 1.9, 0.05, (0.93, 0.97), 2000.0, 1e-4, 1e-4);
        let table = PairTable::new(1, vec![HERTZ_MINDLIN]).expect("valid table");
        let model = ContactModel {
            normal: NormalModel::Hertz,
            tangential,
            attraction: Attraction::Clamped,
        };
        let step = StepParams {
            dt: 0.01,
            integrator,
            background_damping: 100.0,
            skin: 0.5,
            threads,
            ..StepParams::default()
        };
        let mut sim = Simulation::new(init, boundary, table, Some(model), Vec::new(), step)
            .expect("valid scene");
        // Two runs first: the first run after the set-up still grows one buffer.
        sim.run(20).expect("warm-up");
        sim.run(10).expect("warm-up");
        let builds = sim.neighbor_builds();
        let short = allocations(&mut sim, 10);
        let long = allocations(&mut sim, 400);
        eprintln!(
            "{threads}: short {short} long {long} builds {} {}",
            builds,
            sim.neighbor_builds()
        );
        assert_eq!(sim.neighbor_builds(), builds, "the list was rebuilt");
        assert_eq!(long, short, "{tangential:?}, {integrator:?}, {threads} thread(s): allocations of runs of 10 and 400 steps");
    }
}
