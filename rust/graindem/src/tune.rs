//! Choosing, by timing, between ways of running a pass that give the same bits.
//!
//! Some choices in the force pass change only how fast it runs, never what it computes: whether
//! it prefetches the partners of the particles ahead ([`crate::forces::Prefetch`]) is one.
//! Which way is faster depends on how much of the state the caches of the machine hold, which
//! the engine cannot know in advance: on one host prefetching paid from N ≈ 10⁵ on, on another
//! from N ≈ 3·10⁴ (`docs/decisions.md`). So, as HOOMD-blue's autotuner does for kernel launch
//! parameters, the engine measures: it runs the options in turn for a few passes, keeps the one
//! with the smallest median wall time, uses it for [`PERIOD`] passes and then measures again,
//! which follows a host whose load changes. The median makes one pass delayed by the host (a
//! descheduled thread, a cold cache after a rebuild) unable to decide the choice.

use std::time::Instant;

/// Timed passes per option in one round of trials.
pub const SAMPLES: usize = 5;

/// Passes run with the chosen option before the options are timed again. A round of trials
/// costs at most `SAMPLES` passes with a slower option, under 0.3 % of a period.
pub const PERIOD: u32 = 2000;

/// Picks one of `K` interchangeable options from the wall times of the passes it ran.
///
/// The caller runs each pass through [`Autotuner::timed`], which hands it the option to run and
/// reads the clock around it during a round of trials only (a scene of a few spheres spent 8 %
/// of its step reading the clock at every pass). Passes that are not representative (those
/// that record every contact, say) run [`Autotuner::current`] outside it.
#[derive(Clone, Debug)]
pub struct Autotuner<T: Copy, const K: usize> {
    options: [T; K],
    /// Wall times of the current round, per option (seconds), and how many of each are in.
    samples: [[f64; SAMPLES]; K],
    taken: usize,
    /// Index of the option in use between rounds.
    chosen: usize,
    /// Passes run since the last round ended (a round starts when this reaches `PERIOD`).
    since: u32,
}

impl<T: Copy, const K: usize> Autotuner<T, K> {
    /// A tuner that starts with a round of trials; until it ends, [`Self::current`] is the
    /// first option.
    pub fn new(options: [T; K]) -> Self {
        assert!(K > 0, "an autotuner needs at least one option");
        Autotuner {
            options,
            samples: [[0.0; SAMPLES]; K],
            taken: 0,
            chosen: 0,
            since: PERIOD,
        }
    }

    /// Whether a round of trials is under way.
    pub fn trying(&self) -> bool {
        self.since >= PERIOD
    }

    /// The option in use outside trials.
    pub fn current(&self) -> T {
        self.options[self.chosen]
    }

    /// The option the next timed pass runs: during a round the options in turn, else the
    /// chosen one.
    pub fn next(&self) -> T {
        if self.trying() {
            self.options[self.taken % K]
        } else {
            self.current()
        }
    }

    /// Runs `pass` with [`Self::next`] and reports it; only a pass of a round of trials is
    /// timed.
    pub fn timed<R>(&mut self, pass: impl FnOnce(T) -> R) -> R {
        let start = self.trying().then(Instant::now);
        let out = pass(self.next());
        self.report(start.map_or(0.0, |t| t.elapsed().as_secs_f64()));
        out
    }

    /// Takes the wall time of a pass that ran [`Self::next`] (outside a round it only counts
    /// the pass); ends the round once every option has `SAMPLES` times, choosing the one with
    /// the smallest median.
    pub fn report(&mut self, seconds: f64) {
        if !self.trying() {
            self.since += 1;
            return;
        }
        let (option, sample) = (self.taken % K, self.taken / K);
        self.samples[option][sample] = seconds;
        self.taken += 1;
        if self.taken == K * SAMPLES {
            self.chosen = (0..K)
                .min_by(|&a, &b| median(self.samples[a]).total_cmp(&median(self.samples[b])))
                .unwrap_or(0);
            self.taken = 0;
            self.since = 0;
        }
    }
}

/// The median of the samples (NaN sorts last, so it never wins a comparison of medians).
fn median(mut s: [f64; SAMPLES]) -> f64 {
    s.sort_by(f64::total_cmp);
    s[SAMPLES / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `passes` reported passes whose time each option's closure gives; returns the
    /// options that ran, in order.
    fn drive(
        t: &mut Autotuner<char, 2>,
        passes: usize,
        time: impl Fn(char, usize) -> f64,
    ) -> Vec<char> {
        (0..passes)
            .map(|k| {
                let o = t.next();
                t.report(time(o, k));
                o
            })
            .collect()
    }

    #[test]
    fn a_round_alternates_the_options_then_keeps_the_faster() {
        for fast in ['a', 'b'] {
            let mut t = Autotuner::new(['a', 'b']);
            let ran = drive(
                &mut t,
                2 * SAMPLES,
                |o, _| if o == fast { 1.0 } else { 1.2 },
            );
            let expected: Vec<char> = (0..2 * SAMPLES).map(|k| ['a', 'b'][k % 2]).collect();
            assert_eq!(ran, expected);
            assert!(!t.trying());
            assert_eq!(t.current(), fast);
            assert!(drive(&mut t, 100, |_, _| 1.0).iter().all(|&o| o == fast));
        }
    }

    #[test]
    fn two_delayed_passes_of_the_faster_option_do_not_decide() {
        let mut t = Autotuner::new(['a', 'b']);
        // 'a' is faster but two of its five passes were held up by the host: the median of
        // five ignores two outliers, a mean would not (mean of a: (3·1 + 2·50)/5 > 1.2).
        drive(&mut t, 2 * SAMPLES, |o, k| match (o, k) {
            ('a', 0 | 4) => 50.0,
            ('a', _) => 1.0,
            _ => 1.2,
        });
        assert_eq!(t.current(), 'a');
    }

    #[test]
    fn the_options_are_timed_again_after_a_period() {
        let mut t = Autotuner::new(['a', 'b']);
        drive(&mut t, 2 * SAMPLES, |o, _| if o == 'a' { 1.0 } else { 2.0 });
        assert_eq!(t.current(), 'a');
        // The host changes: now 'b' is faster. Nothing is timed for a period...
        let period = drive(
            &mut t,
            PERIOD as usize,
            |o, _| if o == 'b' { 1.0 } else { 2.0 },
        );
        assert!(period.iter().all(|&o| o == 'a'));
        assert!(t.trying());
        // ...then a new round finds it.
        drive(&mut t, 2 * SAMPLES, |o, _| if o == 'b' { 1.0 } else { 2.0 });
        assert_eq!(t.current(), 'b');
    }

    #[test]
    fn timed_passes_run_the_options_of_a_round_then_the_chosen_one() {
        let mut t = Autotuner::new(['a', 'b']);
        let round: Vec<char> = (0..2 * SAMPLES).map(|_| t.timed(|o| o)).collect();
        let expected: Vec<char> = (0..2 * SAMPLES).map(|k| ['a', 'b'][k % 2]).collect();
        assert_eq!(round, expected);
        assert!(!t.trying());
        let chosen = t.current();
        assert!((0..PERIOD).all(|_| t.timed(|o| o) == chosen));
        assert!(t.trying(), "a period of timed passes starts the next round");
    }

    #[test]
    fn a_nan_time_never_wins() {
        let mut t = Autotuner::new(['a', 'b']);
        drive(
            &mut t,
            2 * SAMPLES,
            |o, _| if o == 'a' { f64::NAN } else { 1.0 },
        );
        assert_eq!(t.current(), 'b');
    }
}
