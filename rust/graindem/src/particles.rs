//! Per-particle state as structure-of-arrays (thesis §3.1): position, velocity, angular
//! velocity, radius, mass, moment of inertia (2/5 m r² for a solid sphere), material id, and the
//! force and torque of the last force evaluation. N is fixed once built.

use crate::error::{finite, invalid, positive, Result};
use crate::math::Vec3;

/// The particle arrays. `fixed` particles have infinite mass: they keep their velocity (a wall
/// at rest, or one driven at constant speed) whatever force acts on them.
#[derive(Debug, Clone, PartialEq)]
pub struct Particles {
    pub position: Vec<Vec3>,
    pub velocity: Vec<Vec3>,
    pub angular_velocity: Vec<Vec3>,
    pub force: Vec<Vec3>,
    pub torque: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inertia: Vec<f64>,
    pub material: Vec<u32>,
    pub fixed: Vec<bool>,
    /// 1/m, zero for fixed particles.
    pub(crate) inv_mass: Vec<f64>,
    /// 1/I, zero for fixed particles.
    pub(crate) inv_inertia: Vec<f64>,
}

/// What a caller supplies to build [`Particles`].
#[derive(Debug, Clone, Default)]
pub struct ParticlesInit {
    pub position: Vec<Vec3>,
    pub velocity: Vec<Vec3>,
    pub angular_velocity: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub material: Vec<u32>,
    pub fixed: Vec<bool>,
}

fn check_len(field: &str, len: usize, n: usize) -> Result<()> {
    if len == n {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("has length {len}, expected {n} (one per particle: the length of radius)"),
        ))
    }
}

/// Checks that every component of `v` is finite, naming the first that is not. (Names are
/// formatted only for a failed check: formatting one per component cost the set-up of 10⁶
/// particles seconds.)
pub(crate) fn check_finite_vectors(field: &str, v: &[Vec3]) -> Result<()> {
    for (i, x) in v.iter().enumerate() {
        for (a, &c) in x.iter().enumerate() {
            finite(|| format!("{field}[{i}][{a}]"), c)?;
        }
    }
    Ok(())
}

impl Particles {
    /// Validates and builds the arrays; `n_materials` bounds the material ids.
    pub fn new(init: ParticlesInit, n_materials: usize) -> Result<Self> {
        let n = init.radius.len();
        if n == 0 {
            return Err(invalid("radius", "needs at least one particle"));
        }
        check_len("position", init.position.len(), n)?;
        check_len("velocity", init.velocity.len(), n)?;
        check_len("angular_velocity", init.angular_velocity.len(), n)?;
        check_len("mass", init.mass.len(), n)?;
        check_len("material", init.material.len(), n)?;
        check_len("fixed", init.fixed.len(), n)?;
        for i in 0..n {
            positive(|| format!("radius[{i}]"), init.radius[i])?;
            positive(|| format!("mass[{i}]"), init.mass[i])?;
            if init.material[i] as usize >= n_materials {
                return Err(invalid(
                    format!("material[{i}]"),
                    format!(
                        "= {} is not a known material id (0..{})",
                        init.material[i], n_materials
                    ),
                ));
            }
        }
        check_finite_vectors("position", &init.position)?;
        check_finite_vectors("velocity", &init.velocity)?;
        check_finite_vectors("angular_velocity", &init.angular_velocity)?;
        let inertia: Vec<f64> = (0..n)
            .map(|i| 0.4 * init.mass[i] * init.radius[i] * init.radius[i])
            .collect();
        for i in 0..n {
            // The kick divides by m and I: both inverses must be finite numbers.
            if !(1.0 / init.mass[i]).is_finite() {
                return Err(invalid(
                    format!("mass[{i}]"),
                    format!("= {:e} is too small: 1/m overflows", init.mass[i]),
                ));
            }
            if !(inertia[i].is_finite() && inertia[i] > 0.0 && (1.0 / inertia[i]).is_finite()) {
                return Err(invalid(
                    format!("radius[{i}]"),
                    format!(
                        "= {:e} with mass {:e} gives a moment of inertia 2/5 m r² = {:e} \
                         outside the floating-point range",
                        init.radius[i], init.mass[i], inertia[i]
                    ),
                ));
            }
        }
        let inv_mass = (0..n)
            .map(|i| {
                if init.fixed[i] {
                    0.0
                } else {
                    1.0 / init.mass[i]
                }
            })
            .collect();
        let inv_inertia = (0..n)
            .map(|i| if init.fixed[i] { 0.0 } else { 1.0 / inertia[i] })
            .collect();
        Ok(Particles {
            position: init.position,
            velocity: init.velocity,
            angular_velocity: init.angular_velocity,
            force: vec![Vec3::zeros(); n],
            torque: vec![Vec3::zeros(); n],
            radius: init.radius,
            mass: init.mass,
            inertia,
            material: init.material,
            fixed: init.fixed,
            inv_mass,
            inv_inertia,
        })
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.radius.len()
    }

    /// Always false: a scene has at least one particle.
    pub fn is_empty(&self) -> bool {
        self.radius.is_empty()
    }

    /// Largest radius.
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().cloned().fold(0.0, f64::max)
    }

    /// Total volume of the spheres, Σ 4/3 π r³.
    pub fn solid_volume(&self) -> f64 {
        self.radius
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
            .sum()
    }
}
