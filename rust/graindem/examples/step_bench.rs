//! Times the step loop on a packing written by `benchmarks/packings.py` as raw little-endian
//! data (u64 N, the 3×3 box row by row, N radii, N×3 positions; SI units), under the S-Hertz or
//! S-linear contact law. For profiling without Python:
//!
//! ```text
//! cargo run --release --example step_bench -- packing.bin hertz|linear threads steps
//! ```

use std::time::Instant;

use graindem::contact::{
    Attraction, ContactModel, NormalModel, PairParams, PairTable, TangentialModel,
};
use graindem::particles::ParticlesInit;
use graindem::periodic_box::{Boundary, PeriodicBox};
use graindem::{Mat3, Simulation, StepParams, Vec3};

fn read_f64s(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 5 {
        eprintln!("usage: step_bench packing.bin hertz|linear threads steps");
        std::process::exit(2);
    }
    let bytes = std::fs::read(&args[1]).expect("readable packing file");
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let data = read_f64s(&bytes[8..]);
    let h = Mat3::from_row_slice(&data[..9]);
    let radius = data[9..9 + n].to_vec();
    let position: Vec<Vec3> = data[9 + n..9 + 4 * n]
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    let hertz = args[2] == "hertz";
    let threads: usize = args[3].parse().expect("thread count");
    let steps: u64 = args[4].parse().expect("step count");
    let mass = radius
        .iter()
        .map(|r| 2540.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
        .collect();
    let init = ParticlesInit {
        velocity: vec![Vec3::zeros(); n],
        angular_velocity: vec![Vec3::zeros(); n],
        mass,
        material: vec![0; n],
        fixed: vec![false; n],
        radius,
        position,
    };
    let (params, model, dt) = if hertz {
        let p = PairParams {
            stiffness: 2.0 * 29e9 / (3.0 * 0.8),
            damping: 221.35,
            tangential_stiffness: 8.0 * 29e9 / (2.0 * 1.8),
            tangential_damping: 1.4,
            friction_static: 0.3,
            friction_dynamic: 0.3,
        };
        (p, NormalModel::Hertz, 5e-8)
    } else {
        let p = PairParams {
            stiffness: 1e8,
            damping: 1.546,
            ..Default::default()
        };
        (p, NormalModel::Linear, 5e-9)
    };
    let model = ContactModel {
        normal: model,
        tangential: if hertz {
            TangentialModel::Mindlin
        } else {
            TangentialModel::Frictionless
        },
        attraction: Attraction::Allowed,
    };
    let mut sim = Simulation::new(
        init,
        Boundary::Periodic(PeriodicBox::new(h).expect("valid box")),
        PairTable::new(1, vec![params]).expect("valid parameters"),
        Some(model),
        Vec::new(),
        StepParams {
            dt,
            skin: 1e-4,
            threads,
            ..Default::default()
        },
    )
    .expect("valid scene");
    sim.ensure_forces().expect("stable");
    let t0 = Instant::now();
    sim.run(steps).expect("stable run");
    let s = t0.elapsed().as_secs_f64();
    println!(
        "{} N = {n}, {threads} thread(s): {:.2} M particle-steps/s, {:.1} ns per particle-step, \
         {} builds, {} contacts",
        args[2],
        n as f64 * steps as f64 / s / 1e6,
        s / (n as f64 * steps as f64) * 1e9 * threads as f64,
        sim.neighbor_builds(),
        sim.contact_records().len()
    );
}
