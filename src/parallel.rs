//! Where a run's loop executes: on a thread of a rayon pool, and several independent runs side
//! by side. None of this changes a result (the engine's results do not depend on the thread
//! count or on the thread a loop runs on), only the wall time.

/// Runs `f` on a thread of the current rayon pool: the calling thread if it is one, else a
/// thread of the global pool while the caller waits.
///
/// A stepping loop should run on a pool thread. Called from any other thread, every parallel
/// loop and `join` of a step hands its work to the pool and parks the caller until it is done:
/// the three mini-shear seeds of the cross-check, stepped from the main thread on two threads,
/// made 1.95 million context switches and spent 28 s of 101 s CPU time in the kernel (waking and
/// parking threads); the same runs on pool threads make a few thousand.
pub fn on_worker<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        f()
    } else {
        rayon::scope(|_| f())
    }
}

thread_local! {
    /// True while this thread runs a loop of [`stepping`] (its loop is on this thread's stack).
    static STEPPING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    /// True while this thread runs a keep-awake task of [`stepping`].
    static AWAKE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs the stepping loop `f` on a pool thread ([`on_worker`]) with the pool's other threads
/// kept awake until it returns, so that the parallel regions of every step start at once.
///
/// Why: a step of a small specimen has ~6 parallel regions of a few µs each (the mini shear,
/// 1,867 spheres: 1.3e7 sphere-steps/s on 1 thread, a step of 140 µs). Between two of them an
/// idle rayon thread yields, then sleeps, and the next region wakes it through the kernel: the
/// bench of that specimen (scenario D, 1 and 2 threads and the machine's ceiling, one process)
/// spent 1 min of system time per 2.5 min of user time, and its 2-thread step ran 1.11× its
/// 1-thread speed where the machine allows 2.01×. Here each other thread of the pool
/// takes a task that runs whatever work the pool has (`rayon::yield_now`) and otherwise spins,
/// until the loop ends or no work has come for [`KEEP_AWAKE_IDLE`] (a specimen too small to
/// split, a long serial stretch such as output; from then on the pool's threads idle as rayon
/// makes them). While it spins it holds that thread's core, which a run on that many threads
/// has asked for. Scheduling only: no result changes.
///
/// Deadlock-free: a keep-awake task taken by a thread that has a stepping loop of its own on its
/// stack (two loops sharing a pool, as in the tests) returns at once instead of spinning; the
/// loop's own thread can only take its keep-awake task once no other thread has (thieves take
/// the oldest task first), and then returns at once too. The loop ending or panicking releases
/// every keep-awake task.
pub fn stepping<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    on_worker(|| {
        let others = rayon::current_num_threads().saturating_sub(1);
        if others == 0 || STEPPING.get() {
            return f();
        }
        let done = std::sync::atomic::AtomicBool::new(false);
        /// Ends the keep-awake tasks when the loop returns or unwinds.
        struct Release<'a>(&'a std::sync::atomic::AtomicBool);
        impl Drop for Release<'_> {
            fn drop(&mut self) {
                STEPPING.set(false);
                self.0.store(true, std::sync::atomic::Ordering::Release);
            }
        }
        rayon::scope(|s| {
            for _ in 0..others {
                s.spawn(|_| keep_awake(&done));
            }
            STEPPING.set(true);
            let _release = Release(&done);
            f()
        })
    })
}

/// How long a keep-awake task of [`stepping`] spins without finding work before it ends: many
/// steps of a small specimen (a step of the mini shear takes ~0.1 ms), short against a run.
const KEEP_AWAKE_IDLE: std::time::Duration = std::time::Duration::from_millis(20);

/// The task of [`stepping`] on another thread of the pool: runs the pool's pending work as it
/// comes and spins in between, until `done`.
fn keep_awake(done: &std::sync::atomic::AtomicBool) {
    // A thread already keeping a loop awake, or with a loop of its own, does not spin for
    // another loop on top of it (that would hold the one beneath until the other ends).
    if STEPPING.get() || AWAKE.get() {
        return;
    }
    AWAKE.set(true);
    let mut idle_since = std::time::Instant::now();
    while !done.load(std::sync::atomic::Ordering::Acquire) {
        if rayon::yield_now() == Some(rayon::Yield::Executed) {
            idle_since = std::time::Instant::now();
        } else if idle_since.elapsed() > KEEP_AWAKE_IDLE {
            // The loop has no parallel work (a specimen too small to split) or a long serial
            // stretch: leave the core to others, as rayon's own idle threads do.
            break;
        } else {
            std::hint::spin_loop();
        }
    }
    AWAKE.set(false);
}

/// Runs `f` on a rayon pool of one thread of its own (on the current pool if that cannot be
/// started), so that independent runs side by side each keep one core without waking another.
pub fn on_one_thread<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
        Ok(pool) => pool.install(f),
        Err(_) => on_worker(f),
    }
}

/// `one(k)` for `k = 0..n`, up to `jobs` at once on scoped threads, the results in index order
/// (whichever finished first). Each worker takes the next index until none is left, so every
/// index is taken once. A panic in `one` is passed on to the caller.
pub fn side_by_side<T: Send>(n: usize, jobs: usize, one: impl Fn(usize) -> T + Sync) -> Vec<T> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let mut done: Vec<(usize, T)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..jobs.clamp(1, n.max(1)))
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let k = next.fetch_add(1, Ordering::SeqCst);
                        if k >= n {
                            break mine;
                        }
                        mine.push((k, one(k)));
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    done.sort_by_key(|(k, _)| *k);
    done.into_iter().map(|(_, r)| r).collect()
}

/// Independent runs `one(k)`, `k = 0..n`, results in index order: with `jobs` > 1 side by side,
/// up to `jobs` at once, each on a one-thread pool of its own ([`on_one_thread`]); else one
/// after the other on the calling thread (each with all the threads of the current pool).
pub fn independent<T: Send>(n: usize, jobs: usize, one: impl Fn(usize) -> T + Sync) -> Vec<T> {
    if n > 1 && jobs > 1 {
        side_by_side(n, jobs, |k| on_one_thread(|| one(k)))
    } else {
        (0..n).map(one).collect()
    }
}

/// How many of `n` independent single-threaded runs to start at once: `jobs` if given, else one
/// per core; at most `n`. More runs than cores do not end sooner: the four YADE depositions of
/// cross-check case 6 on two cores took 231 s all at once against 184 s two at a time (432 s
/// against 293 s of CPU time: runs sharing a core evict each other's caches).
pub fn jobs_for(n: usize, jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(cores).clamp(1, n.max(1))
}

/// The machine's cores (1 if unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn side_by_side_returns_every_result_in_index_order() {
        for jobs in [1, 2, 3, 7] {
            let r = side_by_side(5, jobs, |k| {
                // Later indices finish first, so the order is not the order of completion.
                std::thread::sleep(std::time::Duration::from_millis(5 * (5 - k as u64)));
                k * k
            });
            assert_eq!(r, vec![0, 1, 4, 9, 16], "jobs = {jobs}");
        }
        assert!(side_by_side(0, 2, |k| k).is_empty());
    }

    /// A loop of joins, as a step's parallel regions: the sum of `0..n` over `rounds` rounds.
    fn joins(rounds: u64, n: u64) -> u64 {
        use rayon::prelude::*;
        (0..rounds)
            .map(|_| {
                (0..n as u32)
                    .into_par_iter()
                    .with_min_len(64)
                    .map(u64::from)
                    .sum::<u64>()
            })
            .sum()
    }

    /// Stepping loops end and give their result however they share a pool: one alone, two
    /// started from inside the pool at once, two started from outside at once (as tests
    /// running side by side), one inside another; a loop that panics passes its panic on and
    /// releases the other threads (the pool stays usable).
    #[test]
    fn stepping_loops_never_wait_on_each_other() {
        let want = 200 * (4096 * 4095 / 2);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        pool.install(|| {
            assert_eq!(stepping(|| joins(200, 4096)), want);
            let (a, b) = rayon::join(
                || stepping(|| joins(200, 4096)),
                || stepping(|| joins(200, 4096)),
            );
            assert_eq!((a, b), (want, want));
            assert_eq!(stepping(|| stepping(|| joins(200, 4096))), want);
        });
        std::thread::scope(|s| {
            let runs: Vec<_> = (0..3)
                .map(|_| s.spawn(|| pool.install(|| stepping(|| joins(200, 4096)))))
                .collect();
            for r in runs {
                assert_eq!(r.join().unwrap(), want);
            }
        });
        let caught = pool
            .install(|| std::panic::catch_unwind(|| stepping(|| -> u64 { panic!("loop failed") })));
        assert!(caught.is_err());
        assert_eq!(
            pool.install(|| stepping(|| joins(10, 4096))),
            10 * (4096 * 4095 / 2)
        );
    }

    #[test]
    fn loops_run_on_pool_threads() {
        assert!(rayon::current_thread_index().is_none());
        assert!(on_worker(|| rayon::current_thread_index().is_some()));
        assert_eq!(on_one_thread(rayon::current_num_threads), 1);
        // Side by side each run has one thread; one after the other, the caller's.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let threads =
            |jobs| pool.install(|| independent(4, jobs, |_| rayon::current_num_threads()));
        assert_eq!(threads(2), vec![1; 4]);
        assert_eq!(threads(1), vec![3; 4]);
    }
}
