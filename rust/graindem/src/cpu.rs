//! What the processor offers beyond the baseline the crate is compiled for, detected at run
//! time. The wheel is built for baseline x86-64; the hot loops that gain from wider vectors are
//! compiled a second time for AVX2 and chosen here. The results do not depend on the choice:
//! Rust never fuses a multiply and an add on its own, so both versions perform the same IEEE
//! operations in the same order.

/// Whether the processor has AVX2 (x86-64 only).
pub(crate) fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
