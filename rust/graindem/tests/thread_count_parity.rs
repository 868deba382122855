//! Parallelism must not change what the engine computes, only who computes it.
//!
//! Every pair is evaluated once, in fixed blocks of the spatially sorted order, and every
//! particle sums its contributions in an order fixed by the neighbour list (its block's pairs in
//! list order, then its mirror slots by partner id), so the floating-point operations — and
//! hence the bits — are the same for any number of rayon threads. This runs a random,
//! frictional, damped, sheared periodic scene of 1000 spheres (two blocks) for 500 steps in
//! pools of 1, 2 and 3 threads and
//! compares positions, velocities, angular velocities, forces, torques and tangential springs
//! bit for bit, for the linear law (both Verlet variants) and for Hertz with Mindlin friction.

mod common;

use common::{lattice_scene, single_material};
use graindem::contact::{Attraction, ContactModel, NormalModel, PairParams, TangentialModel};
use graindem::integrate::Integrator;
use graindem::{Mat3, Simulation, StepParams, Vec3};

/// One configuration of the scene.
#[derive(Debug, Clone, Copy)]
struct Case {
    normal: NormalModel,
    tangential: TangentialModel,
    integrator: Integrator,
}

/// Builds the scene (Table 5.1 or 5.2 parameters in engine units) and runs it.
fn run(case: Case, threads: usize) -> Simulation {
    // 10³ spheres, radii in [0.85, 1.05] on a lattice of spacing 1.9 (initial overlaps up to 0.2),
    // velocities up to 0.02 and spins up to 0.02: contacts form, slide and open, and the
    // neighbour list is rebuilt many times.
    let (init, boundary) = lattice_scene(2024, 10, 1.9, 0.05, (0.85, 1.05), 2000.0, 0.02, 0.02);
    let params = match case.normal {
        NormalModel::Linear => PairParams {
            stiffness: 1e5,
            damping: 1e3,
            tangential_stiffness: 2e4,
            tangential_damping: 200.0,
            friction_static: 0.5,
            friction_dynamic: 0.4,
        },
        NormalModel::Hertz => PairParams {
            stiffness: 2.4167e4,
            damping: 7000.0,
            // Mindlin factor kt = 8 G*, G* = G/(2(2 − ν)) = 8.06e3 for the 29 GPa glass
            tangential_stiffness: 8.0 * 8.06e3,
            tangential_damping: 1400.0,
            friction_static: 0.3,
            friction_dynamic: 0.3,
        },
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
    sim.run(500).expect("run");
    sim
}

fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|x| [x[0].to_bits(), x[1].to_bits(), x[2].to_bits()])
        .collect()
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
        let reference = run(case, 1);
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
            let other = run(case, threads).export_state();
            let what = format!("{case:?}, {threads} threads");
            assert_eq!(
                bits(&s.position),
                bits(&other.position),
                "{what}: positions"
            );
            assert_eq!(
                bits(&s.velocity),
                bits(&other.velocity),
                "{what}: velocities"
            );
            assert_eq!(
                bits(&s.angular_velocity),
                bits(&other.angular_velocity),
                "{what}: angular velocities"
            );
            assert_eq!(bits(&s.force), bits(&other.force), "{what}: forces");
            assert_eq!(bits(&s.torque), bits(&other.torque), "{what}: torques");
            let springs = |st: &graindem::SceneState| -> Vec<(u32, u32, [u64; 3])> {
                st.springs
                    .iter()
                    .map(|(i, j, x)| (*i, *j, bits(&[*x])[0]))
                    .collect()
            };
            assert_eq!(springs(&s), springs(&other), "{what}: springs");
        }
    }
}
