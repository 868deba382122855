//! Elastic moduli by linear response (thesis §5.3.2 computed without a dynamic probe).
//!
//! A relaxed packing answers a small affine strain of its box in two parts: the affine motion of
//! every particle with the box, and the non-affine relaxation q that restores force balance. To
//! first order q solves H q = g(ε), with H the stiffness of the contact network and g the forces
//! the affine motion leaves unbalanced ([`hessian`] gives both and the stress they produce). One
//! sparse solve per independent strain gives the whole tangent stiffness C of the cell,
//! δσ = C δε, exactly in the limit the dynamic probe approaches with ever smaller strain and ever
//! longer relaxation.
//!
//! Conventions: strain is compression positive like the stress (δε = −E for the displacement
//! gradient E of the box), Voigt order xx, yy, zz, yz, xz, xy with engineering shear strains
//! (γ_yz = 2 ε_yz), so that C_44 of an isotropic medium is its shear modulus. Derived moduli:
//!
//! - B = δP/δε_v under isotropic strain (eq. 5.11 with ε_v = tr δε) = (1/9) Σ_{I,J≤3} C_IJ;
//! - G_xy = δ(σxx − σyy)/(2 δ(εxx − εyy)) under pure shear δε_xx = −δε_yy (eq. 5.12)
//!   = (C_11 + C_22 − C_12 − C_21)/4;
//! - G, the isotropic (Voigt) average (Σ_{I≤3} C_II − ½ Σ_{I≠J≤3} C_IJ + 3 Σ_{I≥4} C_II)/15.
//!
//! Rattlers are removed first ([`network`]). The solve uses conjugate gradients ([`cg`]) when H is
//! symmetric (frictionless, or friction without tangential pre-force) and GMRES ([`gmres`])
//! otherwise; contacts at the Coulomb limit μ_s f_n > 0 are kept as sticking springs (the
//! elastic, reversible branch) and counted; pairs with μ_s = 0 carry no tangential stiffness.

pub mod bsr;
pub mod cg;
pub mod gmres;
pub mod hessian;
pub mod network;
pub mod system;

use std::sync::Arc;

use crate::error::{invalid, positive, Result};
use crate::math::Mat3;
use crate::simulation::Simulation;
use hessian::Hessian;
use network::Network;
use system::{SolveReport, System};

/// Fewest matrix–vector products a solve is allowed by default. Restarted GMRES on a small,
/// barely rigid frictional network can need more than 20 per degree of freedom: a glass
/// packing of 100 spheres (75 after the rattlers) at 0.3 MPa needed 10140 products, against the
/// 9000 that rule gave. A product costs microseconds at that size, so the floor costs nothing
/// where it is not needed; at large N the per-degree-of-freedom rule is the larger.
pub const MIN_PRODUCTS: usize = 50_000;

/// A 6×6 stiffness in Voigt notation [stress].
pub type Voigt = [[f64; 6]; 6];

/// Parameters of the solve.
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseParams {
    /// Relative residual |g − H q|/|g| at which a solve stops.
    pub rtol: f64,
    /// Largest number of matrix–vector products per solve; 0 means 20 per degree of freedom, and
    /// at least [`MIN_PRODUCTS`].
    pub max_iter: usize,
}

impl Default for ResponseParams {
    fn default() -> Self {
        ResponseParams {
            rtol: 1e-10,
            max_iter: 0,
        }
    }
}

/// Which Krylov method solved the system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solver {
    ConjugateGradients,
    Gmres,
}

impl Solver {
    /// "cg" or "gmres".
    pub fn name(&self) -> &'static str {
        match self {
            Solver::ConjugateGradients => "cg",
            Solver::Gmres => "gmres",
        }
    }
}

/// Moduli derived from a stiffness tensor (module doc) [stress].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moduli {
    /// B (eq. 5.11).
    pub bulk: f64,
    /// Isotropic (Voigt) average G.
    pub shear: f64,
    /// Pure-shear G_xy (eq. 5.12).
    pub shear_xy: f64,
}

impl Moduli {
    /// The moduli of `c`.
    pub fn of(c: &Voigt) -> Self {
        let mut block = 0.0;
        let mut diagonal = 0.0;
        for (i, row) in c.iter().enumerate().take(3) {
            diagonal += row[i];
            block += row[..3].iter().sum::<f64>();
        }
        let off = block - diagonal;
        let shear_diagonal = c[3][3] + c[4][4] + c[5][5];
        Moduli {
            bulk: block / 9.0,
            shear: (diagonal - 0.5 * off + 3.0 * shear_diagonal) / 15.0,
            shear_xy: 0.25 * (c[0][0] + c[1][1] - c[0][1] - c[1][0]),
        }
    }
}

/// The result of [`Simulation::elastic_response`].
#[derive(Debug, Clone, PartialEq)]
pub struct ElasticResponse {
    /// Tangent stiffness with non-affine relaxation.
    pub stiffness: Voigt,
    /// Affine (Voigt, uniform strain) stiffness on the same contacts.
    pub affine_stiffness: Voigt,
    /// Stress of the retained contacts (eq. 5.4).
    pub stress: Mat3,
    /// Removed rattlers.
    pub removed: Vec<u32>,
    /// Contacts of the retained network.
    pub contacts: usize,
    /// Of which at the Coulomb limit μ_s f_n > 0 (treated as sticking).
    pub at_coulomb_limit: usize,
    pub solver: Solver,
    /// max |H − Hᵀ| / max |H|.
    pub asymmetry: f64,
    /// The six solves, in Voigt order.
    pub solves: Vec<SolveReport>,
}

impl ElasticResponse {
    /// Moduli with relaxation.
    pub fn moduli(&self) -> Moduli {
        Moduli::of(&self.stiffness)
    }
    /// Affine moduli.
    pub fn affine_moduli(&self) -> Moduli {
        Moduli::of(&self.affine_stiffness)
    }
}

/// The unit compression-positive strain of Voigt component `k` (engineering shear).
fn unit_strain(k: usize) -> Mat3 {
    let mut e = Mat3::zeros();
    match k {
        0..=2 => e[(k, k)] = 1.0,
        3 => (e[(1, 2)], e[(2, 1)]) = (0.5, 0.5),
        4 => (e[(0, 2)], e[(2, 0)]) = (0.5, 0.5),
        _ => (e[(0, 1)], e[(1, 0)]) = (0.5, 0.5),
    }
    e
}

/// The Voigt components of the symmetric part of `s`.
fn voigt(s: &Mat3) -> [f64; 6] {
    [
        s[(0, 0)],
        s[(1, 1)],
        s[(2, 2)],
        0.5 * (s[(1, 2)] + s[(2, 1)]),
        0.5 * (s[(0, 2)] + s[(2, 0)]),
        0.5 * (s[(0, 1)] + s[(1, 0)]),
    ]
}

impl Simulation {
    /// The tangent stiffness of the current state by linear response (module doc). The state
    /// should be relaxed (see [`Simulation::minimize_fire`]); it is not changed.
    pub fn elastic_response(&self, params: &ResponseParams) -> Result<ElasticResponse> {
        positive("rtol", params.rtol)?;
        if params.rtol >= 1.0 {
            return Err(invalid("rtol", format!("= {} must be < 1", params.rtol)));
        }
        let pool = Arc::clone(&self.pool);
        pool.install(|| {
            let net = Network::of(self)?;
            let h = Hessian::assemble(&net);
            let sys = System::new(&h.matrix, h.translations());
            let max_iter = if params.max_iter == 0 {
                (60 * sys.nodes()).max(MIN_PRODUCTS)
            } else {
                params.max_iter
            };
            let solver = if h.symmetric() {
                Solver::ConjugateGradients
            } else {
                Solver::Gmres
            };
            let mut stiffness = [[0.0; 6]; 6];
            let mut affine_stiffness = [[0.0; 6]; 6];
            let mut solves = Vec::with_capacity(6);
            for k in 0..6 {
                let e = -unit_strain(k);
                let g = h.load(&e);
                let (q, report) = match solver {
                    Solver::ConjugateGradients => cg::solve(&sys, &g, params.rtol, max_iter),
                    Solver::Gmres => gmres::solve(&sys, &g, params.rtol, max_iter),
                };
                let relaxed = voigt(&h.stress_change(&e, Some(&q)));
                let affine = voigt(&h.stress_change(&e, None));
                for i in 0..6 {
                    stiffness[i][k] = relaxed[i];
                    affine_stiffness[i][k] = affine[i];
                }
                solves.push(report);
            }
            Ok(ElasticResponse {
                stiffness,
                affine_stiffness,
                stress: h.stress(),
                removed: net.removed.clone(),
                contacts: net.contacts.len(),
                at_coulomb_limit: net.at_coulomb_limit(),
                solver,
                asymmetry: h.matrix.asymmetry(),
                solves,
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{
        Attraction, ContactModel, NormalModel, PairParams, PairTable, TangentialModel,
    };
    use crate::math::Vec3;
    use crate::measure;
    use crate::particles::ParticlesInit;
    use crate::periodic_box::{Boundary, PeriodicBox};
    use crate::simulation::StepParams;

    fn lcg(s: &mut u64) -> f64 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A 3×3×3 FCC crystal of spheres of radius ≈ 1 (±5 %) at nearest-neighbour distance 1.9,
    /// each centre moved by up to 0.02: every sphere keeps about twelve contacts, so the network
    /// has no rattler. A short run from random velocities loads the springs (μ = 10: none
    /// slides), then the velocities are set to zero.
    fn crystal(normal: NormalModel, tangential: TangentialModel, seed: u64) -> Simulation {
        crystal_of(normal, tangential, seed, [STICKING, STICKING])
    }

    /// μ_s of a pair in which no spring slides in the crystal's loading run.
    const STICKING: f64 = 10.0;

    /// The crystal with spheres of two materials, alternately, of friction `mu` (a pair has the
    /// smaller of its two, as `graindem.materials` mixes them).
    fn crystal_of(
        normal: NormalModel,
        tangential: TangentialModel,
        seed: u64,
        mu: [f64; 2],
    ) -> Simulation {
        let mut s = seed;
        let a = 1.9 * 2f64.sqrt();
        let basis = [
            [0.0, 0.0, 0.0],
            [0.5, 0.5, 0.0],
            [0.5, 0.0, 0.5],
            [0.0, 0.5, 0.5],
        ];
        let mut position = Vec::new();
        for x in 0..3 {
            for y in 0..3 {
                for z in 0..3 {
                    for b in basis {
                        let jitter = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s))
                            .map(|v| 0.04 * (v - 0.5));
                        position.push(
                            Vec3::new(x as f64 + b[0], y as f64 + b[1], z as f64 + b[2]) * a
                                + jitter,
                        );
                    }
                }
            }
        }
        let n = position.len();
        let radius: Vec<f64> = (0..n).map(|_| 1.0 + 0.1 * (lcg(&mut s) - 0.5)).collect();
        let velocity: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)).map(|v| 0.2 * (v - 0.5)))
            .collect();
        let (stiffness, kt) = match normal {
            NormalModel::Linear => (1e5, 2e4),
            NormalModel::Hertz => (2.4e4, 2e4),
        };
        let pair = |a: usize, b: usize| PairParams {
            stiffness,
            damping: 0.0,
            tangential_stiffness: kt,
            tangential_damping: 0.0,
            friction_static: mu[a].min(mu[b]),
            friction_dynamic: mu[a].min(mu[b]),
        };
        let table =
            PairTable::new(2, vec![pair(0, 0), pair(0, 1), pair(1, 0), pair(1, 1)]).unwrap();
        let init = ParticlesInit {
            position,
            velocity: velocity.clone(),
            angular_velocity: velocity,
            radius,
            mass: vec![8.0; n],
            material: (0..n as u32).map(|p| p % 2).collect(),
            fixed: vec![false; n],
        };
        let model = ContactModel {
            normal,
            tangential,
            attraction: Attraction::Allowed,
        };
        let cell = PeriodicBox::cuboid(3.0 * a, 3.0 * a, 3.0 * a).unwrap();
        let params = StepParams {
            dt: 1e-3,
            skin: 0.2,
            threads: 1,
            ..Default::default()
        };
        let mut sim = Simulation::new(
            init,
            Boundary::Periodic(cell),
            table,
            Some(model),
            vec![],
            params,
        )
        .unwrap();
        sim.run(30).unwrap();
        sim.set_velocities(vec![Vec3::zeros(); n]).unwrap();
        sim.set_angular_velocities(vec![Vec3::zeros(); n]).unwrap();
        sim
    }

    /// Forces, torques and stress after the box deforms by I + ε E and every particle moves by
    /// ε u and turns by ε θ (q = [u; θ]), through the engine's own force pass; the state is put
    /// back afterwards.
    fn moved(sim: &mut Simulation, e: &Mat3, q: &[Vec3], eps: f64) -> (Vec<Vec3>, Mat3) {
        let n = sim.particles.len();
        let before = sim.export_state();
        let h = *sim.boundary.periodic().unwrap().h();
        // The jump loads the sticking springs with the affine contact motion; the
        // non-affine motion q enters them through the velocities over one slip step.
        sim.deform_box_to((Mat3::identity() + e * eps) * h).unwrap();
        let dt = sim.params.dt;
        for p in 0..n {
            sim.particles.position[p] += q[p] * eps;
            sim.particles.velocity[p] = q[p] * (eps / dt);
            if q.len() > n {
                sim.particles.angular_velocity[p] = q[n + p] * (eps / dt);
            }
        }
        sim.slip_pending = true;
        sim.evaluate_particles(false, true, crate::simulation::Keep::Contacts)
            .unwrap();
        let mut out = sim.particles.force.clone();
        if q.len() > n {
            out.extend_from_slice(&sim.particles.torque);
        }
        let stress = measure::contact_stress(sim).unwrap();
        sim.import_state(before).unwrap();
        (out, stress)
    }

    /// The assembled H and g(E) and the stress change are the derivatives of the engine's
    /// forces and stress: −H q + g(E) = dF/dε and δσ(E, q) = dσ/dε, by central differences.
    /// Truncation is O(ε²/δ²) ≈ 1e-12 relative at ε = 1e-7 on overlaps δ ≈ 0.1; round-off:
    /// forces ≈ 1e4 carry absolute errors ≈ 1e-11, which over 2ε are 5e-5 against derivatives
    /// ≈ 1e4–1e5, ≈ 1e-9 relative. 1e-6 leaves room and still catches any missing term (each
    /// pre-force term is ≈ f/(k|l|) ≈ 5 % of the stiffness).
    fn check_linearisation(normal: NormalModel, tangential: TangentialModel) {
        check_linearisation_of(crystal(normal, tangential, 7));
    }

    fn check_linearisation_of(mut sim: Simulation) {
        let net = Network::of(&sim).unwrap();
        assert!(net.removed.is_empty(), "the crystal has no rattler");
        let h = Hessian::assemble(&net);
        if net.contacts.iter().any(|c| c.tangential_stiffness > 0.0) {
            assert!(!h.symmetric(), "the springs are loaded");
        }
        let mut s = 99;
        let nodes = h.matrix.nodes();
        let q: Vec<Vec3> = (0..nodes)
            .map(|_| Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)).map(|v| v - 0.5))
            .collect();
        let e = Mat3::new(0.3, -0.2, 0.5, 0.1, -0.7, 0.2, 0.4, 0.6, 0.2);
        let eps = 1e-7;
        let (fp, sp) = moved(&mut sim, &e, &q, eps);
        let (fm, sm) = moved(&mut sim, &e, &q, -eps);
        let mut hq = vec![Vec3::zeros(); nodes];
        h.matrix.apply(&q, &mut hq);
        let g = h.load(&e);
        let scale = hq.iter().map(|v| v.amax()).fold(0.0, f64::max);
        for k in 0..nodes {
            let fd = (fp[k] - fm[k]) / (2.0 * eps);
            let lr = g[k] - hq[k];
            assert!(
                (fd - lr).amax() < 1e-6 * scale,
                "node {k}: {fd:?} vs {lr:?}"
            );
        }
        let ds_fd = (sp - sm) / (2.0 * eps);
        let ds = h.stress_change(&e, Some(&q));
        assert!(
            (ds_fd - ds).amax() < 1e-6 * ds.amax(),
            "{ds_fd:?} vs {ds:?}"
        );
    }

    #[test]
    fn linearisation_matches_the_engine_linear_frictionless() {
        check_linearisation(NormalModel::Linear, TangentialModel::Frictionless);
    }

    #[test]
    fn linearisation_matches_the_engine_linear_with_loaded_springs() {
        check_linearisation(NormalModel::Linear, TangentialModel::Linear);
    }

    #[test]
    fn linearisation_matches_the_engine_hertz_mindlin_with_loaded_springs() {
        check_linearisation(NormalModel::Hertz, TangentialModel::Mindlin);
    }

    /// Glass-like spheres (μ = 10) mixed with frictionless ones: the pairs with μ_s = 0 (all
    /// but those of two glass-like spheres) slide at any tangential increment, so the engine's
    /// forces give them no tangential stiffness, and neither may the linearisation.
    #[test]
    fn linearisation_matches_the_engine_with_frictionless_pairs() {
        for tangential in [TangentialModel::Linear, TangentialModel::Mindlin] {
            let sim = crystal_of(NormalModel::Hertz, tangential, 7, [STICKING, 0.0]);
            let net = Network::of(&sim).unwrap();
            assert!(net.rotation);
            let (glass, slipping): (Vec<&network::NetworkContact>, Vec<_>) = net
                .contacts
                .iter()
                .partition(|c| c.i % 2 == 0 && c.j % 2 == 0);
            assert!(glass.iter().all(|c| c.tangential_stiffness > 0.0));
            assert!(!slipping.is_empty());
            assert!(slipping.iter().all(|c| c.tangential_stiffness == 0.0
                && c.tangential_force == Vec3::zeros()
                && !c.at_coulomb_limit));
            check_linearisation_of(sim);
        }
    }

    /// With μ_s = 0 for every pair a tangential law changes nothing: the response is the
    /// frictionless one, without rotations, to the bit.
    #[test]
    fn a_tangential_law_without_friction_responds_as_frictionless() {
        let params = ResponseParams::default();
        let frictionless = crystal_of(
            NormalModel::Hertz,
            TangentialModel::Frictionless,
            3,
            [0.0; 2],
        )
        .elastic_response(&params)
        .unwrap();
        for tangential in [TangentialModel::Linear, TangentialModel::Mindlin] {
            let sim = crystal_of(NormalModel::Hertz, tangential, 3, [0.0; 2]);
            assert!(!Network::of(&sim).unwrap().rotation);
            let r = sim.elastic_response(&params).unwrap();
            assert_eq!(r.stiffness, frictionless.stiffness);
            assert_eq!(r.at_coulomb_limit, 0);
        }
    }

    #[test]
    fn an_isotropic_tensor_gives_its_moduli() {
        let (lambda, mu) = (3.0, 2.0);
        let mut c = [[0.0; 6]; 6];
        for i in 0..3 {
            for (j, cij) in c[i].iter_mut().take(3).enumerate() {
                *cij = lambda + if i == j { 2.0 * mu } else { 0.0 };
            }
            c[3 + i][3 + i] = mu;
        }
        let m = Moduli::of(&c);
        assert!((m.bulk - (lambda + 2.0 * mu / 3.0)).abs() < 1e-14);
        assert!((m.shear - mu).abs() < 1e-14);
        assert!((m.shear_xy - mu).abs() < 1e-14);
    }
}
