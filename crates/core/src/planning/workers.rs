//! A team of threads for the lifetime of one search, running rounds of independent jobs.
//!
//! The calling thread coordinates: it publishes a round's jobs ([`Rounds::start`]), may do
//! other work while the helpers take them, then takes jobs itself and gets the results in
//! job order ([`Rounds::finish`]), so what a round computes does not depend on which thread
//! ran which job. Between rounds the helpers spin briefly, then yield: a round follows the
//! previous one within microseconds, which a sleeping thread's wake-up (a scheduler delay
//! on a busy machine) would exceed.
//!
//! Jobs are pure functions of their input, so the coordinator never waits long on a
//! helper: once no job is left to take, it waits about one job's time for those the
//! helpers are running, then runs the unfinished ones itself and keeps whichever result is
//! stored first (they are equal). A helper the scheduler took off its core (another busy
//! process, a stalled virtual CPU) then delays a round by microseconds, not by the length
//! of a time slice. No lock is held across a job, so a descheduled helper holds up no one.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Spins of a waiting helper before it starts yielding its core.
const SPINS: u32 = 1 << 12;

/// How long the coordinator waits for a helper's job before running it itself, as a
/// multiple of the mean job time it measured, plus a floor for a clock read's noise.
const PATIENCE_JOBS: f64 = 2.0;
const PATIENCE_FLOOR: Duration = Duration::from_micros(20);

/// One job's result, on cache lines of its own: neighbouring jobs finish on different
/// threads, and results packed together made each store a cache-line transfer.
#[repr(align(128))]
struct Slot<R> {
    finished: AtomicBool,
    /// Stored once (under its lock) by the first thread to finish the job.
    result: Mutex<Option<R>>,
}

/// One round: its jobs, their results and who has done what.
struct Round<J, R> {
    jobs: Vec<J>,
    slots: Vec<Slot<R>>,
    /// Jobs a thread takes at a time: a few, so that the shared counters below move once
    /// per few jobs (a job may take only microseconds), but enough chunks for the threads
    /// to share a round's end.
    chunk: usize,
    /// The next job to take.
    next: AtomicUsize,
    /// Jobs whose result is stored.
    done: AtomicUsize,
}

impl<J, R> Round<J, R> {
    fn new(jobs: Vec<J>, threads: usize) -> Self {
        let n = jobs.len();
        Round {
            jobs,
            slots: (0..n)
                .map(|_| Slot {
                    finished: AtomicBool::new(false),
                    result: Mutex::new(None),
                })
                .collect(),
            chunk: (n / (4 * threads)).clamp(1, 8),
            next: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
        }
    }

    /// Run job `i` unless it is finished; store the result if no other thread did first.
    /// Whether this call stored it.
    fn run(&self, i: usize, work: &(dyn Fn(&J) -> R + Sync)) -> bool {
        let slot = &self.slots[i];
        if slot.finished.load(Ordering::Acquire) {
            return false;
        }
        let r = work(&self.jobs[i]);
        let mut stored = slot.result.lock().unwrap_or_else(|e| e.into_inner());
        if slot.finished.load(Ordering::Acquire) {
            return false;
        }
        *stored = Some(r);
        slot.finished.store(true, Ordering::Release);
        true
    }

    /// Take and run jobs, a chunk at a time, until none is left to take.
    fn drain(&self, work: &(dyn Fn(&J) -> R + Sync)) -> usize {
        let mut ran = 0;
        loop {
            let first = self.next.fetch_add(self.chunk, Ordering::AcqRel);
            if first >= self.jobs.len() {
                return ran;
            }
            let last = (first + self.chunk).min(self.jobs.len());
            let stored = (first..last).filter(|&i| self.run(i, work)).count();
            self.done.fetch_add(stored, Ordering::AcqRel);
            ran += last - first;
        }
    }

    fn all_done(&self) -> bool {
        self.done.load(Ordering::Acquire) == self.jobs.len()
    }
}

struct Shared<J, R> {
    /// The current round; a helper clones it (under the lock, briefly) and works on its
    /// copy, so a helper late on an old round never touches the new one.
    current: Mutex<Option<Arc<Round<J, R>>>>,
    round: AtomicU64,
    stop: AtomicBool,
}

/// The coordinator's handle: [`Rounds::start`] and [`Rounds::finish`] run one round.
pub struct Rounds<'s, J, R> {
    shared: &'s Shared<J, R>,
    work: &'s (dyn Fn(&J) -> R + Sync),
    started: Option<Arc<Round<J, R>>>,
    /// Mean seconds of the jobs the coordinator ran (an exponential average).
    job_s: f64,
    /// The helpers and the coordinator.
    threads: usize,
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
    /// Publish a round's `jobs`: the helpers start on them at once, while the caller may
    /// do other work before it takes part in [`Rounds::finish`]. A round started before
    /// must have been finished.
    pub fn start(&mut self, jobs: Vec<J>) {
        debug_assert!(self.started.is_none(), "the last round was not finished");
        let round = Arc::new(Round::new(jobs, self.threads));
        *self
            .shared
            .current
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = Some(round.clone());
        self.started = Some(round);
        self.shared.round.fetch_add(1, Ordering::AcqRel);
    }

    /// Take part in the started round until every job is done; the results in job order.
    pub fn finish(&mut self) -> Vec<R> {
        let Some(round) = self.started.take() else {
            return Vec::new();
        };
        let t = Instant::now();
        let ran = round.drain(self.work);
        if ran > 0 {
            let mean = t.elapsed().as_secs_f64() / ran as f64;
            self.job_s = if self.job_s == 0.0 {
                mean
            } else {
                0.9 * self.job_s + 0.1 * mean
            };
        }
        if !round.all_done() {
            let patience = Duration::from_secs_f64(PATIENCE_JOBS * self.job_s) + PATIENCE_FLOOR;
            let waited = Instant::now();
            while !round.all_done() && waited.elapsed() < patience {
                std::hint::spin_loop();
            }
            // Still running on a helper: run it here too (whichever result comes first).
            let stored = (0..round.jobs.len())
                .filter(|&i| round.run(i, self.work))
                .count();
            round.done.fetch_add(stored, Ordering::AcqRel);
        }
        *self
            .shared
            .current
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = None;
        round
            .slots
            .iter()
            .map(|r| {
                r.result
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .take()
                    .expect("every job done")
            })
            .collect()
    }

    /// Run `jobs` on the team: [`Rounds::start`], then [`Rounds::finish`].
    pub fn run(&mut self, jobs: Vec<J>) -> Vec<R> {
        self.start(jobs);
        self.finish()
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
        current: Mutex::new(None),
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
                    let round = shared
                        .current
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .clone();
                    if let Some(round) = round {
                        round.drain(work);
                    }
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
            started: None,
            job_s: 0.0,
            threads: helpers + 1,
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
                let want: Vec<u64> = (0..r % 7 + 1).map(|i| work(&(i * 1000 + r))).collect();
                assert_eq!(res, &want);
            }
        }
    }

    #[test]
    fn a_slow_helper_does_not_hold_up_the_round() {
        // The first job sleeps where a helper runs it (a descheduled thread): the
        // coordinator runs it too and finishes the round with the same results.
        let coordinator = std::thread::current().id();
        let ran_zero_here = AtomicBool::new(false);
        let work = |x: &u64| {
            if *x == 0 {
                if std::thread::current().id() == coordinator {
                    ran_zero_here.store(true, Ordering::Release);
                } else {
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
            x * 2
        };
        let out = with_team(1, &work, |rounds| {
            rounds.start((0..4).collect());
            // Time for the helper to take job 0 (if it does not, the coordinator takes it).
            std::thread::sleep(Duration::from_millis(10));
            rounds.finish()
        });
        assert_eq!(out, vec![0, 2, 4, 6]);
        assert!(ran_zero_here.load(Ordering::Acquire));
    }

    #[test]
    fn start_then_work_then_finish() {
        let work = |x: &u64| x + 1;
        let out = with_team(2, &work, |rounds| {
            let mut all = Vec::new();
            for r in 0..20u64 {
                rounds.start((0..r).collect());
                // The caller's own work between start and finish.
                std::hint::black_box((0..1000u64).sum::<u64>());
                all.push(rounds.finish());
            }
            all
        });
        for (r, res) in out.iter().enumerate() {
            assert_eq!(res, &(1..=r as u64).collect::<Vec<_>>());
        }
    }
}
