//! Per-material-pair contact parameters, mixed once at set-up (in the Python layer, from SI
//! material records and eq. 3.7) and looked up per contact by (material_i, material_j).

use crate::error::{invalid, non_negative, Result};

/// Parameters of one material pair. Which fields matter depends on the [`super::ContactModel`]:
/// - `stiffness`: linear law k [force/length], or Hertz E* [force/length²] (k_H = E* sqrt(d_eff));
/// - `damping`: linear γ [mass/time], or Hertz η_H [mass/(time·length)] (γ_H = η_H sqrt(d_eff));
/// - `tangential_stiffness`: k_t [force/length] (linear), or the Mindlin factor [force/length²];
/// - `tangential_damping`: γ_t [mass/time];
/// - `friction_static`, `friction_dynamic`: μ_s ≥ μ_d ≥ 0.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairParams {
    pub stiffness: f64,
    pub damping: f64,
    pub tangential_stiffness: f64,
    pub tangential_damping: f64,
    pub friction_static: f64,
    pub friction_dynamic: f64,
}

impl PairParams {
    fn validate(&self, at: &str) -> Result<()> {
        if !(self.stiffness.is_finite() && self.stiffness > 0.0) {
            return Err(invalid(
                format!("stiffness{at}"),
                format!("= {} must be finite and > 0", self.stiffness),
            ));
        }
        non_negative(|| format!("damping{at}"), self.damping)?;
        non_negative(
            || format!("tangential_stiffness{at}"),
            self.tangential_stiffness,
        )?;
        non_negative(
            || format!("tangential_damping{at}"),
            self.tangential_damping,
        )?;
        non_negative(|| format!("friction_static{at}"), self.friction_static)?;
        non_negative(|| format!("friction_dynamic{at}"), self.friction_dynamic)?;
        if self.friction_dynamic > self.friction_static {
            return Err(invalid(
                format!("friction_dynamic{at}"),
                format!(
                    "= {} must not exceed friction_static = {}",
                    self.friction_dynamic, self.friction_static
                ),
            ));
        }
        Ok(())
    }
}

/// Symmetric table of [`PairParams`] for M materials.
#[derive(Debug, Clone, PartialEq)]
pub struct PairTable {
    n_materials: usize,
    params: Vec<PairParams>,
}

impl PairTable {
    /// Builds the table from a row-major M×M array; it must be symmetric.
    pub fn new(n_materials: usize, params: Vec<PairParams>) -> Result<Self> {
        if n_materials == 0 {
            return Err(invalid("pair_table", "needs at least one material"));
        }
        if params.len() != n_materials * n_materials {
            return Err(invalid(
                "pair_table",
                format!(
                    "has {} entries, expected {} ({}×{})",
                    params.len(),
                    n_materials * n_materials,
                    n_materials,
                    n_materials
                ),
            ));
        }
        for a in 0..n_materials {
            for b in 0..n_materials {
                let p = &params[a * n_materials + b];
                p.validate(&format!("[{a}][{b}]"))?;
                if *p != params[b * n_materials + a] {
                    return Err(invalid(
                        format!("pair_table[{a}][{b}]"),
                        "must equal pair_table[b][a] (the table is symmetric)",
                    ));
                }
            }
        }
        Ok(PairTable {
            n_materials,
            params,
        })
    }

    /// A table of one material.
    pub fn single(p: PairParams) -> Result<Self> {
        Self::new(1, vec![p])
    }

    /// Number of materials.
    pub fn n_materials(&self) -> usize {
        self.n_materials
    }

    /// Parameters of the pair (a, b).
    #[inline]
    pub fn get(&self, a: u32, b: u32) -> &PairParams {
        &self.params[a as usize * self.n_materials + b as usize]
    }

    /// All entries, row-major.
    pub fn entries(&self) -> &[PairParams] {
        &self.params
    }
}
