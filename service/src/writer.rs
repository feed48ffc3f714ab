//! One task commits every assignment and answer: requests hand it their rows and wait for the
//! commit, and it writes whatever has queued up meanwhile in one transaction, so a synced commit
//! serves many requests (SQLite has one writer at a time anyway). A request is acknowledged
//! only after the transaction holding its rows committed.

use tokio::sync::{mpsc, oneshot};

use crate::error::ServiceError;
use crate::store::{Store, Write};

/// At most this many rows per transaction.
pub const MAX_BATCH_ROWS: usize = 1024;

struct Job {
    writes: Vec<Write>,
    done: oneshot::Sender<Result<Vec<bool>, String>>,
}

/// The handle requests write through.
#[derive(Debug, Clone)]
pub struct Writer {
    jobs: mpsc::Sender<Job>,
}

impl std::fmt::Debug for Job {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Job({} writes)", self.writes.len())
    }
}

impl Writer {
    /// Starts the writing task on `store`; it ends when every handle is dropped.
    pub fn spawn(store: Store) -> (Self, tokio::task::JoinHandle<()>) {
        let (jobs, rx) = mpsc::channel(4096);
        (Self { jobs }, tokio::spawn(run(store, rx)))
    }

    /// Commits `writes`; per write, whether it added a row.
    pub async fn write(&self, writes: Vec<Write>) -> Result<Vec<bool>, ServiceError> {
        if writes.is_empty() {
            return Ok(Vec::new());
        }
        let (done, wait) = oneshot::channel();
        self.jobs
            .send(Job { writes, done })
            .await
            .map_err(|_| ServiceError::Stopped("the writer has stopped".into()))?;
        wait.await
            .map_err(|_| ServiceError::Stopped("the writer has stopped".into()))?
            .map_err(ServiceError::NotStored)
    }
}

async fn run(store: Store, mut rx: mpsc::Receiver<Job>) {
    while let Some(first) = rx.recv().await {
        let mut batch = vec![first];
        let mut rows = batch[0].writes.len();
        while rows < MAX_BATCH_ROWS {
            match rx.try_recv() {
                Ok(job) => {
                    rows += job.writes.len();
                    batch.push(job);
                }
                Err(_) => break,
            }
        }
        let writes: Vec<Write> = batch
            .iter()
            .flat_map(|j| j.writes.iter().cloned())
            .collect();
        match store.commit(&writes).await {
            Ok(added) => {
                let mut rest = added.as_slice();
                for job in batch {
                    let (mine, tail) = rest.split_at(job.writes.len());
                    rest = tail;
                    let _ = job.done.send(Ok(mine.to_vec()));
                }
            }
            Err(e) => {
                // `NotStored` says "not stored: the database failed:" itself.
                let message = match e {
                    ServiceError::Database(inner) => inner.to_string(),
                    other => other.to_string(),
                };
                for job in batch {
                    let _ = job.done.send(Err(message.clone()));
                }
            }
        }
    }
}
