//! The core never panics on user input: every constructor validates and returns
//! `Error::InvalidInput` whose `field` names the offending value (with its index where it has
//! one). Each case below breaks one value of an otherwise valid two-sphere scene.

use graindem::bonds::Bond;
use graindem::contact::{
    Attraction, ContactModel, NormalModel, PairParams, PairTable, TangentialModel,
};
use graindem::integrate::Integrator;
use graindem::particles::{Particles, ParticlesInit};
use graindem::periodic_box::{Boundary, PeriodicBox};
use graindem::{Error, Mat3, Simulation, StepParams, Vec3};

fn particles() -> ParticlesInit {
    ParticlesInit {
        position: vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(2.5, 0.0, 0.0)],
        velocity: vec![Vec3::zeros(); 2],
        angular_velocity: vec![Vec3::zeros(); 2],
        radius: vec![1.0, 1.0],
        mass: vec![1.0, 1.0],
        material: vec![0, 0],
        fixed: vec![false, false],
    }
}

fn pair() -> PairParams {
    PairParams {
        stiffness: 1e5,
        damping: 10.0,
        tangential_stiffness: 2e4,
        tangential_damping: 1.0,
        friction_static: 0.5,
        friction_dynamic: 0.5,
    }
}

fn model() -> Option<ContactModel> {
    Some(ContactModel {
        normal: NormalModel::Linear,
        tangential: TangentialModel::Linear,
        attraction: Attraction::Allowed,
    })
}

fn step() -> StepParams {
    StepParams {
        dt: 0.01,
        threads: 1,
        ..StepParams::default()
    }
}

fn build(
    init: ParticlesInit,
    boundary: Boundary,
    p: PairParams,
    bonds: Vec<Bond>,
    s: StepParams,
) -> graindem::Result<Simulation> {
    let table = PairTable::single(p)?;
    Simulation::new(init, boundary, table, model(), bonds, s)
}

/// The `field` of an `InvalidInput` error; fails on success or on any other error.
fn field<T>(r: graindem::Result<T>) -> String {
    match r {
        Err(Error::InvalidInput { field, reason }) => {
            assert!(!reason.is_empty(), "{field}: empty reason");
            field
        }
        Err(e) => panic!("expected InvalidInput, got {e}"),
        Ok(_) => panic!("expected InvalidInput, the input was accepted"),
    }
}

fn with_particles(f: impl FnOnce(&mut ParticlesInit)) -> String {
    let mut init = particles();
    f(&mut init);
    field(build(init, Boundary::Open, pair(), Vec::new(), step()))
}

fn with_pair(f: impl FnOnce(&mut PairParams)) -> String {
    let mut p = pair();
    f(&mut p);
    field(build(particles(), Boundary::Open, p, Vec::new(), step()))
}

fn with_step(f: impl FnOnce(&mut StepParams)) -> String {
    let mut s = step();
    f(&mut s);
    field(build(particles(), Boundary::Open, pair(), Vec::new(), s))
}

#[test]
fn the_valid_scene_is_accepted() {
    assert!(build(particles(), Boundary::Open, pair(), Vec::new(), step()).is_ok());
}

#[test]
fn bad_particles_name_the_field_and_index() {
    assert_eq!(with_particles(|p| p.radius[1] = 0.0), "radius[1]");
    assert_eq!(with_particles(|p| p.radius[0] = -1.0), "radius[0]");
    assert_eq!(with_particles(|p| p.radius[0] = f64::NAN), "radius[0]");
    assert_eq!(with_particles(|p| p.radius[1] = f64::INFINITY), "radius[1]");
    assert_eq!(with_particles(|p| p.mass[1] = 0.0), "mass[1]");
    assert_eq!(with_particles(|p| p.mass[0] = -2.0), "mass[0]");
    assert_eq!(
        with_particles(|p| p.position[1][2] = f64::NAN),
        "position[1][2]"
    );
    assert_eq!(
        with_particles(|p| p.velocity[0][0] = f64::INFINITY),
        "velocity[0][0]"
    );
    assert_eq!(
        with_particles(|p| p.angular_velocity[1][1] = f64::NEG_INFINITY),
        "angular_velocity[1][1]"
    );
    assert_eq!(with_particles(|p| p.material[1] = 1), "material[1]");
    assert_eq!(
        with_particles(|p| p.mass.pop().map(drop).unwrap_or(())),
        "mass"
    );
    assert_eq!(
        with_particles(|p| p.position.push(Vec3::zeros())),
        "position"
    );
    assert_eq!(with_particles(|p| p.fixed.clear()), "fixed");
    assert_eq!(
        with_particles(|p| *p = ParticlesInit::default()),
        "radius",
        "an empty scene"
    );
    assert_eq!(field(Particles::new(particles(), 0)), "material[0]");
}

#[test]
fn bad_contact_parameters_name_the_field() {
    assert_eq!(with_pair(|p| p.stiffness = 0.0), "stiffness[0][0]");
    assert_eq!(with_pair(|p| p.stiffness = f64::NAN), "stiffness[0][0]");
    assert_eq!(with_pair(|p| p.damping = -1.0), "damping[0][0]");
    assert_eq!(
        with_pair(|p| p.tangential_stiffness = -1.0),
        "tangential_stiffness[0][0]"
    );
    assert_eq!(
        with_pair(|p| p.tangential_damping = f64::INFINITY),
        "tangential_damping[0][0]"
    );
    assert_eq!(
        with_pair(|p| p.friction_static = -0.1),
        "friction_static[0][0]"
    );
    assert_eq!(
        with_pair(|p| p.friction_dynamic = -0.1),
        "friction_dynamic[0][0]"
    );
    assert_eq!(
        with_pair(|p| p.friction_dynamic = 0.9),
        "friction_dynamic[0][0]"
    );
    assert_eq!(field(PairTable::new(0, Vec::new())), "pair_table");
    assert_eq!(field(PairTable::new(2, vec![pair(); 3])), "pair_table");
    let mut asym = vec![pair(); 4];
    asym[1].damping = 3.0;
    assert_eq!(field(PairTable::new(2, asym)), "pair_table[0][1]");
}

#[test]
fn bad_step_parameters_name_the_field() {
    assert_eq!(with_step(|s| s.dt = 0.0), "dt");
    assert_eq!(with_step(|s| s.dt = -1e-3), "dt");
    assert_eq!(with_step(|s| s.dt = f64::NAN), "dt");
    assert_eq!(
        with_step(|s| s.background_damping = -1.0),
        "background_damping"
    );
    assert_eq!(
        with_step(|s| s.rotational_damping = f64::NAN),
        "rotational_damping"
    );
    assert_eq!(with_step(|s| s.gravity[2] = f64::INFINITY), "gravity[2]");
    assert_eq!(with_step(|s| s.skin = -0.1), "skin");
    assert_eq!(
        with_step(|s| s.max_overlap_fraction = 0.0),
        "max_overlap_fraction"
    );
    assert_eq!(with_step(|s| s.threads = usize::MAX), "threads");
    assert_eq!(field(Integrator::from_name("leapfrog")), "integrator");
}

#[test]
fn bad_boxes_and_bonds_name_the_field() {
    let flat = Mat3::from_diagonal(&Vec3::new(10.0, 10.0, 0.0));
    assert_eq!(field(PeriodicBox::new(flat)), "box");
    let left_handed = Mat3::from_diagonal(&Vec3::new(10.0, -10.0, 10.0));
    assert_eq!(field(PeriodicBox::new(left_handed)), "box");
    let nan = Mat3::from_diagonal(&Vec3::new(10.0, f64::NAN, 10.0));
    assert_eq!(field(PeriodicBox::new(nan)), "box");
    // narrower than twice the interaction range 2·(2 r_max + skin): images would be missed
    let small = Boundary::Periodic(PeriodicBox::cuboid(3.5, 3.5, 3.5).expect("box"));
    assert_eq!(
        field(build(particles(), small, pair(), Vec::new(), step())),
        "box"
    );
    let mut b = PeriodicBox::cuboid(50.0, 50.0, 50.0).expect("box");
    let mut l = Mat3::zeros();
    l[(0, 1)] = f64::NAN;
    assert_eq!(field(b.set_velocity_gradient(l)), "velocity_gradient");
    let mut open = build(particles(), Boundary::Open, pair(), Vec::new(), step()).expect("ok");
    assert_eq!(
        field(open.set_velocity_gradient(Mat3::zeros())),
        "velocity_gradient"
    );
    assert_eq!(field(open.set_dt(0.0)), "dt");
    assert_eq!(field(open.set_positions(vec![Vec3::zeros()])), "position");
    assert_eq!(
        field(open.set_velocities(vec![Vec3::zeros(), Vec3::repeat(f64::NAN)])),
        "velocity[1][0]"
    );

    let bond = Bond {
        i: 0,
        j: 1,
        stiffness: 1.0,
        rest_length: 2.5,
        damping: 0.0,
    };
    let with_bond = |b: Bond| field(build(particles(), Boundary::Open, pair(), vec![b], step()));
    assert_eq!(with_bond(Bond { j: 2, ..bond }), "bonds[0]");
    assert_eq!(with_bond(Bond { j: 0, ..bond }), "bonds[0]");
    assert_eq!(
        with_bond(Bond {
            stiffness: 0.0,
            ..bond
        }),
        "bonds[0].stiffness"
    );
    assert_eq!(
        with_bond(Bond {
            rest_length: -1.0,
            ..bond
        }),
        "bonds[0].rest_length"
    );
    assert_eq!(
        with_bond(Bond {
            damping: f64::NAN,
            ..bond
        }),
        "bonds[0].damping"
    );
}
