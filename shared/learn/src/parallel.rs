//! The one place work is spread over threads: independent jobs on scoped threads, results in
//! job order, so the thread count changes the wall time and never a number. One thread (and
//! always on wasm32, which has none) runs the jobs inline without spawning.

use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use ndarray::{ArrayViewMut2, Axis};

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

/// The machine's cores (1 when unknown, and on wasm32).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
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
    use crate::error::LearnError;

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
