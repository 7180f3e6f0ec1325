//! The adaptive time margin: how long before its budget a search stops, learnt from the
//! overruns of past clock-ended decisions, so that a decision returns within its budget.

use super::{Despot, SearchStats};
use std::time::Instant;

/// Decisions remembered by the adaptive time margin.
pub const MARGIN_WINDOW: usize = 512;

/// Which overrun of `n` remembered ones sets the margin: the `k`-th largest, `k = max(1,
/// (n + 1) / 256)`. A new decision's overrun exceeds the k-th largest of n exchangeable
/// ones with probability `k / (n + 1)`: at most 1/100 once n >= 99 and 1/256 once
/// n >= 255. Real overruns come in bursts (a loaded machine, a stalled virtual CPU), so
/// the target is well below the 1/100 that p99 needs; from 511 decisions on a single
/// outlier no longer sets the margin alone.
pub fn margin_rank(n: usize) -> usize {
    ((n + 1) / 256).max(1)
}

/// The adaptive margin is this multiple of the [`margin_rank`]-th largest overrun. Below
/// 511 decisions that overrun is the largest so far, and the first n decisions of even an
/// unchanging machine set about ln n new largest ones (about 6 in 500), each of them a
/// late decision at a factor of 1. On the benchmarks' machine (RockSample(7, 8), 0.3 s, a
/// spinning second core, 1,000 decisions) factor 1.5 left 1.2 % late and 2 left 0.4 %
/// (benchmarks/RESULTS.md); the price is the extra margin in search time, about 3 ms of
/// 0.3 s there (731 against 740 trials a decision).
pub const MARGIN_FACTOR: f64 = 2.0;

/// The adaptive margin, as a fraction of the budget, before any overrun was recorded: a
/// search stopped at the budget itself always returns a little after it.
pub const MARGIN_PRIOR: f64 = 0.01;
impl Despot {
    /// Seconds the next search stops before its budget.
    pub(super) fn margin(&self) -> f64 {
        let Some(budget) = self.config.time_budget else {
            return 0.0;
        };
        self.config.time_margin.unwrap_or_else(|| {
            if self.overruns.is_empty() {
                return MARGIN_PRIOR * budget;
            }
            let mut o: Vec<f64> = self.overruns.iter().copied().collect();
            let k = margin_rank(o.len());
            let (_, kth, _) = o.select_nth_unstable_by(k - 1, |a, b| b.total_cmp(a));
            (MARGIN_FACTOR * *kth).min(0.5 * budget)
        })
    }

    /// Close a decision begun at `start`: its time, and (for a clock-ended search) its
    /// overrun past the search's deadline, which sets the adaptive margin.
    pub(super) fn finish(&mut self, start: Instant, hit_deadline: bool, stats: &mut SearchStats) {
        stats.time_s = start.elapsed().as_secs_f64();
        if let (Some(budget), true) = (self.config.time_budget, hit_deadline) {
            if self.overruns.len() == MARGIN_WINDOW {
                self.overruns.pop_front();
            }
            let target = budget - stats.margin_s;
            self.overruns.push_back((stats.time_s - target).max(0.0));
        }
    }
}
