//! Hertz normal law with Kuwabara–Kono damping, thesis eq. 3.12 (Kuwabara & Kono 1987):
//!
//! f_n = k_H δ^{3/2} + γ_H δ^{1/2} δ̇,  k_H = E* sqrt(d_eff),  γ_H = η_H sqrt(d_eff),
//!
//! with d_eff = 4 R_i R_j/(R_i + R_j) and E* of eq. 3.7 [force/length²]
//! (E* = 2G/(3(1−ν)) for one species, which equals (2/3)·E/(2(1−ν²)); hence
//! k_H = (4/3) E_eff sqrt(R_eff), the textbook Hertz stiffness of Johnson 1985), and η_H
//! [mass/(time·length)]. The stored energy is (2/5) k_H δ^{5/2} (eq. 3.10) and the undamped
//! collision lasts t_c = 3.2181 (m_ij/k_H)^{2/5} v^{−1/5} (eq. 3.9 rounds the constant to 3.21).

use super::{NormalLaw, PairParams};

/// The Hertz–Kuwabara–Kono law; `stiffness` = E*, `damping` = η_H in [`PairParams`].
#[derive(Debug, Clone, Copy, Default)]
pub struct HertzKuwabaraKono;

impl NormalLaw for HertzKuwabaraKono {
    #[inline(always)]
    fn force(p: &PairParams, delta: f64, delta_dot: f64, d_eff: f64) -> f64 {
        let root = (d_eff * delta).sqrt();
        root * (p.stiffness * delta + p.damping * delta_dot)
    }

    /// (3/2) k_H δ^{1/2}.
    #[inline(always)]
    fn stiffness(p: &PairParams, delta: f64, d_eff: f64) -> f64 {
        1.5 * p.stiffness * (d_eff * delta).sqrt()
    }

    /// (2/5) k_H δ^{5/2}.
    #[inline(always)]
    fn energy(p: &PairParams, delta: f64, d_eff: f64) -> f64 {
        0.4 * p.stiffness * (d_eff * delta).sqrt() * delta * delta
    }
}

/// The constant of the undamped Hertz collision time t_c = C (m_ij/k_H)^{2/5} v^{−1/5}:
/// C = 2 (5/4)^{2/5} ∫₀¹ dx/sqrt(1 − x^{5/2}) = (4/5)(5/4)^{2/5} sqrt(π) Γ(2/5)/Γ(9/10)
/// = 3.21807 (Johnson 1985 §11.1; the thesis's eq. 3.9 rounds it to 3.21).
pub const HERTZ_DURATION_CONSTANT: f64 = 3.218_065_459_719_043_5;

/// Undamped Hertz collision time for reduced mass `m_ij`, k_H and normal approach speed `v`.
pub fn contact_time(k_h: f64, m_ij: f64, v: f64) -> f64 {
    HERTZ_DURATION_CONSTANT * (m_ij / k_h).powf(0.4) * v.powf(-0.2)
}

/// Largest overlap of an undamped collision from the energy balance
/// ½ m_ij v² = (2/5) k_H δ_max^{5/2}: δ_max = (5 m_ij v²/(4 k_H))^{2/5}.
pub fn max_overlap(k_h: f64, m_ij: f64, v: f64) -> f64 {
    (5.0 * m_ij * v * v / (4.0 * k_h)).powf(0.4)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// C = 2 (5/4)^{2/5} ∫₀¹ dx / sqrt(1 − x^{5/2}); integrate with the substitution
    /// x = 1 − u² that removes the end-point singularity, Simpson on u ∈ [0, 1].
    #[test]
    fn duration_constant_matches_its_integral() {
        let n = 20000;
        let h = 1.0 / n as f64;
        let f = |u: f64| {
            let x: f64 = 1.0 - u * u;
            let d = 1.0 - x.powf(2.5);
            if u == 0.0 {
                // limit of 2u / sqrt(1 − (1−u²)^{5/2}) as u → 0: 2u/sqrt(2.5 u²) = 2/sqrt(2.5)
                2.0 / 2.5f64.sqrt()
            } else {
                2.0 * u / d.sqrt()
            }
        };
        let mut s = f(0.0) + f(1.0);
        for k in 1..n {
            let w = if k % 2 == 1 { 4.0 } else { 2.0 };
            s += w * f(k as f64 * h);
        }
        let integral = s * h / 3.0;
        let c = 2.0 * 1.25f64.powf(0.4) * integral;
        assert!((c - HERTZ_DURATION_CONSTANT).abs() < 1e-6, "C = {c}");
    }

    #[test]
    fn force_is_minus_the_energy_gradient() {
        let p = PairParams {
            stiffness: 2.4167e4,
            ..Default::default()
        };
        let d_eff = 2.0;
        for &delta in &[1e-4, 1e-3, 1e-2] {
            let h = delta * 1e-5;
            let de = (HertzKuwabaraKono::energy(&p, delta + h, d_eff)
                - HertzKuwabaraKono::energy(&p, delta - h, d_eff))
                / (2.0 * h);
            let f = HertzKuwabaraKono::force(&p, delta, 0.0, d_eff);
            assert!((de - f).abs() < 1e-8 * f.abs(), "{de} vs {f}");
            let dk = (HertzKuwabaraKono::force(&p, delta + h, 0.0, d_eff)
                - HertzKuwabaraKono::force(&p, delta - h, 0.0, d_eff))
                / (2.0 * h);
            let k = HertzKuwabaraKono::stiffness(&p, delta, d_eff);
            assert!((dk - k).abs() < 1e-8 * k, "{dk} vs {k}");
        }
    }
}
