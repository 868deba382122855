//! The contacts recorded by the last force evaluation of a run are exactly the touching pairs,
//! once each, sorted by (i, j), whatever the internal order and the blocks of the pair pass.
//!
//! A frictional scene of 12³ spheres (four blocks of the pair pass, so that contacts are
//! recorded by several blocks and between blocks) runs 200 steps; the records must then be the
//! pairs with r_i + r_j > |x_i − x_j| (minimum image) of the final positions, in strictly
//! increasing (i, j) order, each with the overlap of those positions. The overlap is compared to
//! 1e-12 absolute: the engine computes it from the same positions (of size ~20) but through the
//! image offset of its list, which can round differently, by ~1e-14.
//!
//! A recording step refills the previous records in place. The scene therefore runs one more
//! step (the records of the step before differ from the new ones in their overlaps), and then
//! one after its box is stretched by 1 %, when they must be exactly the (now fewer) touching
//! pairs.

mod common;

use common::frictional_lattice_after_200_steps;
use graindem::periodic_box::Boundary;

#[test]
fn recorded_contacts_are_the_touching_pairs_in_id_order() {
    let mut sim = frictional_lattice_after_200_steps(7);
    assert_records_are_the_touching_pairs(&sim);
    sim.run(1).expect("run");
    let before = assert_records_are_the_touching_pairs(&sim);
    let Boundary::Periodic(b) = sim.boundary().clone() else {
        unreachable!("the lattice scene is periodic")
    };
    sim.deform_box_to(b.h() * 1.01).expect("stretched box");
    sim.run(1).expect("run");
    let after = assert_records_are_the_touching_pairs(&sim);
    assert!(
        after < before,
        "{after} contacts after stretching, {before} before"
    );
}

/// Checks the records of `sim` against the touching pairs of its positions; returns their count.
fn assert_records_are_the_touching_pairs(sim: &graindem::Simulation) -> usize {
    let Boundary::Periodic(b) = sim.boundary().clone() else {
        unreachable!("the lattice scene is periodic")
    };
    let p = sim.particles();
    let n = p.position.len();
    let mut touching = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let shift = b.minimum_image_shift(&p.position[i], &p.position[j]);
            let d = p.position[i] - p.position[j] + b.image_offset(shift);
            let overlap = p.radius[i] + p.radius[j] - d.norm();
            if overlap > 0.0 {
                touching.push((i as u32, j as u32, overlap));
            }
        }
    }
    let records = sim.contact_records();
    assert!(touching.len() > 1000, "only {} contacts", touching.len());
    assert!(records
        .windows(2)
        .all(|w| (w[0].i, w[0].j) < (w[1].i, w[1].j)));
    assert_eq!(records.len(), touching.len());
    for (r, &(i, j, overlap)) in records.iter().zip(&touching) {
        assert_eq!((r.i, r.j), (i, j));
        assert!((r.force.overlap - overlap).abs() <= 1e-12);
    }
    records.len()
}
