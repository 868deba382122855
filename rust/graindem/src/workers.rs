//! The threads a simulation's parallel loops run on.
//!
//! With two or more threads a simulation owns a rayon pool, and every call into the engine hands
//! its work to the pool's threads and waits for them. With one thread that hand-off is all the
//! pool would add: the caller sleeps while a worker wakes, runs the same loops in the same order,
//! wakes the caller and spins down. On a virtual machine each of those wake-ups is a futex call
//! through the hypervisor, and a scene of a few hundred particles, whose step takes tens of µs,
//! is driven by protocols that call the engine every few steps (servo, FIRE, probes): a study at
//! N = 100 spent 39 s in the kernel and 10 s in its own code (`docs/decisions.md`). So a
//! one-thread simulation runs its loops on the calling thread, inside a one-thread pool whose
//! only worker is that thread (built once per thread, `ThreadPoolBuilder::use_current_thread`),
//! so that the loops' `par_iter` stay on it. What is computed does not depend on where it runs:
//! the loops are the same, and with any thread count they add in the same order (`reduce.rs`).
//! A scene of at most one pair-pass block ([`block_size`]) does so too when the thread
//! count is left to the engine: its pair pass is a single task, which no second thread can
//! share.

use std::sync::OnceLock;

use rayon::{ThreadPool, ThreadPoolBuildError, ThreadPoolBuilder};

use crate::neighbor::block_size;

thread_local! {
    /// A pool of one thread whose worker is the current thread (`None` when this thread is
    /// already a worker of another pool). Built on first use, kept until the thread ends: rayon
    /// cannot release a thread from such a pool, so there is at most one per thread.
    static CALLER: Option<ThreadPool> =
        ThreadPoolBuilder::new().num_threads(1).use_current_thread().build().ok();
}

/// Where a simulation's parallel loops run.
pub struct Workers {
    kind: Kind,
}

enum Kind {
    /// The pool's threads (two or more).
    Pool(ThreadPool),
    /// The calling thread; on a thread that cannot host its own pool, an ordinary pool of one
    /// thread, built when first needed.
    Caller(OnceLock<ThreadPool>),
}

impl Workers {
    /// `threads` workers for a scene of `particles`; 0 means as rayon chooses
    /// (`RAYON_NUM_THREADS`, else one per logical CPU), except that a scene of at most one
    /// block runs on the calling thread.
    pub fn new(threads: usize, particles: usize) -> Result<Self, ThreadPoolBuildError> {
        let one_block = threads == 0 && particles <= block_size(particles);
        let kind = if one_block || resolved(threads) == 1 {
            Kind::Caller(OnceLock::new())
        } else {
            Kind::Pool(ThreadPoolBuilder::new().num_threads(threads).build()?)
        };
        Ok(Workers { kind })
    }

    /// Number of threads the loops run on.
    pub fn threads(&self) -> usize {
        match &self.kind {
            Kind::Pool(p) => p.current_num_threads(),
            Kind::Caller(_) => 1,
        }
    }

    /// Runs `op` where the loops run: its `par_iter`s use these workers.
    pub fn install<R: Send>(&self, op: impl FnOnce() -> R + Send) -> R {
        match &self.kind {
            Kind::Pool(p) => p.install(op),
            Kind::Caller(fallback) => {
                let mut op = Some(op);
                let inline = CALLER.try_with(|caller| {
                    caller
                        .as_ref()
                        .map(|c| c.install(op.take().expect("runs once")))
                });
                match inline {
                    Ok(Some(r)) => r,
                    // This thread is a worker elsewhere, or is ending: one ordinary thread.
                    _ => fallback
                        .get_or_init(|| one_thread_pool().expect("a pool of one thread"))
                        .install(op.take().expect("runs once")),
                }
            }
        }
    }
}

fn one_thread_pool() -> Result<ThreadPool, ThreadPoolBuildError> {
    ThreadPoolBuilder::new().num_threads(1).build()
}

/// The thread count rayon gives a pool asked for `threads` (0: `RAYON_NUM_THREADS` when it is
/// a positive integer, else the logical CPUs).
fn resolved(threads: usize) -> usize {
    if threads > 0 {
        return threads;
    }
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::MIN_BLOCK;
    use rayon::prelude::*;

    #[test]
    fn one_thread_runs_on_the_caller_and_many_on_the_pool() {
        let caller = std::thread::current().id();
        let one = Workers::new(1, 4096).unwrap();
        assert_eq!(one.threads(), 1);
        let ids: Vec<_> = one.install(|| {
            (0..64)
                .into_par_iter()
                .map(|_| std::thread::current().id())
                .collect()
        });
        assert!(ids.iter().all(|&id| id == caller));
        assert_eq!(one.install(rayon::current_num_threads), 1);

        let two = Workers::new(2, 4096).unwrap();
        assert_eq!(two.threads(), 2);
        let on_pool = two.install(|| std::thread::current().id());
        assert_ne!(on_pool, caller);
        assert_eq!(two.install(rayon::current_num_threads), 2);
    }

    #[test]
    fn a_scene_of_one_block_runs_on_the_caller_unless_told_otherwise() {
        assert_eq!(Workers::new(0, MIN_BLOCK).unwrap().threads(), 1);
        assert_eq!(Workers::new(2, MIN_BLOCK).unwrap().threads(), 2);
        assert_eq!(
            Workers::new(0, MIN_BLOCK + 1).unwrap().threads(),
            resolved(0)
        );
    }

    #[test]
    fn one_thread_workers_nest_and_work_from_inside_another_pool() {
        let one = Workers::new(1, 4096).unwrap();
        let other = Workers::new(1, 4096).unwrap();
        // Two one-thread simulations on the same thread share its pool, even nested.
        assert_eq!(one.install(|| other.install(|| 7)), 7);
        // A thread that is a worker of another pool cannot host its own: the fallback runs.
        let two = Workers::new(2, 4096).unwrap();
        let sum: u64 = two.install(|| one.install(|| (0..1000u64).into_par_iter().sum()));
        assert_eq!(sum, 499_500);
    }
}
