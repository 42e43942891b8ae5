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
