//! Head-on collision of two equal spheres against the analytic solutions of thesis §3.2.
//!
//! **Linear law (eq. 3.3), attraction allowed.** The overlap obeys the damped oscillator
//! m_ij δ̈ = −k δ − γ δ̇ for as long as δ > 0, so δ(t) = (v/ω) e^{−η₀t} sin ωt with
//! ω = sqrt(k/m_ij − η₀²), η₀ = γ/(2 m_ij): the contact lasts t_c = π/ω (eq. 3.4) and
//! returns e = exp(−η₀ t_c) (eq. 3.5).
//!
//! **Linear law, repulsive clamp** (f_n = max(k δ + γ δ̇, 0), Schwager & Pöschel 2007). The
//! force now ends where k δ + γ δ̇ = 0, before δ returns to zero. With k = m_ij(ω² + η₀²),
//! γ = 2 m_ij η₀ and the solution above this reads (ω² − η₀²) sin ωt + 2 η₀ ω cos ωt = 0, i.e.
//! tan ωt = −tan 2φ with φ = arctan(η₀/ω), so
//!
//!   t* = (π − 2 arctan(η₀/ω)) / ω,
//!
//! and at that instant −δ̇(t*)/v = e^{−η₀ t*} (cos 2φ + (η₀/ω) sin 2φ) = e^{−η₀ t*}, because
//! cos 2φ + tan φ sin 2φ = 1. Hence e_clamped = exp(−(η₀/ω)(π − 2 arctan(η₀/ω))): e = 0.8 of
//! eq. 3.5 becomes 0.8081, and 0.5 becomes 0.5503.
//!
//! **Hertz law (eq. 3.6), undamped.** ½ m_ij v² = (2/5) k_H δ_max^{5/2} gives
//! δ_max = (5 m_ij v²/(4 k_H))^{2/5}, and the duration is t_c = C (m_ij/k_H)^{2/5} v^{−1/5} with
//! C = (4/5)(5/4)^{2/5} sqrt(π) Γ(2/5)/Γ(9/10) = 3.21807 (eq. 3.9 rounds it to 3.21); energy is
//! conserved.
//!
//! **Where the contact starts matters.** With a dashpot the force jumps from 0 to γv at first
//! touch. Velocity Verlet integrates each step's force by the trapezoid rule of its end values,
//! so a jump at a fraction θ of a step is integrated wrongly by (½ − θ) γ v Δt: an O(Δt) impulse
//! error at the start scales the whole (linear) collision and changes e by (1 − 2θ) η₀Δt. A
//! contact that begins exactly at a step (spheres exactly touching at t = 0, θ = 0) carries the
//! largest such error; one that begins half a step after t = 0 (surface gap v Δt/2, θ = ½)
//! carries none to first order. The damped tests therefore start the spheres v Δt/2 apart and
//! use Δt = t_c/N, so that the end of the contact falls half-way through a step as well (where
//! the dashpot's pull stops abruptly, attraction allowed); `contact_starting_on_a_step_*`
//! measures the difference. An undamped Hertz force starts as t^{3/2}, continuously, and there
//! the spheres start exactly touching.
//!
//! Engine units are the thesis's (mm, µg, µs): Table 5.1 (k = 1e5, ρ = 2000, r = 1) and
//! Table 5.2 (glass, G = 29e3, ν = 0.2, ρ = 2540, r = 2); v = 1e-3 (1 m/s).

mod common;

use common::{collide, frictionless, sphere_mass, two_spheres, End};
use graindem::contact::{Attraction, NormalModel, PairParams};
use graindem::integrate::Integrator;
use graindem::Vec3;
use std::f64::consts::PI;

const R_LINEAR: f64 = 1.0;
const RHO_LINEAR: f64 = 2000.0;
const K_LINEAR: f64 = 1e5;
const SPEED: f64 = 1e-3;

/// The damped oscillator of a linear contact with restitution `e` (eq. 3.5) between two Table
/// 5.1 spheres.
#[derive(Debug, Clone, Copy)]
struct Oscillator {
    m_ij: f64,
    omega: f64,
    eta0: f64,
    gamma: f64,
}

impl Oscillator {
    /// Solves eq. 3.5 for γ: η₀/ω = −ln e/π and k/m_ij = ω² + η₀².
    fn with_restitution(e: f64) -> Self {
        let m_ij = 0.5 * sphere_mass(RHO_LINEAR, R_LINEAR);
        let ratio = -e.ln() / PI;
        let omega = (K_LINEAR / m_ij / (1.0 + ratio * ratio)).sqrt();
        let eta0 = ratio * omega;
        Oscillator {
            m_ij,
            omega,
            eta0,
            gamma: 2.0 * m_ij * eta0,
        }
    }
    /// Eq. 3.4.
    fn duration(&self) -> f64 {
        PI / self.omega
    }
    /// Eq. 3.5.
    fn restitution(&self) -> f64 {
        (-self.eta0 * self.duration()).exp()
    }
    /// The clamp's end of force t* = (π − 2 arctan(η₀/ω))/ω (module doc).
    fn clamped_duration(&self) -> f64 {
        (PI - 2.0 * (self.eta0 / self.omega).atan()) / self.omega
    }
    /// e_clamped = exp(−η₀ t*) (module doc).
    fn clamped_restitution(&self) -> f64 {
        (-self.eta0 * self.clamped_duration()).exp()
    }
    fn params(&self) -> PairParams {
        PairParams {
            stiffness: K_LINEAR,
            damping: self.gamma,
            ..PairParams::default()
        }
    }
}

/// Relative errors of a linear collision's duration and restitution against the theory of the
/// chosen mode, at Δt = t_c/`n`; the contact starts `start` × Δt after t = 0.
fn linear_errors(
    e: f64,
    n: u32,
    integrator: Integrator,
    attraction: Attraction,
    start: f64,
) -> (f64, f64) {
    let osc = Oscillator::with_restitution(e);
    let dt = osc.duration() / n as f64;
    let axis = Vec3::x();
    let mut sim = two_spheres(
        axis,
        R_LINEAR,
        2.0 * osc.m_ij,
        SPEED,
        start * SPEED * dt,
        osc.params(),
        frictionless(NormalModel::Linear, attraction),
        integrator,
        dt,
    );
    let (end_by, duration, restitution) = match attraction {
        Attraction::Allowed => (End::Separation, osc.duration(), osc.restitution()),
        Attraction::Clamped => (
            End::ZeroForce {
                k: K_LINEAR,
                gamma: osc.gamma,
            },
            osc.clamped_duration(),
            osc.clamped_restitution(),
        ),
    };
    let c = collide(&mut sim, &axis, end_by);
    let measured = c.end - start * dt;
    (
        measured / duration - 1.0,
        c.exit_speed / SPEED / restitution - 1.0,
    )
}

/// Observed order log2(err(Δt)/err(Δt/2)) for each halving of Δt = t_c/n, n in `ns`.
fn orders(errors: &[f64]) -> Vec<f64> {
    errors
        .windows(2)
        .map(|w| (w[0] / w[1]).abs().log2())
        .collect()
}

#[test]
fn linear_contact_lasts_pi_over_omega_and_restitutes_exp_minus_eta0_tc() {
    // Δt = t_c/50. Predicted-velocity Verlet is second order: its errors are C (ωΔt)², with
    // (ωΔt)² = (π/50)² = 3.9e-3 and C ≈ 1/24 for the duration (Verlet's phase error) — far below
    // the 1e-3 required. Plain velocity Verlet feeds the dashpot v(t − Δt/2); to first order that
    // is a dashpot γ v(t) plus δk/k = δγ/γ = η₀Δt (expand v(t − Δt/2) = v − ½Δt a with
    // m a = −kδ − γv), which shortens the contact by ½(1 − (η₀/ω)²) η₀Δt on top of Verlet's
    // (ωΔt)²/24. That lag makes the duration first order — measured −1.22e-3 at e = 0.9, so
    // plain velocity Verlet misses 1e-3 there and meets it only from e ≈ 0.92 up — and it is
    // asserted against that prediction instead; the restitution it perturbs only by
    // O((ln e)²/N), so it meets 1e-3 for e ≥ 0.9 (measured −3.6e-4 at e = 0.9).
    let n = 50;
    for e in [1.0, 0.99, 0.95, 0.9] {
        let osc = Oscillator::with_restitution(e);
        let (dur, rest) = linear_errors(
            e,
            n,
            Integrator::VelocityVerletPredicted,
            Attraction::Allowed,
            0.5,
        );
        assert!(
            dur.abs() < 1e-3,
            "predicted, e = {e}: duration error {dur:e}"
        );
        assert!(
            rest.abs() < 1e-3,
            "predicted, e = {e}: restitution error {rest:e}"
        );

        let (dur, rest) = linear_errors(e, n, Integrator::VelocityVerlet, Attraction::Allowed, 0.5);
        assert!(
            rest.abs() < 1e-3,
            "velocity Verlet, e = {e}: restitution error {rest:e}"
        );
        let w_dt = PI / n as f64;
        let lag = osc.eta0 * osc.duration() / n as f64;
        let ratio2 = (osc.eta0 / osc.omega).powi(2);
        let expected = -0.5 * (1.0 - ratio2) * lag - w_dt * w_dt / 24.0;
        // neglected: terms of order η₀Δt·ωΔt and (ωΔt)⁴
        let tol = lag * w_dt + w_dt.powi(4);
        assert!(
            (dur - expected).abs() < tol,
            "velocity Verlet, e = {e}: duration error {dur:e}, expected {expected:e} ± {tol:e}"
        );
    }
}

#[test]
fn clamped_contact_ends_at_zero_force_with_the_schwager_poschel_restitution() {
    // The closed forms of the module doc, checked against the values quoted by Schwager &
    // Pöschel (2007) before they are used.
    let e08 = Oscillator::with_restitution(0.8).clamped_restitution();
    let e05 = Oscillator::with_restitution(0.5).clamped_restitution();
    assert!((e08 - 0.808).abs() < 5e-4, "e_clamped(0.8) = {e08}");
    assert!((e05 - 0.550).abs() < 5e-4, "e_clamped(0.5) = {e05}");
    // Δt = t_c/100 with predicted-velocity Verlet: second order, errors C (ωΔt)² with C of order
    // one; the kink of max(·, 0) at t* adds a phase-dependent term of the same order. The bound
    // (ωΔt)² = 9.9e-4 separates the two modes' theories, which differ by 1 % (e = 0.8) to 10 %
    // (e = 0.5).
    let n = 100;
    let bound = (PI / n as f64).powi(2);
    for e in [0.9, 0.8, 0.5] {
        let (dur, rest) = linear_errors(
            e,
            n,
            Integrator::VelocityVerletPredicted,
            Attraction::Clamped,
            0.5,
        );
        assert!(dur.abs() < bound, "e = {e}: duration error {dur:e} vs t*");
        assert!(
            rest.abs() < bound,
            "e = {e}: restitution error {rest:e} vs e_clamped"
        );
    }
}

#[test]
fn damped_contact_is_first_order_with_the_half_step_dashpot_and_second_order_when_predicted() {
    // e = 0.5 at Δt = t_c/50, /100, /200. An error C₁Δt + C₂Δt² halves per halving up to a
    // factor 1 + O(C₂Δt/C₁), and C₂Δt/C₁ is of order ωΔt = π/50 = 6 %; so a first-order scheme
    // shows log2(ratio) = 1 ± 0.1 and, with C₃Δt/C₂ of the same size, a second-order one 2 ± 0.1
    // (the ends of the contact sit half-way through a step, see the module doc, so no phase
    // jitter enters). Measured: velocity Verlet's restitution is off by −1.47 %, −0.72 %,
    // −0.36 % and its duration by −0.69 %, −0.34 %, −0.17 %; the predicted scheme's restitution
    // by −1.6e-3, −3.9e-4, −9.7e-5.
    let ns = [50, 100, 200];
    let errors = |integrator| -> (Vec<f64>, Vec<f64>) {
        ns.iter()
            .map(|&n| linear_errors(0.5, n, integrator, Attraction::Allowed, 0.5))
            .unzip()
    };
    let check = |what: &str, errs: &[f64], order: f64| {
        for p in orders(errs) {
            assert!(
                (p - order).abs() < 0.1,
                "{what}: errors {errs:?} give order {p}, expected {order}"
            );
        }
    };
    let (dur, rest) = errors(Integrator::VelocityVerlet);
    check("velocity Verlet, restitution", &rest, 1.0);
    check("velocity Verlet, duration", &dur, 1.0);
    let (dur, rest) = errors(Integrator::VelocityVerletPredicted);
    check("predicted Verlet, restitution", &rest, 2.0);
    // The predicted scheme's O(Δt²) duration terms (Verlet's −(ωΔt)²/24 and the predictor's)
    // nearly cancel at e = 0.5: measured −4.7e-6, −2.4e-7, 5.9e-8, so no order can be read
    // off; it must stay inside the second-order bound (ωΔt)²/24.
    for (&n, d) in ns.iter().zip(&dur) {
        let bound = (PI / n as f64).powi(2) / 24.0;
        assert!(
            d.abs() < bound,
            "predicted Verlet, t_c/{n}: duration error {d:e}"
        );
    }
}

#[test]
fn contact_starting_on_a_step_shifts_the_restitution_by_eta0_dt() {
    // Clamped law (its force ends continuously, so only the start jump matters), predicted
    // Verlet, e = 0.5, Δt = t_c/100. Starting exactly touching at t = 0 (θ = 0) the trapezoid rule
    // misses ½γvΔt of the first step's impulse, the collision proceeds as if it had begun at
    // speed v(1 + η₀Δt), and e comes out higher by η₀Δt = 6.9e-3; starting half a step later
    // (θ = ½) removes that term. What remains in either run is second order, below (ωΔt)².
    let n = 100;
    let osc = Oscillator::with_restitution(0.5);
    let eta0_dt = osc.eta0 * osc.duration() / n as f64;
    let (_, on_step) = linear_errors(
        0.5,
        n,
        Integrator::VelocityVerletPredicted,
        Attraction::Clamped,
        0.0,
    );
    let (_, mid_step) = linear_errors(
        0.5,
        n,
        Integrator::VelocityVerletPredicted,
        Attraction::Clamped,
        0.5,
    );
    let bound = (PI / n as f64).powi(2);
    assert!(
        (on_step - mid_step - eta0_dt).abs() < bound,
        "restitution errors on a step {on_step:e}, mid-step {mid_step:e}; expected shift {eta0_dt:e}"
    );
    assert!(mid_step.abs() < bound, "mid-step error {mid_step:e}");
}

/// C = (4/5)(5/4)^{2/5} sqrt(π) Γ(2/5)/Γ(9/10) (module doc), with Γ(2/5) = 2.218159543757688
/// and Γ(9/10) = 1.068628702119319 (Abramowitz & Stegun table 6.1).
fn hertz_constant() -> f64 {
    0.8 * 1.25f64.powf(0.4) * PI.sqrt() * 2.218_159_543_757_688 / 1.068_628_702_119_319
}

/// Undamped Hertz collision of two Table 5.2 glass spheres at Δt = t_c/`n`: relative errors of
/// the duration, the largest overlap and the kinetic energy.
fn hertz_errors(n: u32) -> (f64, f64, f64) {
    let r = 2.0;
    let m = sphere_mass(2540.0, r);
    let m_ij = 0.5 * m;
    let e_star = 2.0 * 29e3 / (3.0 * (1.0 - 0.2)); // eq. 3.7, G = 29 GPa = 29e3, ν = 0.2
    let k_h = e_star * (2.0 * r).sqrt(); // d_eff = 4 r r/(2 r) = 2 r
    let v = SPEED;
    let t_c = hertz_constant() * (m_ij / k_h).powf(0.4) * v.powf(-0.2);
    let delta_max = (5.0 * m_ij * v * v / (4.0 * k_h)).powf(0.4);
    let dt = t_c / n as f64;
    let axis = Vec3::x();
    let params = PairParams {
        stiffness: e_star,
        ..PairParams::default()
    };
    let mut sim = two_spheres(
        axis,
        r,
        m,
        v,
        0.0,
        params,
        frictionless(NormalModel::Hertz, Attraction::Allowed),
        Integrator::VelocityVerlet,
        dt,
    );
    let kinetic_before = 2.0 * 0.5 * m * (0.5 * v) * (0.5 * v);
    let c = collide(&mut sim, &axis, End::Separation);
    (
        c.end / t_c - 1.0,
        c.max_overlap / delta_max - 1.0,
        c.kinetic_after / kinetic_before - 1.0,
    )
}

#[test]
fn hertz_collision_matches_duration_overlap_and_conserves_energy() {
    // Δt = t_c/50, velocity Verlet. Duration and δ_max carry Verlet's O((ωΔt)²) error, with
    // ωΔt ≈ π/50 and a coefficient near 1/24: ~2e-4, inside 1e-3. Kinetic energy: outside the
    // contact the kinetic energy is the scheme's conserved shadow energy, so what is left comes
    // only from entering and leaving a force that grows as δ^{3/2} (not smooth at δ = 0):
    // required within 1e-4 at t_c/50 and falling at least 4× per halving (at least second order).
    let (dur, dmax, energy) = hertz_errors(50);
    assert!(dur.abs() < 1e-3, "duration error {dur:e}");
    assert!(dmax.abs() < 1e-3, "max overlap error {dmax:e}");
    assert!(energy.abs() < 1e-4, "kinetic energy error {energy:e}");
    let energies: Vec<f64> = [50, 100, 200].iter().map(|&n| hertz_errors(n).2).collect();
    for w in energies.windows(2) {
        assert!(
            (w[0] / w[1]).abs() >= 4.0,
            "kinetic energy errors {energies:?} do not fall 4× per halving of Δt"
        );
    }
}
