//! Evaluating pairs side by side must not change a bit of what the engine computes.
//!
//! Within a run the force pass evaluates a block's pairs several at a time (`forces::lanes`);
//! at the last step of a run, which records every contact, it evaluates them one by one. Both
//! perform the same IEEE operations on each pair and add the results in the same order, so a
//! scene run for 300 steps at once and the same scene run one step at a time (every step then
//! the last of its run) must agree bit for bit. The scene is the random, frictional, damped,
//! sheared one of `thread_count_parity.rs` with two materials, in which contacts form, slide and
//! open; it is run for the linear law (both Verlet variants, the predicted one being the only
//! user of the dashpot velocities), for Hertz–Mindlin with the clamped normal force, and for
//! both laws without friction; and, with Hertz–Mindlin, in a scene of 10648 spheres, whose
//! blocks are larger than the smallest (`neighbor::block_size`). The overlap guard, which
//! reads each pass's largest relative overlap, must stop a compressed scene at the same step
//! both ways.
//!
//! Whether the pass prefetches partners is chosen by timing it (`graindem::tune`), so it may
//! differ from one run to the next; a prefetch only hints the cache, so a run pinned to either
//! choice must give the same bits too. So must the versions of the lane kernel and of the
//! integrator sweep compiled for each vector unit (baseline, AVX2, AVX-512), of which a
//! simulation runs the widest its processor has: each is pinned in turn, up to that widest.

mod common;

use common::{assert_same_bits, lattice_scene, HERTZ_MINDLIN, LINEAR_FRICTIONAL};
use graindem::contact::{
    Attraction, ContactModel, NormalModel, PairParams, PairTable, TangentialModel,
};
use graindem::cpu::VectorUnit;
use graindem::forces::Prefetch;
use graindem::integrate::Integrator;
use graindem::neighbor::{block_size, MIN_BLOCK};
use graindem::{Mat3, Simulation, StepParams, Vec3};

const STEPS: u64 = 300;

/// The scene under `normal`, with its own tangential law or, `frictional` false, none.
fn scene(normal: NormalModel, frictional: bool, integrator: Integrator) -> Simulation {
    scene_of(10, normal, frictional, integrator)
}

/// [`scene`] with `side`³ spheres.
fn scene_of(
    side: usize,
    normal: NormalModel,
    frictional: bool,
    integrator: Integrator,
) -> Simulation {
    guarded_scene(
        side,
        normal,
        frictional,
        integrator,
        StepParams::default().max_overlap_fraction,
    )
}

/// [`scene_of`] whose runs stop once an overlap exceeds `max_overlap_fraction` of a radius.
fn guarded_scene(
    side: usize,
    normal: NormalModel,
    frictional: bool,
    integrator: Integrator,
    max_overlap_fraction: f64,
) -> Simulation {
    let (mut init, boundary) = lattice_scene(77, side, 1.9, 0.05, (0.85, 1.05), 2000.0, 0.03, 0.03);
    for (k, m) in init.material.iter_mut().enumerate() {
        *m = (k % 3 == 0) as u32;
    }
    let (base, tangential, attraction) = match normal {
        NormalModel::Linear => (
            LINEAR_FRICTIONAL,
            TangentialModel::Linear,
            Attraction::Allowed,
        ),
        NormalModel::Hertz => (HERTZ_MINDLIN, TangentialModel::Mindlin, Attraction::Clamped),
    };
    let tangential = if frictional {
        tangential
    } else {
        TangentialModel::Frictionless
    };
    // A softer, less frictional second material, and the pair of one of each between them.
    let scaled = |k: f64, mu_s: f64, mu_d: f64| PairParams {
        stiffness: base.stiffness * k,
        tangential_stiffness: base.tangential_stiffness * k,
        friction_static: mu_s,
        friction_dynamic: mu_d,
        ..base
    };
    let (soft, mixed) = (scaled(0.3, 0.2, 0.15), scaled(0.5, 0.25, 0.2));
    let table = PairTable::new(2, vec![base, mixed, mixed, soft]).expect("valid table");
    let step = StepParams {
        dt: 0.01,
        integrator,
        background_damping: 100.0,
        skin: 0.1,
        threads: 2,
        max_overlap_fraction,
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

/// (law, friction, integrator) of every case.
const CASES: [(NormalModel, bool, Integrator); 5] = [
    (NormalModel::Linear, true, Integrator::VelocityVerlet),
    (
        NormalModel::Linear,
        true,
        Integrator::VelocityVerletPredicted,
    ),
    (NormalModel::Hertz, true, Integrator::VelocityVerlet),
    (NormalModel::Linear, false, Integrator::VelocityVerlet),
    (
        NormalModel::Hertz,
        false,
        Integrator::VelocityVerletPredicted,
    ),
];

#[test]
fn a_run_and_its_steps_one_by_one_give_identical_bits() {
    for (normal, frictional, integrator) in CASES {
        let what = format!("{normal:?}, friction {frictional}, {integrator:?}");
        let mut at_once = scene(normal, frictional, integrator);
        at_once.run(STEPS).expect("run");
        let mut one_by_one = scene(normal, frictional, integrator);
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
        assert_same_bits(&a, &b, &what);
    }
}

#[test]
fn with_blocks_larger_than_the_smallest_a_run_and_its_steps_one_by_one_give_identical_bits() {
    let (side, steps) = (22, 60);
    let n = side * side * side;
    assert!(block_size(n) > MIN_BLOCK);
    let case = (NormalModel::Hertz, true, Integrator::VelocityVerlet);
    let mut at_once = scene_of(side, case.0, case.1, case.2);
    at_once.run(steps).expect("run");
    let mut one_by_one = scene_of(side, case.0, case.1, case.2);
    for _ in 0..steps {
        one_by_one.run(1).expect("step");
    }
    let (a, b) = (at_once.export_state(), one_by_one.export_state());
    assert!(a.contacts.len() > n, "only {} contacts", a.contacts.len());
    assert_same_bits(&a, &b, "10648 spheres");
}

#[test]
fn prefetching_partners_or_not_gives_identical_bits() {
    for (normal, frictional, integrator) in CASES {
        let what = format!("{normal:?}, friction {frictional}, {integrator:?}");
        let states = Prefetch::ALL.map(|p| {
            let mut sim = scene(normal, frictional, integrator);
            sim.pin_prefetch(p);
            sim.run(STEPS).expect("run");
            assert_eq!(sim.prefetch(), p, "{what}: the pin did not hold");
            sim.export_state()
        });
        assert!(states[0].contacts.len() > 500, "{what}: too few contacts");
        assert_same_bits(&states[0], &states[1], &what);
    }
}

#[test]
fn every_vector_unit_gives_identical_bits() {
    let units: Vec<VectorUnit> = VectorUnit::ALL
        .into_iter()
        .filter(|&u| u <= VectorUnit::detect())
        .collect();
    for (normal, frictional, integrator) in CASES {
        let states: Vec<_> = units
            .iter()
            .map(|&u| {
                let mut sim = scene(normal, frictional, integrator);
                sim.pin_vector_unit(u);
                assert_eq!(sim.vector_unit(), u, "the pin did not hold");
                sim.run(STEPS).expect("run");
                (u, sim.export_state())
            })
            .collect();
        let (first, reference) = &states[0];
        assert!(reference.contacts.len() > 500, "too few contacts");
        for (u, state) in &states[1..] {
            let what = format!(
                "{normal:?}, friction {frictional}, {integrator:?}: {u:?} against {first:?}"
            );
            assert_same_bits(reference, state, &what);
        }
    }
}

/// The overlap guard sees the same largest overlap whichever way the pairs are evaluated (the
/// lane pass takes it relative to the smaller radius, the one-by-one pass as the larger of the
/// reciprocal radii): a compressed scene stops at the same step with the same report.
#[test]
fn the_overlap_guard_stops_a_run_and_its_steps_one_by_one_alike() {
    let compressed = |limit: f64| {
        let mut sim = guarded_scene(
            10,
            NormalModel::Hertz,
            true,
            Integrator::VelocityVerlet,
            limit,
        );
        sim.set_velocity_gradient(Mat3::from_diagonal(&Vec3::repeat(-3e-2)))
            .expect("gradient");
        sim
    };
    for limit in [0.26, 0.3, 0.35] {
        let at_once = compressed(limit)
            .run(STEPS)
            .expect_err("the guard stops the run");
        let mut sim = compressed(limit);
        let one_by_one = (0..STEPS)
            .find_map(|_| sim.run(1).err())
            .expect("the guard stops a step");
        let graindem::Error::Unstable { step, .. } = &at_once else {
            panic!("limit {limit}: {at_once}");
        };
        assert!(
            *step > 10,
            "limit {limit}: stopped at step {step}, before the scene was compressed"
        );
        assert_eq!(at_once, one_by_one, "limit {limit}");
    }
}
