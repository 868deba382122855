//! Scene builders and measurements shared by the integration tests.
//!
//! Units are the thesis's engine units (chapter 4: mm, µg, µs), so Table 5.1 reads k = 1e5,
//! ρ = 2000, r = 1 and Table 5.2 reads E* = 2.4167e4, ρ = 2540, r = 2.

#![allow(dead_code)]

use graindem::contact::{
    Attraction, ContactModel, NormalModel, PairParams, PairTable, TangentialModel,
};
use graindem::integrate::Integrator;
use graindem::particles::ParticlesInit;
use graindem::periodic_box::{Boundary, PeriodicBox};
use graindem::{SceneState, Simulation, StepParams, Vec3};

/// The linear law with friction of the random scenes (Table 5.1's k_n, with damping, k_t and
/// μ_s > μ_d chosen so that contacts both stick and slide).
pub const LINEAR_FRICTIONAL: PairParams = PairParams {
    stiffness: 1e5,
    damping: 1e3,
    tangential_stiffness: 2e4,
    tangential_damping: 200.0,
    friction_static: 0.5,
    friction_dynamic: 0.4,
};

/// Hertz–Mindlin for the 29 GPa glass of Table 5.2: E* = 2.4167e4, Mindlin factor
/// k_t = 8 G* with G* = G/(2(2 − ν)) = 8.06e3, μ = 0.3.
pub const HERTZ_MINDLIN: PairParams = PairParams {
    stiffness: 2.4167e4,
    damping: 7000.0,
    tangential_stiffness: 8.0 * 8.06e3,
    tangential_damping: 1400.0,
    friction_static: 0.3,
    friction_dynamic: 0.3,
};

/// The bits of each component of `v`.
pub fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|x| [x[0].to_bits(), x[1].to_bits(), x[2].to_bits()])
        .collect()
}

/// Asserts that two states have the same positions, velocities, angular velocities, forces,
/// torques and tangential springs, bit for bit (`what` names the comparison in the message).
pub fn assert_same_bits(a: &SceneState, b: &SceneState, what: &str) {
    let springs = |s: &SceneState| -> Vec<(u32, u32, [u64; 3])> {
        s.springs
            .iter()
            .map(|(i, j, x)| (*i, *j, bits(&[*x])[0]))
            .collect()
    };
    assert_eq!(bits(&a.position), bits(&b.position), "{what}: positions");
    assert_eq!(bits(&a.velocity), bits(&b.velocity), "{what}: velocities");
    assert_eq!(
        bits(&a.angular_velocity),
        bits(&b.angular_velocity),
        "{what}: angular velocities"
    );
    assert_eq!(bits(&a.force), bits(&b.force), "{what}: forces");
    assert_eq!(bits(&a.torque), bits(&b.torque), "{what}: torques");
    assert_eq!(springs(a), springs(b), "{what}: springs");
}

/// Mass of a sphere of radius `r` and density `rho`.
pub fn sphere_mass(rho: f64, r: f64) -> f64 {
    rho * 4.0 / 3.0 * std::f64::consts::PI * r * r * r
}

/// Two equal spheres on the line through the origin along the unit vector `axis`, approaching
/// with relative speed `v`; their surfaces are `gap` apart (0: exactly touching).
#[allow(clippy::too_many_arguments)]
pub fn two_spheres(
    axis: Vec3,
    r: f64,
    m: f64,
    v: f64,
    gap: f64,
    params: PairParams,
    model: ContactModel,
    integrator: Integrator,
    dt: f64,
) -> Simulation {
    let half = r + 0.5 * gap;
    let init = ParticlesInit {
        position: vec![-axis * half, axis * half],
        velocity: vec![axis * (0.5 * v), -axis * (0.5 * v)],
        angular_velocity: vec![Vec3::zeros(); 2],
        radius: vec![r, r],
        mass: vec![m, m],
        material: vec![0, 0],
        fixed: vec![false, false],
    };
    let params_step = StepParams {
        dt,
        integrator,
        skin: 0.1 * r,
        threads: 1,
        ..StepParams::default()
    };
    Simulation::new(
        init,
        Boundary::Open,
        PairTable::single(params).expect("valid pair table"),
        Some(model),
        Vec::new(),
        params_step,
    )
    .expect("valid two-sphere scene")
}

/// A scene of one material (pair parameters `params`) without bonds.
pub fn single_material(
    init: ParticlesInit,
    boundary: Boundary,
    params: PairParams,
    model: ContactModel,
    step: StepParams,
) -> Simulation {
    Simulation::new(
        init,
        boundary,
        PairTable::single(params).expect("valid pair table"),
        Some(model),
        Vec::new(),
        step,
    )
    .expect("valid scene")
}

/// A frictionless contact model.
pub fn frictionless(normal: NormalModel, attraction: Attraction) -> ContactModel {
    ContactModel {
        normal,
        tangential: TangentialModel::Frictionless,
        attraction,
    }
}

/// What a two-sphere collision did, measured along `axis` (particle 0 sits on the −axis side).
#[derive(Debug, Clone, Copy)]
pub struct Collision {
    /// Time the contact force ended, interpolated inside the last step of the contact.
    pub end: f64,
    /// Largest overlap, interpolated between steps.
    pub max_overlap: f64,
    /// Relative normal speed of separation after the contact, v'_n > 0.
    pub exit_speed: f64,
    /// Translational kinetic energy after the contact.
    pub kinetic_after: f64,
}

/// Normal overlap δ, its rate δ̇ and its acceleration δ̈ of the current state, δ̈ from the
/// forces of the last evaluation (the ones velocity Verlet integrates).
#[derive(Debug, Clone, Copy)]
struct Normal {
    delta: f64,
    rate: f64,
    acc: f64,
}

fn normal_state(sim: &Simulation, axis: &Vec3) -> Normal {
    let p = &sim.particles;
    let l = p.position[1] - p.position[0];
    Normal {
        delta: p.radius[0] + p.radius[1] - l.norm(),
        rate: -(p.velocity[1] - p.velocity[0]).dot(axis),
        acc: -(p.force[1] / p.mass[1] - p.force[0] / p.mass[0]).dot(axis),
    }
}

/// The first zero in (0, h] of `f`, which is positive at 0: sampled, then bisected.
fn first_zero(f: impl Fn(f64) -> f64, h: f64) -> Option<f64> {
    let samples = 256;
    let mut lo = 0.0;
    for k in 1..=samples {
        let hi = h * k as f64 / samples as f64;
        if f(hi) <= 0.0 {
            let (mut a, mut b) = (lo, hi);
            for _ in 0..80 {
                let m = 0.5 * (a + b);
                if f(m) > 0.0 {
                    a = m;
                } else {
                    b = m;
                }
            }
            return Some(0.5 * (a + b));
        }
        lo = hi;
    }
    None
}

/// What ends the contact force.
#[derive(Debug, Clone, Copy)]
pub enum End {
    /// δ = 0 (attraction allowed, or any undamped law).
    Separation,
    /// k δ + γ δ̇ = 0 (the repulsive clamp of the linear law).
    ZeroForce { k: f64, gamma: f64 },
}

/// Steps a two-sphere scene through its collision and measures it.
///
/// Between two steps the overlap is continued by its Taylor polynomial from the last step in
/// contact, δ(s) = δ_n + δ̇_n s + ½ δ̈_n s² + ⅙ j s³, with the jerk j = (δ̈_n − δ̈_{n−1})/Δt; its
/// error is O(Δt⁴) in δ, so the interpolated instant the force ends (the first root of δ(s), or
/// of k δ(s) + γ δ̇(s) for the clamp) carries an error far below the O(Δt²) errors being
/// measured; a straight line through two steps would not (its error is O(Δt²) itself). The
/// largest overlap is the vertex δ_n + δ̇_n²/(2|δ̈_n|) of the quadratic part at the step nearest
/// the turning point (error O(Δt³)).
pub fn collide(sim: &mut Simulation, axis: &Vec3, end_by: End) -> Collision {
    let dt = sim.params().dt;
    sim.ensure_forces().expect("forces");
    let mut last: Option<Normal> = None;
    let mut before_last: Option<Normal> = None;
    let mut max_overlap: f64 = 0.0;
    let mut steps = 0u64;
    let end = loop {
        let now = normal_state(sim, axis);
        let in_contact = sim.particles.force[0].norm() > 0.0;
        if in_contact {
            max_overlap = max_overlap.max(now.delta);
            if now.acc < 0.0 {
                let s = now.rate / -now.acc;
                if (-0.5 * dt..=0.5 * dt).contains(&s) {
                    max_overlap = max_overlap.max(now.delta + 0.5 * now.rate * s);
                }
            }
            before_last = last;
            last = Some(now);
        } else if let Some(c) = last {
            let jerk = before_last.map_or(0.0, |b| (c.acc - b.acc) / dt);
            let delta = |s: f64| c.delta + s * (c.rate + s * (0.5 * c.acc + s * jerk / 6.0));
            let rate = |s: f64| c.rate + s * (c.acc + 0.5 * s * jerk);
            let s = match end_by {
                End::Separation => first_zero(delta, dt),
                End::ZeroForce { k, gamma } => first_zero(|s| k * delta(s) + gamma * rate(s), dt),
            }
            .expect("the contact force ends inside the step it vanished in");
            break sim.time() - dt + s;
        }
        sim.run(1).expect("step");
        steps += 1;
        assert!(steps < 1_000_000, "the contact never ended");
    };
    // fly apart: once the force is zero the velocities are those of free flight
    while normal_state(sim, axis).delta > 0.0 {
        sim.run(1).expect("step");
    }
    let p = &sim.particles;
    Collision {
        end,
        max_overlap,
        exit_speed: (p.velocity[1] - p.velocity[0]).dot(axis),
        kinetic_after: 0.5 * p.mass[0] * p.velocity[0].norm_squared()
            + 0.5 * p.mass[1] * p.velocity[1].norm_squared(),
    }
}

/// A 64-bit linear congruential generator (Knuth's MMIX constants): reproducible scenes without
/// a dependency.
pub struct Lcg(pub u64);

impl Lcg {
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
}

/// `m³` spheres on a jittered simple cubic lattice of spacing `a` in a periodic cube, radii
/// uniform in [r_min, r_max], random velocities (zero total momentum) of size `v` and random
/// angular velocities of size `w`.
#[allow(clippy::too_many_arguments)]
pub fn lattice_scene(
    seed: u64,
    m: usize,
    a: f64,
    jitter: f64,
    (r_min, r_max): (f64, f64),
    rho: f64,
    v: f64,
    w: f64,
) -> (ParticlesInit, Boundary) {
    let mut rng = Lcg(seed);
    let n = m * m * m;
    let mut init = ParticlesInit::default();
    for k in 0..n {
        let (i, j, l) = (k % m, (k / m) % m, k / (m * m));
        let c = Vec3::new(i as f64, j as f64, l as f64) * a + Vec3::repeat(0.5 * a);
        let jit = Vec3::new(
            rng.range(-jitter, jitter),
            rng.range(-jitter, jitter),
            rng.range(-jitter, jitter),
        );
        init.position.push(c + jit);
        let r = rng.range(r_min, r_max);
        init.radius.push(r);
        init.mass.push(sphere_mass(rho, r));
        init.velocity.push(Vec3::new(
            rng.range(-v, v),
            rng.range(-v, v),
            rng.range(-v, v),
        ));
        init.angular_velocity.push(Vec3::new(
            rng.range(-w, w),
            rng.range(-w, w),
            rng.range(-w, w),
        ));
        init.material.push(0);
        init.fixed.push(false);
    }
    let total: f64 = init.mass.iter().sum();
    let p: Vec3 = init
        .velocity
        .iter()
        .zip(&init.mass)
        .map(|(v, m)| v * *m)
        .fold(Vec3::zeros(), |s, x| s + x);
    for v in init.velocity.iter_mut() {
        *v -= p / total;
    }
    let edge = m as f64 * a;
    let boundary = Boundary::Periodic(PeriodicBox::cuboid(edge, edge, edge).expect("box"));
    (init, boundary)
}

/// An fcc crystal of `m`³ cubic cells (4 m³ spheres of radius `r`) with cubic cell edge `a`
/// in a periodic cube, positions jittered by up to `jitter`, random velocities up to `v`
/// (zero total momentum).
pub fn fcc_scene(
    seed: u64,
    m: usize,
    a: f64,
    jitter: f64,
    r: f64,
    rho: f64,
    v: f64,
) -> (ParticlesInit, Boundary) {
    let mut rng = Lcg(seed);
    let basis = [
        Vec3::new(0.25, 0.25, 0.25),
        Vec3::new(0.75, 0.75, 0.25),
        Vec3::new(0.75, 0.25, 0.75),
        Vec3::new(0.25, 0.75, 0.75),
    ];
    let mut init = ParticlesInit::default();
    for k in 0..m * m * m {
        let cell = Vec3::new((k % m) as f64, ((k / m) % m) as f64, (k / (m * m)) as f64);
        for b in &basis {
            let mut x = (cell + b) * a;
            let mut u = Vec3::zeros();
            for c in 0..3 {
                x[c] += rng.range(-jitter, jitter);
                u[c] = rng.range(-v, v);
            }
            init.position.push(x);
            init.velocity.push(u);
            init.angular_velocity.push(Vec3::zeros());
            init.radius.push(r);
            init.mass.push(sphere_mass(rho, r));
            init.material.push(0);
            init.fixed.push(false);
        }
    }
    let n = init.velocity.len() as f64;
    let mean = init.velocity.iter().fold(Vec3::zeros(), |s, x| s + x) / n;
    for u in init.velocity.iter_mut() {
        *u -= mean;
    }
    let edge = m as f64 * a;
    let boundary = Boundary::Periodic(PeriodicBox::cuboid(edge, edge, edge).expect("box"));
    (init, boundary)
}

/// A frictional scene of 12³ spheres of the linear law ([`LINEAR_FRICTIONAL`]) on a jittered
/// lattice in a periodic box, moving, Δt = 0.01, two threads, after 200 steps: ~2000 contacts
/// recorded by several blocks of the pair pass and between blocks.
pub fn frictional_lattice_after_200_steps(seed: u64) -> Simulation {
    let (init, boundary) = lattice_scene(seed, 12, 1.9, 0.05, (0.85, 1.05), 2000.0, 0.02, 0.02);
    let model = ContactModel {
        normal: NormalModel::Linear,
        tangential: TangentialModel::Linear,
        attraction: Attraction::Allowed,
    };
    let step = StepParams {
        dt: 0.01,
        skin: 0.1,
        threads: 2,
        ..StepParams::default()
    };
    let mut sim = single_material(init, boundary, LINEAR_FRICTIONAL, model, step);
    sim.run(200).expect("run");
    sim
}
