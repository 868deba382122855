//! Times the step loop on a packing written by `benchmarks/packings.py` as raw little-endian
//! data (u64 N, the 3×3 box row by row, N radii, N×3 positions; SI units), under the S-Hertz or
//! S-linear contact law. For profiling without Python:
//!
//! ```text
//! cargo run --release --example step_bench -- packing.bin hertz|linear threads steps \
//!     [runs [auto|off|on [baseline|avx2|avx512]]]
//! ```
//!
//! The sixth argument pins whether the pair pass prefetches (`auto`, the default, lets the
//! simulation choose by timing), the seventh the vector instructions of the hot loops (the
//! widest the processor has by default; a wider one than it has falls back to that). Each line
//! ends with the choices in use.
//!
//! After the set-up (printed with its duration, so that a profiler can attach to the process
//! from then on) it times `runs` runs of `steps` steps each and prints, per run, the wall time
//! and the CPU time of the process (all threads) per particle-step. On a shared machine the CPU
//! time is the steadier of the two.

use std::time::Instant;

/// Resident set size and its peak so far, in bytes, from `/proc/self/status`.
fn resident() -> (f64, f64) {
    let status = std::fs::read_to_string("/proc/self/status").expect("procfs");
    let kib = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<f64>().ok())
            .expect("a VmRSS and a VmHWM line")
            * 1024.0
    };
    (kib("VmRSS:"), kib("VmHWM:"))
}

/// CPU time (user + system, all threads) of this process in seconds, from `/proc/self/stat`.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").expect("procfs");
    // Fields after the command name (which is in parentheses): utime and stime are 14 and 15.
    let rest = &stat[stat.rfind(')').expect("command name") + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().expect("utime") + f[12].parse::<f64>().expect("stime");
    ticks / 100.0
}

use graindem::contact::{
    Attraction, ContactModel, NormalModel, PairParams, PairTable, TangentialModel,
};
use graindem::cpu::VectorUnit;
use graindem::forces::Prefetch;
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
    if !(5..=8).contains(&args.len()) {
        eprintln!(
            "usage: step_bench packing.bin hertz|linear threads steps \
             [runs [auto|off|on [baseline|avx2|avx512]]]"
        );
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
    let runs: u32 = args.get(5).map_or(1, |r| r.parse().expect("run count"));
    let pin = match args.get(6).map(String::as_str) {
        None | Some("auto") => None,
        Some("off") => Some(Prefetch::Off),
        Some("on") => Some(Prefetch::Partners),
        Some(other) => panic!("prefetch must be auto, off or on, not {other}"),
    };
    let vector = match args.get(7).map(String::as_str) {
        None => VectorUnit::detect(),
        Some("baseline") => VectorUnit::Baseline,
        Some("avx2") => VectorUnit::Avx2,
        Some("avx512") => VectorUnit::Avx512,
        Some(other) => panic!("the vector unit must be baseline, avx2 or avx512, not {other}"),
    };
    let t_setup = Instant::now();
    let (rss_before, _) = resident();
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
    if let Some(p) = pin {
        sim.pin_prefetch(p);
    }
    sim.pin_vector_unit(vector);
    sim.ensure_forces().expect("stable");
    let list = sim.neighbors().expect("a contact law builds a list");
    let (rss, peak) = resident();
    println!(
        "set-up of N = {n} done in {:.1} s (pid {}): {:.3} pairs and {:.3} mirror slots per \
         particle; resident memory {:.0} B per particle more than before the set-up (peak {:.0})",
        t_setup.elapsed().as_secs_f64(),
        std::process::id(),
        list.pair_count() as f64 / n as f64,
        list.slot_count() as f64 / n as f64,
        (rss - rss_before) / n as f64,
        (peak - rss_before) / n as f64,
    );
    let per = 1e9 / (n as f64 * steps as f64);
    for _ in 0..runs {
        let (t0, c0) = (Instant::now(), cpu_seconds());
        sim.run(steps).expect("stable run");
        let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
        println!(
            "{} N = {n}, {threads} thread(s), {steps} steps: {:.1} ns per particle-step (wall), \
             {:.1} ns CPU, {} builds, {} contacts, prefetch {:?}, {:?}",
            args[2],
            wall * per,
            cpu * per,
            sim.neighbor_builds(),
            sim.contact_records().len(),
            sim.prefetch(),
            sim.vector_unit(),
        );
    }
}
