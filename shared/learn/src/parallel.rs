//! The one place work is spread over threads: independent jobs on scoped threads, results in
//! job order, so the thread count changes the wall time and never a number. One thread (and
//! always on wasm32, which has none) runs the jobs inline without spawning.

use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

use ndarray::{ArrayViewMut2, Axis};

use crate::error::LearnError;

/// `f` of every job, `threads` jobs at a time, in `jobs` order. Each result depends only on its
/// job, so the thread count changes the wall time, not the results. After a failure no new job
/// starts; the first failure in job order is returned.
pub fn map_on_threads<J: Sync, T: Send, E: Send>(
    jobs: &[J],
    threads: usize,
    f: impl Fn(&J) -> Result<T, E> + Sync,
) -> Result<Vec<T>, E> {
    let workers = threads.clamp(1, jobs.len().max(1));
    if workers == 1 {
        // In order, stopping at the first failure (as the threaded path does).
        return jobs.iter().map(&f).collect();
    }
    let next = AtomicUsize::new(0);
    let mut done: Vec<(usize, Result<T, E>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(job) = jobs.get(i) else { break };
                        let result = f(job);
                        let failed = result.is_err();
                        mine.push((i, result));
                        if failed {
                            next.store(jobs.len(), Ordering::Relaxed);
                            break;
                        }
                    }
                    mine
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

static THREADS: OnceLock<usize> = OnceLock::new();

/// The environment variable that sets the thread count when no caller has.
pub const THREADS_VARIABLE: &str = "DDT_THREADS";

/// How many threads every parallel job of this process uses, chosen once: by [`set_threads`]
/// (the CLI's `--threads`) if it came first, else `DDT_THREADS` (a positive integer), else the
/// machine's cores (1 when unknown, and always 1 on wasm32).
pub fn threads() -> usize {
    *THREADS.get_or_init(|| {
        threads_from_env()
            .ok()
            .flatten()
            .unwrap_or_else(machine_cores)
    })
}

/// Chooses the thread count before any parallel work runs. Fails on 0, and when the count was
/// already chosen as another number.
pub fn set_threads(n: usize) -> Result<(), LearnError> {
    if n == 0 {
        return Err(LearnError::config("threads", "at least 1", 0));
    }
    let chosen = *THREADS.get_or_init(|| if cfg!(target_arch = "wasm32") { 1 } else { n });
    if chosen == n || cfg!(target_arch = "wasm32") {
        Ok(())
    } else {
        Err(LearnError::config(
            "threads",
            format!("{n} before any parallel work"),
            format!("{chosen} already in use"),
        ))
    }
}

/// `DDT_THREADS` as a count: `Ok(None)` when unset, an error when not a positive integer.
pub fn threads_from_env() -> Result<Option<usize>, LearnError> {
    match std::env::var(THREADS_VARIABLE) {
        Err(_) => Ok(None),
        Ok(v) => match v.trim().parse::<usize>() {
            Ok(n) if n >= 1 => Ok(Some(n)),
            _ => Err(LearnError::config(
                THREADS_VARIABLE,
                "a positive integer",
                format!("{v:?}"),
            )),
        },
    }
}

fn machine_cores() -> usize {
    if cfg!(target_arch = "wasm32") {
        1
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }
}

/// `f` of every item on up to `threads` threads; results in item order.
pub fn parallel_map<T: Sync + Clone, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(T) -> R + Sync,
) -> Vec<R> {
    let out: Result<Vec<R>, std::convert::Infallible> =
        map_on_threads(items, threads, |item| Ok(f(item.clone())));
    out.unwrap_or_else(|never| match never {})
}

/// `work` of every job, each job owned by the one thread that runs it (jobs that hold disjoint
/// mutable views of one array).
pub fn for_each_job<J: Send>(jobs: Vec<J>, threads: usize, work: impl Fn(J) + Sync) {
    let workers = threads.clamp(1, jobs.len().max(1));
    if workers == 1 {
        jobs.into_iter().for_each(work);
        return;
    }
    let queue = Mutex::new(jobs);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let job = match queue.lock() {
                    Ok(mut q) => q.pop(),
                    Err(_) => None,
                };
                let Some(job) = job else { break };
                work(job);
            });
        }
    });
}

/// Runs `work(rows, a rows, b rows)` over chunks of `chunk` rows of two arrays with `m` rows on
/// up to `threads` threads (each chunk writes only its own rows).
pub fn run_chunks(
    m: usize,
    chunk: usize,
    threads: usize,
    a: &mut ndarray::Array2<f32>,
    b: &mut ndarray::Array2<f32>,
    work: impl Fn(Range<usize>, ArrayViewMut2<'_, f32>, ArrayViewMut2<'_, f32>) + Sync,
) {
    let mut jobs = Vec::new();
    let (mut a_rest, mut b_rest) = (a.view_mut(), b.view_mut());
    let mut start = 0;
    while start < m {
        let len = chunk.max(1).min(m - start);
        let (ac, ar) = a_rest.split_at(Axis(0), len);
        let (bc, br) = b_rest.split_at(Axis(0), len);
        jobs.push((start..start + len, ac, bc));
        (a_rest, b_rest) = (ar, br);
        start += len;
    }
    for_each_job(jobs, threads, |(rows, ac, bc)| work(rows, ac, bc));
}

#[cfg(test)]
#[cfg(not(target_arch = "wasm32"))]
mod tests {
    use super::*;

    #[test]
    fn the_thread_count_is_chosen_once() {
        let n = threads();
        assert!(n >= 1);
        assert!(
            set_threads(n).is_ok(),
            "choosing the same count again is fine"
        );
        let err = set_threads(n + 1).unwrap_err().to_string();
        assert!(err.contains(&format!("{n} already in use")), "{err}");
        assert!(set_threads(0).is_err());
        assert_eq!(threads(), n);
    }

    #[test]
    fn results_come_back_in_job_order() {
        let jobs: Vec<u64> = (0..37).collect();
        // Later jobs finish first: the order must still be the jobs'.
        let slow_first = |&j: &u64| {
            std::thread::sleep(std::time::Duration::from_micros((40 - j) * 50));
            Ok::<u64, LearnError>(j * j)
        };
        for threads in [1, 3, 8] {
            let out = map_on_threads(&jobs, threads, slow_first).unwrap();
            assert_eq!(out, jobs.iter().map(|j| j * j).collect::<Vec<_>>());
        }
        assert!(map_on_threads(&[] as &[u64], 4, slow_first)
            .unwrap()
            .is_empty());
    }

    #[test]
    fn the_first_failure_in_job_order_is_returned() {
        let jobs: Vec<u64> = (0..10).collect();
        let out = map_on_threads(&jobs, 1, |&j| {
            if j >= 4 {
                Err(LearnError::config("job", "below 4", j))
            } else {
                Ok(j)
            }
        });
        let expected = LearnError::config("job", "below 4", 4).to_string();
        assert_eq!(out.unwrap_err().to_string(), expected);
    }
}
