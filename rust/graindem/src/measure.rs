//! Measurements as pure functions of a [`Simulation`] (thesis §5.2, eqs. 3.10, 5.4–5.5).

use crate::contact::{HertzKuwabaraKono, LinearSpringDashpot, NormalLaw, NormalModel};
use crate::error::{invalid, Result};
use crate::forces::ContactRecord;
use crate::math::{Mat3, Vec3};
use crate::neighbor::image_of;
use crate::periodic_box::Boundary;
use crate::simulation::Simulation;

/// Energies of the current state [energy].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Energies {
    /// Σ ½ m |v|² over mobile particles (v relative to the affine field).
    pub kinetic_translational: f64,
    /// Σ ½ I |ω|² over mobile particles.
    pub kinetic_rotational: f64,
    /// Normal elastic energy: Σ ½ k δ² (linear) or Σ (2/5) k_H δ^{5/2} (Hertz, eq. 3.10).
    pub elastic_normal: f64,
    /// Tangential springs: Σ ½ k_t |ξ|² with the current k_t, over the pairs with μ_s > 0
    /// (`TangentialModel::sticking_stiffness`: the springs of the others exert no force).
    pub elastic_tangential: f64,
    /// Bonded springs: Σ ½ k (|l| − l₀)².
    pub bonded: f64,
}

impl Energies {
    /// Sum of all parts.
    pub fn total(&self) -> f64 {
        self.kinetic_translational
            + self.kinetic_rotational
            + self.elastic_normal
            + self.elastic_tangential
            + self.bonded
    }
}

/// One overlapping pair of the last force evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub i: u32,
    pub j: u32,
    /// Branch vector l = x_i − x_j (with image).
    pub branch: Vec3,
    pub overlap: f64,
    /// Scalar normal force (positive = repulsive), dashpot included.
    pub normal_force: f64,
    /// Total force on i.
    pub force: Vec3,
    /// Tangential spring ξ (zero when frictionless).
    pub spring: Vec3,
}

/// The overlapping pairs of the last force evaluation, sorted by (i, j), one at a time (no
/// buffer: the export to Python and the sums below read each once).
pub fn contacts(sim: &Simulation) -> impl ExactSizeIterator<Item = Contact> + '_ {
    let p = sim.particles();
    let periodic = sim.boundary().periodic();
    sim.contact_records().iter().map(move |c| {
        let mut branch = p.position[c.i as usize] - p.position[c.j as usize];
        if let Some(b) = periodic {
            branch += b.image_offset(image_of(c.image));
        }
        Contact {
            i: c.i,
            j: c.j,
            branch,
            overlap: c.force.overlap,
            normal_force: c.force.normal_force,
            force: c.force.force,
            spring: c.spring,
        }
    })
}

/// Divisors that take each value to the units a [`ContactSums`] is reported in (the Python
/// module passes its SI scales): every value is divided by its scale before it enters a sum,
/// as numpy divides the exported arrays, so that the sums equal numpy's of the converted
/// contacts bit for bit (`tests/test_measure.py`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    pub length: f64,
    pub force: f64,
}

impl Scales {
    /// The engine's own units.
    pub const ENGINE: Self = Self {
        length: 1.0,
        force: 1.0,
    };
}

/// What a measurement sums over the contacts of the last force evaluation (thesis §5.2), taken
/// in one pass over the contact records, without exporting them.
///
/// The tensors are summed entry by entry in list order from zero, which is the order of
/// `np.einsum("ka,kb->ab", …)`; the means by numpy's pairwise summation ([`pairwise_sum`]).
/// A measurement that reads these is therefore the one computed from the exported arrays, to
/// the bit; that matters because the pressure steers the servo and the target-pressure search,
/// so its round-off is part of a preparation's trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactSums {
    /// Number of contacts M.
    pub count: usize,
    /// Σ_c l^c ⊗ f^c [length·force]: V σ of eq. 5.4 (l = x_i − x_j, f the force on i).
    pub branch_force: Mat3,
    /// Σ_c (V_i + V_j) n^c ⊗ n^c [volume]: V F of eq. 5.6, n = l/|l| with
    /// |l| = √((l_x² + l_y²) + l_z²) (numpy's `norm(…, axis=1)`).
    pub fabric: Mat3,
    /// Largest overlap [length]; 0 without contacts.
    pub max_overlap: f64,
    /// Mean overlap [length]; 0 without contacts.
    pub mean_overlap: f64,
    /// Mean scalar normal force f_n [force], dashpot included; 0 without contacts.
    pub mean_normal_force: f64,
    /// Mean of |f_n| [force], the scale of the unbalanced-force ratio; 0 without contacts.
    pub mean_abs_normal_force: f64,
    /// Contacts per particle.
    pub contact_numbers: Vec<u32>,
}

/// The [`ContactSums`] of `sim` in the units of `scales`, with `particle_volume[p]` the volume
/// of particle p in those units (V^P of eq. 5.6). Fails when `particle_volume` does not hold one
/// value per particle.
pub fn contact_sums(
    sim: &Simulation,
    scales: Scales,
    particle_volume: &[f64],
) -> Result<ContactSums> {
    let n = sim.particles().len();
    if particle_volume.len() != n {
        return Err(invalid(
            "particle_volume",
            format!("has {} values for {n} particles", particle_volume.len()),
        ));
    }
    let records = sim.contact_records();
    let mut branch_force = Mat3::zeros();
    let mut fabric = Mat3::zeros();
    let mut contact_numbers = vec![0u32; n];
    let mut max_overlap = f64::NEG_INFINITY;
    for c in contacts(sim) {
        let l = c.branch.map(|x| x / scales.length);
        let f = c.force.map(|x| x / scales.force);
        let length = ((l[0] * l[0] + l[1] * l[1]) + l[2] * l[2]).sqrt();
        let normal = l.map(|x| x / length);
        let weighted = normal * (particle_volume[c.i as usize] + particle_volume[c.j as usize]);
        for a in 0..3 {
            for b in 0..3 {
                branch_force[(a, b)] += l[a] * f[b];
                fabric[(a, b)] += weighted[a] * normal[b];
            }
        }
        let overlap = c.overlap / scales.length;
        if overlap > max_overlap || overlap.is_nan() {
            max_overlap = overlap;
        }
        contact_numbers[c.i as usize] += 1;
        contact_numbers[c.j as usize] += 1;
    }
    let count = records.len();
    let mean = |value: fn(&ContactRecord, Scales) -> f64| {
        if count == 0 {
            0.0
        } else {
            pairwise_sum(0, count, &|k| value(&records[k], scales)) / count as f64
        }
    };
    Ok(ContactSums {
        count,
        branch_force,
        fabric,
        max_overlap: if count == 0 { 0.0 } else { max_overlap },
        mean_overlap: mean(|c, s| c.force.overlap / s.length),
        mean_normal_force: mean(|c, s| c.force.normal_force / s.force),
        mean_abs_normal_force: mean(|c, s| (c.force.normal_force / s.force).abs()),
        contact_numbers,
    })
}

/// Σ x(k) for k in `lo..lo + n` by numpy's pairwise summation, the order in which `np.sum`
/// and `np.mean` add a contiguous float64 array: below 8 terms one by one from zero; up to 128,
/// eight running sums over the terms in steps of eight, combined as
/// ((r₀ + r₁) + (r₂ + r₃)) + ((r₄ + r₅) + (r₆ + r₇)), then the rest one by one; beyond, the two
/// halves (the first a multiple of 8 long) summed so and added.
fn pairwise_sum<F: Fn(usize) -> f64>(lo: usize, n: usize, x: &F) -> f64 {
    if n < 8 {
        return (lo..lo + n).fold(0.0, |s, k| s + x(k));
    }
    if n > 128 {
        let half = n / 2 - (n / 2) % 8;
        return pairwise_sum(lo, half, x) + pairwise_sum(lo + half, n - half, x);
    }
    let mut r: [f64; 8] = std::array::from_fn(|j| x(lo + j));
    let whole = n - n % 8;
    for block in (8..whole).step_by(8) {
        for (j, rj) in r.iter_mut().enumerate() {
            *rj += x(lo + block + j);
        }
    }
    let combined = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    (whole..n).fold(combined, |s, k| s + x(lo + k))
}

/// The rattlers of the contacts of the last force evaluation ([`crate::rattlers`]) and the
/// number of contacts between particles that are not rattlers.
pub fn rattlers(sim: &Simulation, z_min: usize) -> (Vec<bool>, usize) {
    let pairs: Vec<(u32, u32)> = sim.contact_records().iter().map(|c| (c.i, c.j)).collect();
    let rattler = crate::rattlers::rattlers(sim.particles().len(), &pairs, z_min);
    let kept = pairs
        .iter()
        .filter(|&&(i, j)| !rattler[i as usize] && !rattler[j as usize])
        .count();
    (rattler, kept)
}

/// Energies of the current state.
pub fn energies(sim: &Simulation) -> Energies {
    let p = sim.particles();
    let mut e = Energies::default();
    for i in 0..p.len() {
        if p.fixed[i] {
            continue;
        }
        e.kinetic_translational += 0.5 * p.mass[i] * p.velocity[i].norm_squared();
        e.kinetic_rotational += 0.5 * p.inertia[i] * p.angular_velocity[i].norm_squared();
    }
    if let Some(model) = sim.model() {
        for c in contacts(sim) {
            let (i, j) = (c.i as usize, c.j as usize);
            let (ri, rj) = (p.radius[i], p.radius[j]);
            let d_eff = 4.0 * ri * rj / (ri + rj);
            let pp = sim.table().get(p.material[i], p.material[j]);
            e.elastic_normal += match model.normal {
                NormalModel::Linear => LinearSpringDashpot::energy(pp, c.overlap, d_eff),
                NormalModel::Hertz => HertzKuwabaraKono::energy(pp, c.overlap, d_eff),
            };
            let kt = model.tangential.sticking_stiffness(pp, c.overlap, d_eff);
            e.elastic_tangential += 0.5 * kt * c.spring.norm_squared();
        }
    }
    for b in sim.bonds() {
        let (i, j) = (b.i as usize, b.j as usize);
        let mut l = p.position[i] - p.position[j];
        if let Boundary::Periodic(bx) = sim.boundary() {
            l += bx.image_offset(bx.minimum_image_shift(&p.position[i], &p.position[j]));
        }
        e.bonded += b.energy(&l);
    }
    e
}

/// Contact stress σ = (1/V) Σ_c l^c ⊗ f^c (eq. 5.4), compression positive; `None` in an open
/// domain (no volume).
pub fn contact_stress(sim: &Simulation) -> Option<Mat3> {
    let b = sim.boundary().periodic()?;
    let mut s = Mat3::zeros();
    for c in contacts(sim) {
        s += c.branch * c.force.transpose();
    }
    Some(s / b.volume())
}

/// Kinetic stress (1/V) Σ m v ⊗ v of the fluctuating velocities.
pub fn kinetic_stress(sim: &Simulation) -> Option<Mat3> {
    let b = sim.boundary().periodic()?;
    let p = sim.particles();
    let mut s = Mat3::zeros();
    for i in 0..p.len() {
        s += p.velocity[i] * p.velocity[i].transpose() * p.mass[i];
    }
    Some(s / b.volume())
}

/// Volume fraction ν = Σ V_i / V (eq. 5.1).
pub fn volume_fraction(sim: &Simulation) -> Option<f64> {
    let b = sim.boundary().periodic()?;
    Some(sim.particles.solid_volume() / b.volume())
}

/// Total linear momentum Σ m v of mobile particles.
pub fn momentum(sim: &Simulation) -> Vec3 {
    let p = sim.particles();
    (0..p.len())
        .filter(|&i| !p.fixed[i])
        .map(|i| p.velocity[i] * p.mass[i])
        .fold(Vec3::zeros(), |a, b| a + b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairwise_sum_groups_by_eights() {
        // 1 followed by fifteen halves of its ulp (2⁻⁵³). One by one, every addition ties and
        // rounds back to 1. Pairwise: r₀ = 1 + 2⁻⁵³ = 1 (tie to even), r₁..r₇ = 2⁻⁵² each,
        // ((r₀ + r₁) + (r₂ + r₃)) + ((r₄ + r₅) + (r₆ + r₇)) = 1 + 7·2⁻⁵², all exact.
        let half_ulp = f64::EPSILON / 2.0;
        let x = |k: usize| if k == 0 { 1.0 } else { half_ulp };
        assert_eq!((0..16).fold(0.0, |s, k| s + x(k)), 1.0);
        assert_eq!(pairwise_sum(0, 16, &x), 1.0 + 7.0 * f64::EPSILON);
        // Below eight terms the sum is the plain one; integers are exact at any length.
        assert_eq!(pairwise_sum(0, 7, &x), 1.0);
        for n in [0, 1, 9, 127, 128, 129, 1000, 4099] {
            assert_eq!(
                pairwise_sum(0, n, &|k| k as f64),
                (n * n.max(1) - n) as f64 / 2.0
            );
        }
    }
}
