//! Energy conservation of an undamped, frictionless packing in a periodic box with the linear
//! law (thesis eq. 3.3 with γ = 0; energies eqs. 2.6, 2.8, 2.10).
//!
//! Without dashpots, friction or background damping the total energy E = Σ ½ m v² + Σ ½ k δ²
//! is a constant of the motion. Velocity Verlet is symplectic and second order: it conserves a
//! shadow energy H̃ = E + Δt² H₂ + O(Δt⁴), so E itself oscillates by O((ωΔt)²) without drift and
//! the largest deviation over a fixed stretch of time falls by 4 when Δt halves.
//!
//! Scene: an fcc crystal of 500 equal spheres (r = 1, ρ = 2000, k = 1e5: Table 5.1 in engine
//! units) compressed to 1 % overlap (nearest-neighbour distance 1.98), jittered by 0.002 and
//! given random velocities up to 0.002: 3000 contacts that stay closed (asserted), vibrating
//! about a stable crystal. Compressed fcc is stable (a compressed simple cubic lattice is not:
//! its transverse modes have negative stiffness −f/l and it collapses chaotically). A dilute
//! gas is the wrong scene for this statistic: contacts open and close at the kink of the linear
//! law, the collision sequence is chaotic, and the maximum over one run is one draw of a random
//! walk — over six seeds its ratio per halving ranged from 1.2 to 6.9. The crystal gives
//! 3.99–4.00 for every seed tried.

mod common;

use common::{fcc_scene, frictionless, sphere_mass};
use graindem::contact::{Attraction, NormalModel, PairParams, PairTable};
use graindem::integrate::Integrator;
use graindem::measure::energies;
use graindem::{Simulation, StepParams};
use std::f64::consts::PI;

const K: f64 = 1e5;
const RHO: f64 = 2000.0;

/// Largest |E(t) − E(0)|/E(0) over `contact_times` pair contact times at Δt = t_c/`n`.
fn max_energy_error(n: u32, contact_times: f64) -> f64 {
    let (init, boundary) = fcc_scene(12, 5, 1.98 * 2f64.sqrt(), 0.002, 1.0, RHO, 0.002);
    let m_ij = 0.5 * sphere_mass(RHO, 1.0);
    let dt = PI * (m_ij / K).sqrt() / n as f64;
    let table = PairTable::single(PairParams {
        stiffness: K,
        ..PairParams::default()
    })
    .expect("table");
    let params = StepParams {
        dt,
        integrator: Integrator::VelocityVerlet,
        skin: 0.1,
        threads: 1,
        ..StepParams::default()
    };
    let model = frictionless(NormalModel::Linear, Attraction::Allowed);
    let mut sim =
        Simulation::new(init, boundary, table, Some(model), Vec::new(), params).expect("scene");
    sim.ensure_forces().expect("forces");
    let closed = |sim: &Simulation| {
        sim.contact_records()
            .iter()
            .filter(|c| c.force.overlap > 0.0)
            .count()
    };
    let contacts = closed(&sim);
    assert_eq!(contacts, 3000, "every fcc neighbour pair is in contact");
    let e0 = energies(&sim).total();
    let steps = (contact_times * n as f64).round() as u64;
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        sim.run(1).expect("step");
        worst = worst.max((energies(&sim).total() - e0).abs() / e0);
        assert_eq!(
            closed(&sim),
            contacts,
            "a contact opened: the crystal is not vibrating"
        );
    }
    worst
}

#[test]
fn undamped_packing_energy_error_is_second_order_in_dt() {
    // Δt = t_c/20, /40, /80. The shadow-energy expansion has only even powers, so the ratio per
    // halving is 4 (1 + O((ωΔt)²)), with (ωΔt)² = (π/20)² = 2.5 % at the coarsest step: band
    // 4 ± 0.2. A first-order error would give 2; the tolerance 1e-3 on the level itself is
    // (ωΔt)²/24 of the elastic energy, the size of Verlet's error.
    let errors: Vec<f64> = [20, 40, 80]
        .iter()
        .map(|&n| max_energy_error(n, 50.0))
        .collect();
    assert!(errors[0] < 1e-3, "energy error {:e} at t_c/20", errors[0]);
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (ratio - 4.0).abs() < 0.2,
            "max energy errors {errors:?}: ratio {ratio} per halving of Δt, expected 4"
        );
    }
}
