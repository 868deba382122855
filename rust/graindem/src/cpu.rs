//! What the processor offers beyond the baseline the crate is compiled for, detected at run
//! time. The wheel is built for baseline x86-64; the hot loops that gain from wider vectors (the
//! lane kernel of the pair pass, the integrator sweep) are compiled again for AVX2 and for
//! AVX-512, and a simulation runs the widest version its processor has. The results do not
//! depend on the choice: Rust never fuses a multiply and an add on its own, so every version
//! performs the same IEEE operations in the same order (`tests/lane_kernel_parity.rs`).

/// A set of vector instructions the hot loops are compiled for, from the narrowest.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum VectorUnit {
    /// The crate's own target: SSE2 on x86-64, whatever the target has elsewhere.
    Baseline,
    /// AVX2: four `f64` per register.
    Avx2,
    /// AVX-512 F, DQ and VL: eight `f64` per register.
    Avx512,
}

impl VectorUnit {
    /// Every unit, narrowest first.
    pub const ALL: [VectorUnit; 3] = [VectorUnit::Baseline, VectorUnit::Avx2, VectorUnit::Avx512];

    /// The widest unit this processor has.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("avx512dq") && has!("avx512vl") {
                return VectorUnit::Avx512;
            }
            if has!("avx2") {
                return VectorUnit::Avx2;
            }
        }
        VectorUnit::Baseline
    }

    /// `self`, or the widest unit this processor has where that is narrower: never a unit the
    /// processor lacks, so code compiled for the result may run. (The detection is cached by
    /// the standard library: an atomic load per call.)
    pub fn at_most(self) -> Self {
        self.min(Self::detect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capped_unit_never_exceeds_what_the_processor_has() {
        let widest = VectorUnit::detect();
        for u in VectorUnit::ALL {
            assert!(u.at_most() <= widest);
            assert!(u.at_most() <= u);
            assert_eq!(u.at_most(), u.min(widest));
        }
        assert_eq!(widest.at_most(), widest);
        assert_eq!(VectorUnit::Baseline.at_most(), VectorUnit::Baseline);
    }
}
