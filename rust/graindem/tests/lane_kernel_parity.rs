//! Evaluating pairs side by side must not change a bit of what the engine computes.
//!
//! Within a run the force pass evaluates a block's pairs several at a time (`forces::lanes`);
//! at the last step of a run, which records every contact, it evaluates them one by one. Both
//! perform the same IEEE operations on each pair and add the results in the same order, so a
//! scene run for 300 steps at once and the same scene run one step at a time (every step then
//! the last of its run) must agree bit for bit. The scene is the random, frictional, damped,
//! sheared one of `thread_count_parity.rs` with two materials, in which contacts form, slide and
//! open; it is run for the linear law (both Verlet variants, the predicted one being the only
//! user of the dashpot velocities) and for Hertz–Mindlin with the clamped normal force.

mod common;

use common::lattice_scene;
use graindem::contact::{
    Attraction, ContactModel, NormalModel, PairParams, PairTable, TangentialModel,
};
use graindem::integrate::Integrator;
use graindem::{Mat3, SceneState, Simulation, StepParams, Vec3};

const STEPS: u64 = 300;

fn scene(normal: NormalModel, integrator: Integrator) -> Simulation {
    let (mut init, boundary) = lattice_scene(77, 10, 1.9, 0.05, (0.85, 1.05), 2000.0, 0.03, 0.03);
    for (k, m) in init.material.iter_mut().enumerate() {
        *m = (k % 3 == 0) as u32;
    }
    let (base, tangential, attraction) = match normal {
        NormalModel::Linear => (
            PairParams {
                stiffness: 1e5,
                damping: 1e3,
                tangential_stiffness: 2e4,
                tangential_damping: 200.0,
                friction_static: 0.5,
                friction_dynamic: 0.4,
            },
            TangentialModel::Linear,
            Attraction::Allowed,
        ),
        NormalModel::Hertz => (
            PairParams {
                stiffness: 2.4167e4,
                damping: 7000.0,
                tangential_stiffness: 8.0 * 8.06e3,
                tangential_damping: 1400.0,
                friction_static: 0.3,
                friction_dynamic: 0.3,
            },
            TangentialModel::Mindlin,
            Attraction::Clamped,
        ),
    };
    // A softer, less frictional second material.
    let soft = PairParams {
        stiffness: base.stiffness * 0.3,
        tangential_stiffness: base.tangential_stiffness * 0.3,
        friction_static: 0.2,
        friction_dynamic: 0.15,
        ..base
    };
    let mixed = PairParams {
        stiffness: base.stiffness * 0.5,
        tangential_stiffness: base.tangential_stiffness * 0.5,
        friction_static: 0.25,
        friction_dynamic: 0.2,
        ..base
    };
    let table = PairTable::new(2, vec![base, mixed, mixed, soft]).expect("valid table");
    let step = StepParams {
        dt: 0.01,
        integrator,
        background_damping: 100.0,
        skin: 0.1,
        threads: 2,
        ..StepParams::default()
    };
    let model = ContactModel {
        normal,
        tangential,
        attraction,
    };
    let mut sim =
        Simulation::new(init, boundary, table, Some(model), Vec::new(), step).expect("valid scene");
    let mut l = Mat3::from_diagonal(&Vec3::new(-2e-4, 1e-4, 1e-4));
    l[(0, 1)] = 3e-4;
    sim.set_velocity_gradient(l).expect("gradient");
    sim
}

fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|x| [x[0].to_bits(), x[1].to_bits(), x[2].to_bits()])
        .collect()
}

fn springs(s: &SceneState) -> Vec<(u32, u32, [u64; 3])> {
    s.springs
        .iter()
        .map(|(i, j, x)| (*i, *j, bits(&[*x])[0]))
        .collect()
}

#[test]
fn a_run_and_its_steps_one_by_one_give_identical_bits() {
    let cases = [
        (NormalModel::Linear, Integrator::VelocityVerlet),
        (NormalModel::Linear, Integrator::VelocityVerletPredicted),
        (NormalModel::Hertz, Integrator::VelocityVerlet),
    ];
    for (normal, integrator) in cases {
        let what = format!("{normal:?}, {integrator:?}");
        let mut at_once = scene(normal, integrator);
        at_once.run(STEPS).expect("run");
        let mut one_by_one = scene(normal, integrator);
        for _ in 0..STEPS {
            one_by_one.run(1).expect("step");
        }
        let (a, b) = (at_once.export_state(), one_by_one.export_state());
        assert!(
            a.contacts.len() > 500,
            "{what}: only {} contacts",
            a.contacts.len()
        );
        assert!(
            at_once.neighbor_builds() > 2,
            "{what}: the list was never rebuilt"
        );
        assert_eq!(bits(&a.position), bits(&b.position), "{what}: positions");
        assert_eq!(bits(&a.velocity), bits(&b.velocity), "{what}: velocities");
        assert_eq!(
            bits(&a.angular_velocity),
            bits(&b.angular_velocity),
            "{what}: angular velocities"
        );
        assert_eq!(bits(&a.force), bits(&b.force), "{what}: forces");
        assert_eq!(bits(&a.torque), bits(&b.torque), "{what}: torques");
        assert_eq!(springs(&a), springs(&b), "{what}: springs");
    }
}
