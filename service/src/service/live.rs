//! Retraining a pool's live tree in the background ([`crate::live_tree`]): started from an
//! answer's acknowledgement, one training per pool at a time, never holding the lock while it
//! trains, and at most one start every [`MIN_GAP`] per pool (a fast team, or a load test, would
//! otherwise keep a core training back to back); a tree that lands reorders an `uncertain`
//! pool's queue.

use std::sync::Arc;
use std::time::{Duration, Instant};

use ddt_learn::dataset::Split;

use crate::live_tree::{most_uncertain_first, train_tree};
use crate::service::{ExportLabels, Service};

/// The least time between the end of one training of a pool's tree and the start of the next.
pub const MIN_GAP: Duration = Duration::from_secs(2);

impl Service {
    /// Starts a retraining of `pool`'s tree when `retrain_every` answers came since the last and
    /// none is running.
    pub(crate) fn maybe_retrain(self: &Arc<Self>, pool: i64) {
        let every = self.settings.retrain_every;
        let (answers, version) = {
            let mut hub = self.hub();
            let Some(p) = hub.pools.get_mut(&pool) else {
                return;
            };
            if every == 0 || p.live.training || p.answers < p.live.trained_on + every {
                return;
            }
            let wait = p
                .live
                .last_done
                .map_or(Duration::ZERO, |t| MIN_GAP.saturating_sub(t.elapsed()));
            if !wait.is_zero() {
                if !p.live.scheduled {
                    p.live.scheduled = true;
                    let me = self.clone();
                    tokio::spawn(async move {
                        tokio::time::sleep(wait).await;
                        if let Some(p) = me.hub().pools.get_mut(&pool) {
                            p.live.scheduled = false;
                        }
                        me.maybe_retrain(pool);
                    });
                }
                return;
            }
            p.live.training = true;
            (p.answers, p.live.trees + 1)
        };
        let me = self.clone();
        tokio::spawn(async move {
            let trained = match me.consensus(pool, ExportLabels::Majority).await {
                Ok(Some(c)) => {
                    tokio::task::spawn_blocking(move || train_tree(&c.dataset, answers, version))
                        .await
                        .map_err(|e| e.to_string())
                        .and_then(|r| r.map_err(|e| e.to_string()))
                }
                Ok(None) => Ok(None),
                Err(e) => Err(e.to_string()),
            };
            me.tree_landed(pool, answers, trained);
            me.maybe_retrain(pool);
        });
    }

    fn tree_landed(
        &self,
        pool: i64,
        answers: usize,
        trained: Result<Option<crate::live_tree::LiveTree>, String>,
    ) {
        let mut hub = self.hub();
        let Some(p) = hub.pools.get_mut(&pool) else {
            return;
        };
        p.live.training = false;
        p.live.trained_on = answers;
        p.live.last_done = Some(Instant::now());
        match trained {
            Ok(Some(t)) => {
                p.live.trees = t.info.version;
                p.live.error = None;
                if p.row.rule == "uncertain" {
                    let pairs = p.dataset.pair_indices(Split::Train);
                    match most_uncertain_first(&t.tree, &p.dataset, &pairs) {
                        Ok(order) => p.queue.reorder(order),
                        Err(e) => p.live.error = Some(format!("ordering by the tree: {e}")),
                    }
                }
                p.live.tree = Some(t);
            }
            Ok(None) => {}
            Err(e) => {
                eprintln!("pool {pool}: the live tree did not train: {e}");
                p.live.error = Some(e);
            }
        }
    }
}
