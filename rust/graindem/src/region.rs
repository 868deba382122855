//! The end of a parallel region without a sleeping worker.
//!
//! A step runs two parallel regions over the particles (the integrator sweep and the pair pass),
//! each split into a fixed number of tasks. When the worker that owns a region runs out of tasks
//! while another worker still runs the last one, rayon lets it retry about thirty times and then
//! puts it to sleep until that task is done; on a virtual machine waking it again took 45–80 µs
//! (median) at N = 4096, a tenth of a step on two threads. The same happens to the other worker
//! when it finishes first, and the next region then starts without it. [`Tail`] keeps every
//! worker that finishes a task after all tasks have started yielding its core (not sleeping)
//! until the last task is done, for at most [`WAIT`]: the region then ends, and the next begins,
//! with every worker awake. It decides nothing about what is computed, only when a worker
//! sleeps.

use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::time::{Duration, Instant};

/// Longest a worker waits for the other tasks of a region before it lets rayon put it to
/// sleep: several pair-pass blocks of a small scene (a block of 512 particles takes 20–60 µs).
/// The blocks of a large scene take longer than this (32768 particles, over a millisecond),
/// but there a wake-up of 45–80 µs is a small part of a region.
pub const WAIT: Duration = Duration::from_micros(200);

/// Counts the started and finished tasks of one parallel region.
pub struct Tail {
    tasks: usize,
    started: AtomicUsize,
    finished: AtomicUsize,
}

impl Tail {
    /// A region of `tasks` tasks.
    pub fn new(tasks: usize) -> Self {
        Tail {
            tasks,
            started: AtomicUsize::new(0),
            finished: AtomicUsize::new(0),
        }
    }

    /// Marks the start of one task.
    #[inline(always)]
    pub fn start(&self) {
        self.started.fetch_add(1, Relaxed);
    }

    /// Marks the end of one task; if every task of the region has started by then, waits until
    /// they have all finished (at most [`WAIT`]). The counters only time the wait: the region's
    /// join still orders the results. (Explicit calls rather than a guard dropped at the end of
    /// the task: a destructor to run on unwinding made the pair pass's loop longer.)
    #[inline(always)]
    pub fn finish(&self) {
        self.finished.fetch_add(1, Relaxed);
        if self.started.load(Relaxed) == self.tasks {
            self.wait();
        }
    }

    /// Yields until every task has finished, for at most [`WAIT`] (out of line: it runs once
    /// per worker and region). The worker that finished the last task, the only one with one
    /// thread, returns without reading the clock.
    #[cold]
    #[inline(never)]
    fn wait(&self) {
        if self.finished.load(Relaxed) >= self.tasks {
            return;
        }
        let t0 = Instant::now();
        while self.finished.load(Relaxed) < self.tasks && t0.elapsed() < WAIT {
            std::thread::yield_now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    #[test]
    fn every_task_runs_once_and_in_order_of_its_index() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let tail = Tail::new(100);
        let out: Vec<usize> = pool.install(|| {
            (0..100)
                .into_par_iter()
                .map(|k| {
                    tail.start();
                    let out = k * k;
                    tail.finish();
                    out
                })
                .collect()
        });
        assert_eq!(out, (0..100).map(|k| k * k).collect::<Vec<_>>());
        assert_eq!(tail.started.load(Relaxed), 100);
        assert_eq!(tail.finished.load(Relaxed), 100);
    }
}
