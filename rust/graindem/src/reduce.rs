//! Reductions whose result does not depend on the number of threads.
//!
//! A floating-point sum depends on its order. rayon splits work by the size of its pool, so a
//! plain parallel `sum` gives different bits on 1 and 2 threads. Here the index range is cut into
//! chunks of a fixed length, each chunk is summed in index order (in parallel across chunks), and
//! the partial sums are added in chunk order: the same additions in the same order for any pool.
//! A range of one chunk is reduced without a parallel region (the same additions): the Krylov
//! solvers' orthogonalisation reduces vectors of a few thousand components millions of times
//! per solve, and each parallel region cost an allocation and rayon's bookkeeping.

use rayon::prelude::*;

/// Length of a chunk of a deterministic sum.
const CHUNK: usize = 2048;

/// Σ_{i<n} f(i), in an order fixed by `n` alone.
pub fn sum<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    if n <= CHUNK {
        let chunk: f64 = (0..n).map(&f).sum();
        return std::iter::once(chunk).sum();
    }
    chunked_sum(n, f)
}

/// [`sum`] chunk by chunk in parallel.
fn chunked_sum<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    let partial: Vec<f64> = partials(n, |lo, hi| (lo..hi).map(&f).sum());
    partial.iter().sum()
}

/// `chunk(lo, hi)` of every chunk of `0..n`, computed in parallel, in chunk order.
fn partials<R: Send, G>(n: usize, chunk: G) -> Vec<R>
where
    G: Fn(usize, usize) -> R + Sync,
{
    (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| chunk(c * CHUNK, ((c + 1) * CHUNK).min(n)))
        .collect()
}

/// Several sums Σ_{i<n} f(i)[k] at once, in the order of [`sum`].
pub fn sums<const K: usize, F>(n: usize, f: F) -> [f64; K]
where
    F: Fn(usize) -> [f64; K] + Sync,
{
    if n <= CHUNK {
        return add_partials(std::iter::once(chunk_sums(0, n, &f)));
    }
    chunked_sums(n, f)
}

/// [`sums`] chunk by chunk in parallel.
fn chunked_sums<const K: usize, F>(n: usize, f: F) -> [f64; K]
where
    F: Fn(usize) -> [f64; K] + Sync,
{
    add_partials(partials(n, |lo, hi| chunk_sums(lo, hi, &f)))
}

/// Σ_{lo≤i<hi} f(i)[k], in index order.
fn chunk_sums<const K: usize, F>(lo: usize, hi: usize, mut f: F) -> [f64; K]
where
    F: FnMut(usize) -> [f64; K],
{
    let mut s = [0.0; K];
    for i in lo..hi {
        let v = f(i);
        for k in 0..K {
            s[k] += v[k];
        }
    }
    s
}

/// The chunks' sums added in chunk order.
fn add_partials<const K: usize>(partial: impl IntoIterator<Item = [f64; K]>) -> [f64; K] {
    let mut s = [0.0; K];
    for p in partial {
        for k in 0..K {
            s[k] += p[k];
        }
    }
    s
}

/// [`sums`] of the first part of f(i) and [`max`] of its second, in one pass over the range:
/// the same bits as the two reductions made apart.
pub fn sums_and_max<const K: usize, F>(n: usize, f: F) -> ([f64; K], f64)
where
    F: Fn(usize) -> ([f64; K], f64) + Sync,
{
    let chunk = |lo: usize, hi: usize| {
        let mut m = 0.0;
        let s = chunk_sums(lo, hi, |i| {
            let (v, x) = f(i);
            m = f64::max(m, x);
            v
        });
        (s, m)
    };
    if n <= CHUNK {
        let (s, m) = chunk(0, n);
        return (add_partials(std::iter::once(s)), m);
    }
    let partial = partials(n, chunk);
    let m = partial.iter().map(|p| p.1).fold(0.0, f64::max);
    (add_partials(partial.into_iter().map(|p| p.0)), m)
}

/// max_{i<n} f(i) (0 for n = 0); a maximum does not depend on the order.
pub fn max<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    if n <= CHUNK {
        return (0..n).map(&f).fold(0.0, f64::max);
    }
    (0..n)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map(&f)
        .reduce(|| 0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_are_the_same_bits_on_one_and_two_threads() {
        let n = 10 * CHUNK + 17;
        let f = |i: usize| ((i as f64) * 0.37).sin() * 1e-3 + 1.0 / (1.0 + i as f64);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| (sum(n, f), sums(n, |i| [f(i), 2.0 * f(i)]), max(n, f)))
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(a.0.to_bits(), b.0.to_bits());
        assert_eq!(a.1[0].to_bits(), b.1[0].to_bits());
        assert_eq!(a.1[1].to_bits(), b.1[1].to_bits());
        assert_eq!(a.2, b.2);
        let exact: f64 = (0..n).map(f).sum();
        // Two summation orders of n terms of size ≤ 1 agree to n·ε relative.
        assert!((a.0 - exact).abs() < n as f64 * f64::EPSILON * exact.abs());
    }

    #[test]
    fn sums_and_max_are_the_bits_of_the_two_reductions() {
        let f = |i: usize| ((i as f64) * 0.37).sin() * 1e-3 - 1.0 / (1.0 + i as f64);
        for n in [0, 1, 17, CHUNK, CHUNK + 1, 5 * CHUNK + 3] {
            let g = |i: usize| [f(i), f(i) * f(i)];
            let (s, m) = sums_and_max(n, |i| (g(i), f(i).abs()));
            assert_eq!(s.map(f64::to_bits), sums(n, g).map(f64::to_bits), "n = {n}");
            assert_eq!(m.to_bits(), max(n, |i| f(i).abs()).to_bits(), "n = {n}");
        }
    }

    /// A range of one chunk, reduced without a parallel region, gives the bits of the chunked
    /// reduction, signed zeros and the empty range included.
    #[test]
    fn one_chunk_reduces_to_the_bits_of_the_chunked_reduction() {
        let f = |i: usize| ((i as f64) * 0.37).sin() * 1e-3 - 1.0 / (1.0 + i as f64);
        let negative_zero = |_: usize| -0.0;
        for n in [0, 1, 2, 17, CHUNK - 1, CHUNK] {
            assert_eq!(sum(n, f).to_bits(), chunked_sum(n, f).to_bits(), "n = {n}");
            let z = (sum(n, negative_zero), chunked_sum(n, negative_zero));
            assert_eq!(z.0.to_bits(), z.1.to_bits(), "n = {n}, −0");
            let g = |i: usize| [f(i), -0.0, 3.0 * f(i)];
            let (a, b) = (sums(n, g), chunked_sums(n, g));
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "n = {n}");
            let parallel = (0..n)
                .into_par_iter()
                .map(|i| f(i).abs())
                .reduce(|| 0.0, f64::max);
            assert_eq!(max(n, |i| f(i).abs()).to_bits(), parallel.to_bits());
        }
    }
}
