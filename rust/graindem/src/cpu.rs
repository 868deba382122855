//! What the processor offers beyond the baseline the crate is compiled for, detected at run
//! time. The wheel is built for baseline x86-64; the hot loops that gain from wider vectors (the
//! lane kernel of the pair pass, the integrator sweep) are compiled again for AVX2 and for
//! AVX-512, and a simulation runs the widest version its processor has. The results do not
//! depend on the choice: Rust never fuses a multiply and an add on its own, so every version
//! performs the same IEEE operations in the same order (`tests/lane_kernel_parity.rs`).
//!
//! Also how long written data takes to pass between two cores ([`line_round_trip`]), which the
//! benchmarks print beside what a second thread gains.

use std::sync::atomic::{
    AtomicU64,
    Ordering::{Acquire, Release},
};
use std::time::{Duration, Instant};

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

/// The mean time a cache line takes to travel from one core to another and back, measured by
/// two threads that pass a counter on a line of its own to and fro `rounds` times (at least
/// once). Where the operating system runs the two threads on two cores this is the latency of
/// sharing written data between them. On a virtual machine whose hypervisor moves its two
/// virtual CPUs between nearby and distant physical cores it changes within seconds. In some
/// measurements a step of one simulation on two threads changed with it (at N = 4096, 1.7 times
/// the speed of one thread at ~100 ns, 0.85 times at 350–450 ns), in others not
/// (`docs/decisions.md`). The benchmarks print it beside their timings.
///
/// A waiting thread spins for a while and then yields, so that the measurement also ends on a
/// single core (where it then measures the scheduler). Errors only when the second thread
/// cannot be started.
pub fn line_round_trip(rounds: u32) -> std::io::Result<Duration> {
    let rounds = u64::from(rounds.max(1));
    let line = Line(AtomicU64::new(0));
    std::thread::scope(|scope| {
        let echo = std::thread::Builder::new().spawn_scoped(scope, || {
            for k in 0..rounds {
                wait_for(&line.0, 2 * k + 1);
                line.0.store(2 * k + 2, Release);
            }
        })?;
        let t0 = Instant::now();
        for k in 0..rounds {
            line.0.store(2 * k + 1, Release);
            wait_for(&line.0, 2 * k + 2);
        }
        let elapsed = t0.elapsed();
        echo.join()
            .map_err(|_| std::io::Error::other("the echo thread stopped early"))?;
        Ok(elapsed / rounds as u32)
    })
}

/// A counter alone on its cache line (and the adjacent line the prefetcher pairs with it).
#[repr(align(128))]
struct Line(AtomicU64);

/// Waits until `flag` holds `value`: spins, then yields the core.
fn wait_for(flag: &AtomicU64, value: u64) {
    let mut spins = 0u32;
    while flag.load(Acquire) != value {
        if spins < 4096 {
            spins += 1;
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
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

    #[test]
    fn a_round_trip_ends_and_takes_time() {
        for rounds in [0, 1, 1000] {
            let t = line_round_trip(rounds).unwrap();
            assert!(
                t > Duration::ZERO && t < Duration::from_millis(100),
                "{t:?}"
            );
        }
    }
}
