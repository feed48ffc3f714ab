//! Independent jobs on a few threads, results in job order.

use crate::error::DataError;

/// `f` of every job, `threads` jobs at a time, in `jobs` order. Each result depends only on its
/// job, so the thread count changes the wall time, not the results. After a failure no new job
/// starts; the first failure in job order is returned.
pub fn map_on_threads<J: Sync, T: Send>(
    jobs: &[J],
    threads: usize,
    f: impl Fn(&J) -> Result<T, DataError> + Sync,
) -> Result<Vec<T>, DataError> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let workers = threads.clamp(1, jobs.len().max(1));
    let mut done: Vec<(usize, Result<T, DataError>)> = std::thread::scope(|scope| {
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

/// The machine's cores (1 when unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_job_order() {
        let jobs: Vec<u64> = (0..37).collect();
        // Later jobs finish first: the order must still be the jobs'.
        let slow_first = |&j: &u64| {
            std::thread::sleep(std::time::Duration::from_micros((40 - j) * 50));
            Ok(j * j)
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
                Err(DataError::parameter("job", "below 4", j))
            } else {
                Ok(j)
            }
        });
        let expected = DataError::parameter("job", "below 4", 4).to_string();
        assert_eq!(out.unwrap_err().to_string(), expected);
    }
}
