//! Parallelism must not change what the engine computes, only who computes it.
//!
//! Every pair is evaluated once, in fixed blocks of the spatially sorted order, and every
//! particle sums its contributions in an order fixed by the neighbour list (its block's pairs in
//! list order, then its mirror slots by partner id), so the floating-point operations — and
//! hence the bits — are the same for any number of rayon threads. This runs a random,
//! frictional, damped, sheared periodic scene of 1000 spheres (two blocks) for 500 steps in
//! pools of 1, 2 and 3 threads and
//! compares positions, velocities, angular velocities, forces, torques and tangential springs
//! bit for bit, for the linear law (both Verlet variants) and for Hertz with Mindlin friction;
//! and a scene of 10648 spheres, whose blocks are larger than the smallest
//! (`neighbor::block_size`), on one and two threads.

mod common;

use common::{assert_same_bits, lattice_scene, single_material, HERTZ_MINDLIN, LINEAR_FRICTIONAL};
use graindem::contact::{Attraction, ContactModel, NormalModel, TangentialModel};
use graindem::integrate::Integrator;
use graindem::neighbor::{block_size, MIN_BLOCK};
use graindem::{Mat3, Simulation, StepParams, Vec3};

/// One configuration of the scene.
#[derive(Debug, Clone, Copy)]
struct Case {
    normal: NormalModel,
    tangential: TangentialModel,
    integrator: Integrator,
}

/// Builds the scene of `side`³ spheres (Table 5.1 or 5.2 parameters in engine units) and runs
/// it for `steps` steps.
fn run(case: Case, threads: usize, side: usize, steps: u64) -> Simulation {
    // Radii in [0.85, 1.05] on a lattice of spacing 1.9 (initial overlaps up to 0.2), velocities
    // up to 0.02 and spins up to 0.02: contacts form, slide and open, and the neighbour list is
    // rebuilt many times.
    let (init, boundary) = lattice_scene(2024, side, 1.9, 0.05, (0.85, 1.05), 2000.0, 0.02, 0.02);
    let params = match case.normal {
        NormalModel::Linear => LINEAR_FRICTIONAL,
        NormalModel::Hertz => HERTZ_MINDLIN,
    };
    let step = StepParams {
        dt: 0.01,
        integrator: case.integrator,
        background_damping: 100.0,
        skin: 0.1,
        threads,
        ..StepParams::default()
    };
    let model = ContactModel {
        normal: case.normal,
        tangential: case.tangential,
        attraction: Attraction::Allowed,
    };
    let mut sim = single_material(init, boundary, params, model, step);
    let mut l = Mat3::from_diagonal(&Vec3::new(-2e-4, 1e-4, 1e-4));
    l[(0, 1)] = 3e-4;
    sim.set_velocity_gradient(l).expect("gradient");
    sim.run(steps).expect("run");
    sim
}

#[test]
fn one_two_and_three_threads_give_identical_bits() {
    let cases = [
        Case {
            normal: NormalModel::Linear,
            tangential: TangentialModel::Linear,
            integrator: Integrator::VelocityVerlet,
        },
        Case {
            normal: NormalModel::Linear,
            tangential: TangentialModel::Linear,
            integrator: Integrator::VelocityVerletPredicted,
        },
        Case {
            normal: NormalModel::Hertz,
            tangential: TangentialModel::Mindlin,
            integrator: Integrator::VelocityVerlet,
        },
    ];
    for case in cases {
        let reference = run(case, 1, 10, 500);
        let s = reference.export_state();
        assert!(
            reference.neighbor_builds() > 2,
            "{case:?}: the list was never rebuilt"
        );
        assert!(
            s.contacts.len() > 500,
            "{case:?}: only {} contacts",
            s.contacts.len()
        );
        assert!(!s.springs.is_empty(), "{case:?}: no tangential spring");
        for threads in [2, 3] {
            let other = run(case, threads, 10, 500).export_state();
            assert_same_bits(&s, &other, &format!("{case:?}, {threads} threads"));
        }
    }
}

#[test]
fn blocks_larger_than_the_smallest_give_identical_bits_on_one_and_two_threads() {
    let side = 22;
    let n = side * side * side;
    assert!(block_size(n) > MIN_BLOCK && n.div_ceil(block_size(n)) > 2);
    let case = Case {
        normal: NormalModel::Hertz,
        tangential: TangentialModel::Mindlin,
        integrator: Integrator::VelocityVerlet,
    };
    let reference = run(case, 1, side, 150);
    let s = reference.export_state();
    assert!(
        reference.neighbor_builds() > 1,
        "the list was never rebuilt"
    );
    assert!(s.contacts.len() > n, "only {} contacts", s.contacts.len());
    let other = run(case, 2, side, 150).export_state();
    assert_same_bits(&s, &other, "10648 spheres, 2 threads");
}
