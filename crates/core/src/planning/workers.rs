//! A team of threads for the lifetime of one search, running rounds of independent jobs.
//!
//! The calling thread coordinates: it publishes a round's jobs ([`Rounds::start`]), may do
//! other work while the helpers take them, then takes jobs itself and gets the results in
//! job order ([`Rounds::finish`]), so what a round computes does not depend on which thread
//! ran which job. [`Rounds::swap`] finishes one round and starts the next, publishing the
//! next as soon as the old one has no job left to take, so a helper goes from its last old
//! job to a new one without waiting for the hand-over of the old round's results. Between
//! rounds the helpers spin briefly, then yield: a round follows the previous one within
//! microseconds, which a sleeping thread's wake-up (a scheduler delay on a busy machine)
//! would exceed.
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
    /// The threads that take part (the helpers and the coordinator).
    threads: usize,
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
            threads,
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

    /// Take and run jobs, a chunk at a time, until none is left to take. Chunks shrink
    /// as the round runs out (a share of what is left, at most `chunk`), so that the
    /// threads reach the round's end together.
    fn drain(&self, work: &(dyn Fn(&J) -> R + Sync)) -> usize {
        let n = self.jobs.len();
        let mut ran = 0;
        let mut first = self.next.load(Ordering::Acquire);
        loop {
            if first >= n {
                return ran;
            }
            let take = ((n - first) / (2 * self.threads)).clamp(1, self.chunk);
            match self.next.compare_exchange_weak(
                first,
                first + take,
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => {
                    let last = first + take;
                    let stored = (first..last).filter(|&i| self.run(i, work)).count();
                    self.done.fetch_add(stored, Ordering::AcqRel);
                    ran += take;
                    first = self.next.load(Ordering::Acquire);
                }
                Err(now) => first = now,
            }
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
        self.publish(jobs);
    }

    /// Take part in the started round until every job is done; the results in job order.
    pub fn finish(&mut self) -> Vec<R> {
        self.swap(Vec::new())
    }

    /// [`Rounds::finish`] the started round and [`Rounds::start`] `next` (when it has
    /// jobs), publishing `next` as soon as the old round has no job left to take: a
    /// helper that finishes its last old job goes on to the new round at once instead of
    /// waiting for the old round's end and the hand-over of its results.
    pub fn swap(&mut self, next: Vec<J>) -> Vec<R> {
        let current = self.started.take();
        if let Some(round) = &current {
            self.take_part(round);
        }
        self.publish(next);
        match current {
            Some(round) => self.complete(&round),
            None => Vec::new(),
        }
    }

    /// Make `jobs` the current round (none when empty).
    fn publish(&mut self, jobs: Vec<J>) {
        let round = (!jobs.is_empty()).then(|| Arc::new(Round::new(jobs, self.threads)));
        *self
            .shared
            .current
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = round.clone();
        if round.is_some() {
            self.shared.round.fetch_add(1, Ordering::AcqRel);
        }
        self.started = round;
    }

    /// Take and run `round`'s jobs until none is left to take, timing them.
    fn take_part(&mut self, round: &Round<J, R>) {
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
    }

    /// Wait about a job's time for the jobs of `round` the helpers still run, run the
    /// unfinished ones here (whichever result is stored first), and return the results
    /// in job order.
    fn complete(&mut self, round: &Round<J, R>) -> Vec<R> {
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
    fn swapped_rounds_return_their_own_results_in_job_order() {
        let work = |x: &u64| x * 3 + 1;
        for helpers in [0, 1, 3] {
            let out = with_team(helpers, &work, |rounds| {
                rounds.start((0..5).collect());
                let mut all = Vec::new();
                for r in 1..40u64 {
                    // Round r's jobs; an empty round now and then (nothing is published).
                    let next = if r % 9 == 0 {
                        Vec::new()
                    } else {
                        (0..r % 11 + 1).map(|i| r * 100 + i).collect()
                    };
                    all.push(rounds.swap(next));
                }
                all.push(rounds.finish());
                all
            });
            let mut want = vec![(0..5u64).map(|x| work(&x)).collect::<Vec<_>>()];
            for r in 1..40u64 {
                want.push(if r % 9 == 0 {
                    Vec::new()
                } else {
                    (0..r % 11 + 1).map(|i| work(&(r * 100 + i))).collect()
                });
            }
            assert_eq!(out, want, "{helpers} helpers");
        }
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
