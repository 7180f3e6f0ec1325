//! A team of threads for the lifetime of one search, running rounds of independent jobs.
//!
//! The calling thread coordinates: it publishes a round's jobs, takes jobs itself like the
//! helpers do, waits until every job is done and gets the results in job order, so what a
//! round computes does not depend on which thread ran which job. Between rounds the helpers
//! spin briefly, then yield: a round follows the previous one within microseconds, which a
//! sleeping thread's wake-up (a scheduler delay on a busy machine) would exceed.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, RwLock};

/// Spins of a waiting thread before it starts yielding its core.
const SPINS: u32 = 1 << 12;

struct Shared<J, R> {
    jobs: RwLock<Vec<J>>,
    results: Mutex<Vec<Option<R>>>,
    /// The next job to take (reset, under the write lock of `jobs`, for each round).
    next: AtomicUsize,
    done: AtomicUsize,
    round: AtomicU64,
    stop: AtomicBool,
}

/// The coordinator's handle: [`Rounds::run`] runs one round.
pub struct Rounds<'s, J, R> {
    shared: &'s Shared<J, R>,
    work: &'s (dyn Fn(&J) -> R + Sync),
}

/// Take and run jobs of the current round until none is left.
fn drain<J, R>(shared: &Shared<J, R>, work: &(dyn Fn(&J) -> R + Sync)) {
    let jobs = shared.jobs.read().unwrap_or_else(|e| e.into_inner());
    loop {
        let i = shared.next.fetch_add(1, Ordering::AcqRel);
        if i >= jobs.len() {
            return;
        }
        let r = work(&jobs[i]);
        shared.results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
        shared.done.fetch_add(1, Ordering::AcqRel);
    }
}

fn wait_while(mut busy: impl FnMut() -> bool) {
    let mut spins = 0u32;
    while busy() {
        if spins < SPINS {
            spins += 1;
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

impl<J, R> Rounds<'_, J, R> {
    /// Run `jobs` on the team; the jobs back with their results, in job order.
    pub fn run(&mut self, jobs: Vec<J>) -> Vec<(J, R)> {
        let n = jobs.len();
        {
            // Helpers still reading the last round's jobs hold the read lock: resetting the
            // counters under the write lock keeps their last `next` from taking a new job.
            let mut w = self.shared.jobs.write().unwrap_or_else(|e| e.into_inner());
            *w = jobs;
            let mut res = self
                .shared
                .results
                .lock()
                .unwrap_or_else(|e| e.into_inner());
            res.clear();
            res.resize_with(n, || None);
            self.shared.next.store(0, Ordering::Release);
            self.shared.done.store(0, Ordering::Release);
        }
        self.shared.round.fetch_add(1, Ordering::AcqRel);
        drain(self.shared, self.work);
        wait_while(|| self.shared.done.load(Ordering::Acquire) < n);
        let jobs =
            std::mem::take(&mut *self.shared.jobs.write().unwrap_or_else(|e| e.into_inner()));
        let mut res = self
            .shared
            .results
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        jobs.into_iter()
            .zip(res.drain(..).map(|r| r.expect("every job done")))
            .collect()
    }
}

/// Run `body` with a team of `helpers` extra threads executing `work` on the jobs of each
/// round `body` runs; the helpers end when `body` returns.
pub fn with_team<J: Send + Sync, R: Send, T>(
    helpers: usize,
    work: &(dyn Fn(&J) -> R + Sync),
    body: impl FnOnce(&mut Rounds<'_, J, R>) -> T,
) -> T {
    let shared = Shared {
        jobs: RwLock::new(Vec::new()),
        results: Mutex::new(Vec::new()),
        next: AtomicUsize::new(0),
        done: AtomicUsize::new(0),
        round: AtomicU64::new(0),
        stop: AtomicBool::new(false),
    };
    std::thread::scope(|scope| {
        for _ in 0..helpers {
            scope.spawn(|| {
                let mut seen = 0;
                loop {
                    wait_while(|| {
                        shared.round.load(Ordering::Acquire) == seen
                            && !shared.stop.load(Ordering::Acquire)
                    });
                    if shared.stop.load(Ordering::Acquire) {
                        return;
                    }
                    seen = shared.round.load(Ordering::Acquire);
                    drain(&shared, work);
                }
            });
        }
        // Stop the helpers however `body` ends (a panic included), so the scope can join.
        struct StopOnDrop<'a>(&'a AtomicBool);
        impl Drop for StopOnDrop<'_> {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Release);
            }
        }
        let _stop = StopOnDrop(&shared.stop);
        let mut rounds = Rounds {
            shared: &shared,
            work,
        };
        body(&mut rounds)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_return_results_in_job_order() {
        let work = |x: &u64| (0..*x).sum::<u64>();
        for helpers in [0, 1, 3] {
            let out = with_team(helpers, &work, |rounds| {
                (0..50u64)
                    .map(|r| rounds.run((0..r % 7 + 1).map(|i| i * 1000 + r).collect()))
                    .collect::<Vec<_>>()
            });
            for (r, res) in out.iter().enumerate() {
                let r = r as u64;
                let want: Vec<(u64, u64)> = (0..r % 7 + 1)
                    .map(|i| (i * 1000 + r, work(&(i * 1000 + r))))
                    .collect();
                assert_eq!(res, &want);
            }
        }
    }
}
