//! Work shared by the calling thread and rayon's pool.
//!
//! `into_par_iter` from a thread outside the pool hands all the work to the pool's threads
//! and puts the caller to sleep: the work then runs on another core than the one whose caches
//! hold what the caller has just built (the E-step's exponentiated tables, 2.5 MiB at the
//! benchmark's size), and the caller reads the results back across cores. Here the caller
//! takes part, so the work starts where its inputs are, and with one pool thread it all runs
//! on the caller.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// `items.map(f)`, results in the items' order. The items are claimed one at a time by the
/// caller and by up to `current_num_threads() - 1` helpers from the pool, so that at most as
/// many threads work as the pool has; which thread runs an item never changes its result.
pub(crate) fn map_with_caller<I, T, F>(items: Vec<I>, f: F) -> Vec<T>
where
    I: Send,
    T: Send,
    F: Fn(I) -> T + Sync,
{
    let n = items.len();
    let helpers = rayon::current_num_threads()
        .saturating_sub(1)
        .min(n.saturating_sub(1));
    if helpers == 0 {
        return items.into_iter().map(f).collect();
    }
    let items: Vec<Mutex<Option<I>>> = items.into_iter().map(|i| Mutex::new(Some(i))).collect();
    let out: Vec<Mutex<Option<T>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let work = || loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        if i >= n {
            break;
        }
        // Each index is claimed once, so its item is there; the locks are never contended.
        let item = lock(&items[i]).take();
        if let Some(item) = item {
            let y = f(item);
            *lock(&out[i]) = Some(y);
        }
    };
    rayon::in_place_scope(|s| {
        for _ in 0..helpers {
            s.spawn(|_| work());
        }
        work();
    });
    // The scope returns once every helper has (a helper's panic resumes here), and the
    // claims cover every index.
    out.into_iter()
        .map(|c| {
            c.into_inner()
                .unwrap_or_else(PoisonError::into_inner)
                .expect("every item is claimed and run")
        })
        .collect()
}

/// A cell's lock; a panic elsewhere cannot leave one of these cells half-written.
fn lock<V>(m: &Mutex<V>) -> std::sync::MutexGuard<'_, V> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

#[cfg(test)]
mod tests {
    use super::map_with_caller;
    use std::thread;

    #[test]
    fn results_come_in_the_items_order_on_any_pool() {
        let squares = |n: usize| map_with_caller((0..n).collect(), |i| i * i);
        for threads in [1, 2, 5] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            for n in [0, 1, 3, 40] {
                let want: Vec<usize> = (0..n).map(|i| i * i).collect();
                assert_eq!(pool.install(|| squares(n)), want);
                // From a thread outside any pool, as a Python thread calls (the global pool).
                assert_eq!(
                    thread::scope(|s| s.spawn(|| squares(n)).join().unwrap()),
                    want
                );
            }
        }
    }

    #[test]
    fn the_caller_runs_everything_when_the_pool_has_one_thread() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let (caller, ran_on) = pool.install(|| {
            let ids = map_with_caller(vec![(); 4], |_| thread::current().id());
            (thread::current().id(), ids)
        });
        assert_eq!(ran_on, vec![caller; 4]);
    }

    #[test]
    fn a_panicking_item_reaches_the_caller_on_any_pool() {
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let got = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                pool.install(|| {
                    map_with_caller((0..8).collect(), |i: usize| {
                        assert!(i != 5, "item 5");
                        i
                    })
                })
            }));
            assert!(got.is_err());
        }
    }
}
