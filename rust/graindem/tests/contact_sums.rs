//! The sums a measurement takes over the contacts (`measure::contact_sums`, thesis §5.2): the
//! stress sum is Σ l ⊗ f of the contacts in their order, bit for bit; the fabric and the
//! means agree with plain sums to round-off (1e-12 relative for ~2000 terms of one sign); the
//! contact numbers add up to twice the contacts; and scales that are powers of two divide every
//! sum exactly (each value is divided before it is summed, and a power of two divides without
//! rounding).

mod common;

use common::frictional_lattice_after_200_steps;
use graindem::math::Mat3;
use graindem::measure::{contact_stress, contact_sums, contacts, Scales};
use graindem::periodic_box::Boundary;

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-12 * b.abs().max(1e-300),
        "{what}: {a} against {b}"
    );
}

#[test]
fn contact_sums_are_the_sums_of_the_contacts() {
    let sim = frictional_lattice_after_200_steps(3);
    let Boundary::Periodic(b) = sim.boundary().clone() else {
        unreachable!("the lattice scene is periodic")
    };
    let volume: Vec<f64> = sim
        .particles()
        .radius
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .collect();
    let s = contact_sums(&sim, Scales::ENGINE, &volume).expect("sums");
    let all: Vec<_> = contacts(&sim).collect();
    assert!(all.len() > 1000, "only {} contacts", all.len());
    assert_eq!(s.count, all.len());
    let mut branch_force = Mat3::zeros();
    let mut fabric = Mat3::zeros();
    for c in &all {
        branch_force += c.branch * c.force.transpose();
        let n = c.branch.normalize();
        fabric += n * n.transpose() * (volume[c.i as usize] + volume[c.j as usize]);
    }
    assert_eq!(s.branch_force, branch_force);
    let stress = contact_stress(&sim).expect("periodic");
    for k in 0..9 {
        close(s.branch_force[k] / b.volume(), stress[k], "stress");
        close(s.fabric[k], fabric[k], "fabric");
    }
    let m = all.len() as f64;
    close(
        s.mean_overlap,
        all.iter().map(|c| c.overlap).sum::<f64>() / m,
        "mean overlap",
    );
    close(
        s.mean_abs_normal_force,
        all.iter().map(|c| c.normal_force.abs()).sum::<f64>() / m,
        "mean |f_n|",
    );
    let max = all.iter().map(|c| c.overlap).fold(0.0, f64::max);
    assert_eq!(s.max_overlap, max);
    assert_eq!(
        s.contact_numbers.iter().map(|&z| z as usize).sum::<usize>(),
        2 * all.len()
    );
}

#[test]
fn scales_divide_each_value_before_it_is_summed() {
    let sim = frictional_lattice_after_200_steps(3);
    let n = sim.particles().len();
    let volume = vec![1.0; n];
    let engine = contact_sums(&sim, Scales::ENGINE, &volume).expect("sums");
    let scaled = Scales {
        length: 2.0,
        force: 8.0,
    };
    let s = contact_sums(&sim, scaled, &volume).expect("sums");
    assert_eq!(s.branch_force, engine.branch_force / 16.0);
    assert_eq!(s.fabric, engine.fabric);
    assert_eq!(s.max_overlap, engine.max_overlap / 2.0);
    assert_eq!(s.mean_overlap, engine.mean_overlap / 2.0);
    assert_eq!(s.mean_normal_force, engine.mean_normal_force / 8.0);
    let err = contact_sums(&sim, scaled, &volume[1..]).expect_err("one volume short");
    assert!(err.to_string().contains("particle_volume"), "{err}");
}
