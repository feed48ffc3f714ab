//! An annotator's side: the next pairs, their clips, and answers, each acknowledged once stored.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use ddt_learn::dataset::file::dataset_bytes;
use ddt_learn::dataset::{PairRecord, Split};

use crate::answer::Answer;
use crate::error::ServiceError;
use crate::service::{annotator_of, KnownAnswer, Service};
use crate::store::{AnswerRow, AssignmentRow, Write};

/// Pairs an annotator may hold at once.
pub const MAX_HELD: usize = 64;

/// A pair handed to an annotator.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Handed {
    /// The pool pair.
    pub pair: usize,
    /// The lease runs out then (ms since the epoch); answers after it are still taken.
    pub until_ms: i64,
}

/// `GET /api/next`'s answer.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct NextPairs {
    /// The pool.
    pub pool: i64,
    /// The pairs the annotator holds, oldest lease first (empty: nothing left for them).
    pub pairs: Vec<Handed>,
    /// Their answers so far.
    pub answered: usize,
    /// Pool pairs answered by fewer than the overlap.
    pub open: usize,
}

/// An answer as the client sends it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AnswerIn {
    /// An id the client generated for this answer (1 to 64 letters, digits, '-' or '_'); a
    /// retry sends the same one and is stored once.
    pub client_id: String,
    /// The pool pair.
    pub pair: i64,
    /// `left`, `right`, `equal` or `skip`.
    pub answer: String,
    /// The pair's `b` was shown on the left.
    pub shown_swapped: bool,
    /// Milliseconds from showing the pair to the answer.
    pub took_ms: i64,
    /// The pool (optional; when given, it must be the annotator's).
    #[serde(default)]
    pub pool: Option<i64>,
}

/// An answer's acknowledgement.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Ack {
    /// The client's id.
    pub client_id: String,
    /// It was stored before (a retry): nothing new written.
    pub duplicate: bool,
    /// The annotator's answers so far.
    pub answered: usize,
}

fn check_client_id(id: &str) -> Result<(), ServiceError> {
    let ok = !id.is_empty()
        && id.len() <= 64
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_'));
    if ok {
        Ok(())
    } else {
        Err(ServiceError::bad(
            "client_id",
            "1 to 64 letters, digits, '-' or '_'",
            format!("{id:?}"),
        ))
    }
}

enum Checked {
    Duplicate(usize),
    Pending,
    New(AnswerRow),
}

impl Service {
    /// The pairs the annotator of `token` holds, topped up to `want` (at most [`MAX_HELD`]).
    pub async fn next(&self, token: &str, want: usize) -> Result<NextPairs, ServiceError> {
        if !(1..=MAX_HELD).contains(&want) {
            return Err(ServiceError::bad("count", format!("1 to {MAX_HELD}"), want));
        }
        let now = crate::clock::now_ms();
        let (a, leases, fresh, open) = {
            let mut hub = self.hub();
            let a = annotator_of(&hub, token)?;
            let pool = hub
                .pools
                .get_mut(&a.pool_id)
                .ok_or_else(|| ServiceError::NotFound(format!("no pool {}", a.pool_id)))?;
            let (leases, fresh) = pool.queue.next(a.id, want, now);
            (a, leases, fresh, pool.queue.pairs_open())
        };
        let writes = fresh
            .iter()
            .map(|&pair| {
                Write::Assign(AssignmentRow {
                    annotator_id: a.id,
                    pair: pair as i64,
                    assigned_ms: now,
                })
            })
            .collect();
        if let Err(e) = self.writer.write(writes).await {
            let mut hub = self.hub();
            if let Some(pool) = hub.pools.get_mut(&a.pool_id) {
                for &pair in &fresh {
                    pool.queue.release(a.id, pair);
                }
            }
            return Err(e);
        }
        let answered = self.hub().per_annotator.get(&a.id).copied().unwrap_or(0);
        Ok(NextPairs {
            pool: a.pool_id,
            pairs: leases
                .into_iter()
                .map(|l| Handed {
                    pair: l.pair,
                    until_ms: l.until_ms,
                })
                .collect(),
            answered,
            open,
        })
    }

    /// A dataset file of `pairs` (each handed to the annotator of `token`) with only the
    /// observations they show: the clips the label tab plays, without the pool's labels (0.5)
    /// or true returns (0). Pair `k` of the file is `pairs[k]`; `extra.source_pairs` lists them.
    pub fn pairs_file(&self, token: &str, pairs: &[usize]) -> Result<Vec<u8>, ServiceError> {
        if pairs.is_empty() || pairs.len() > MAX_HELD {
            return Err(ServiceError::bad(
                "ids",
                format!("1 to {MAX_HELD} pair ids"),
                pairs.len(),
            ));
        }
        let (dataset, name) = {
            let hub = self.hub();
            let a = annotator_of(&hub, token)?;
            let pool = &hub.pools[&a.pool_id];
            for &p in pairs {
                if p >= pool.dataset.pairs.len() {
                    return Err(ServiceError::bad(
                        "ids",
                        format!(
                            "pairs of pool {} (< {})",
                            a.pool_id,
                            pool.dataset.pairs.len()
                        ),
                        p,
                    ));
                }
                if !pool.queue.was_given(a.id, p) {
                    return Err(ServiceError::Forbidden(format!(
                        "pair {p} was not handed to {}: ask /api/next",
                        a.name
                    )));
                }
            }
            (pool.dataset.clone(), pool.row.name.clone())
        };
        // The pool's own labels and true returns stay on the service: an annotator sees clips.
        let records: Vec<_> = pairs
            .iter()
            .map(|&p| PairRecord {
                label: 0.5,
                split: Split::Train,
                ..dataset.pairs[p]
            })
            .collect();
        let mut out = dataset.subset(&records);
        for s in &mut out.snippets {
            s.true_return = 0.0;
        }
        out.meta
            .extra
            .insert("source_pairs".into(), serde_json::json!(pairs));
        Ok(dataset_bytes(Path::new(&name), &out)?)
    }

    fn check_answer(&self, token: &str, a: &AnswerIn) -> Result<Checked, ServiceError> {
        check_client_id(&a.client_id)?;
        let answer = Answer::parse(&a.answer).ok_or_else(|| {
            ServiceError::bad(
                "answer",
                "left, right, equal or skip",
                format!("{:?}", a.answer),
            )
        })?;
        if !(0..=86_400_000).contains(&a.took_ms) {
            return Err(ServiceError::bad(
                "took_ms",
                "0 to 86400000 (a day)",
                a.took_ms,
            ));
        }
        let mut hub = self.hub();
        let who = annotator_of(&hub, token)?;
        if let Some(p) = a.pool.filter(|&p| p != who.pool_id) {
            return Err(ServiceError::Forbidden(format!(
                "{} labels pool {}, not pool {p}",
                who.name, who.pool_id
            )));
        }
        let pairs = hub.pools[&who.pool_id].dataset.pairs.len();
        let pair = usize::try_from(a.pair)
            .ok()
            .filter(|&p| p < pairs)
            .ok_or_else(|| {
                ServiceError::bad(
                    "pair",
                    format!("a pair of pool {} (0 to {})", who.pool_id, pairs - 1),
                    a.pair,
                )
            })?;
        if let Some(known) = hub.answers.get(&a.client_id) {
            if known.annotator != who.id
                || known.pair != pair
                || known.answer != answer
                || known.shown_swapped != a.shown_swapped
            {
                return Err(ServiceError::Conflict(format!(
                    "client_id {} names another answer already",
                    a.client_id
                )));
            }
            let answered = hub.per_annotator.get(&who.id).copied().unwrap_or(0);
            return Ok(if known.stored {
                Checked::Duplicate(answered)
            } else {
                Checked::Pending
            });
        }
        if !hub.pools[&who.pool_id].queue.was_given(who.id, pair) {
            return Err(ServiceError::Forbidden(format!(
                "pair {pair} was not handed to {}: only pairs from /api/next can be answered",
                who.name
            )));
        }
        if let Some(other) = hub.answered.get(&(who.id, pair)) {
            return Err(ServiceError::Conflict(format!(
                "{} answered pair {pair} already (client_id {other})",
                who.name
            )));
        }
        hub.answers.insert(
            a.client_id.clone(),
            KnownAnswer {
                annotator: who.id,
                pair,
                answer,
                shown_swapped: a.shown_swapped,
                stored: false,
            },
        );
        hub.answered.insert((who.id, pair), a.client_id.clone());
        if let Some(pool) = hub.pools.get_mut(&who.pool_id) {
            pool.queue.answered(who.id, pair, answer == Answer::Skip);
        }
        Ok(Checked::New(AnswerRow {
            client_id: a.client_id.clone(),
            pool_id: who.pool_id,
            pair: pair as i64,
            annotator_id: who.id,
            answer,
            shown_swapped: a.shown_swapped,
            took_ms: a.took_ms,
            received_ms: crate::clock::now_ms(),
        }))
    }

    /// Stores an answer of the annotator of `token`; acknowledged once committed. Every
    /// `retrain_every` answers the pool's live tree retrains in the background.
    pub async fn answer(self: &Arc<Self>, token: &str, a: &AnswerIn) -> Result<Ack, ServiceError> {
        let row = match self.check_answer(token, a)? {
            Checked::Duplicate(answered) => {
                return Ok(Ack {
                    client_id: a.client_id.clone(),
                    duplicate: true,
                    answered,
                })
            }
            Checked::Pending => return self.wait_for_pending(token, a).await,
            Checked::New(row) => row,
        };
        let skip = row.answer == Answer::Skip;
        match self.writer.write(vec![Write::Answer(row.clone())]).await {
            Ok(_) => {
                let mut hub = self.hub();
                if let Some(k) = hub.answers.get_mut(&row.client_id) {
                    k.stored = true;
                }
                let n = hub.per_annotator.entry(row.annotator_id).or_default();
                *n += 1;
                let answered = *n;
                if let Some(pool) = hub.pools.get_mut(&row.pool_id).filter(|_| !skip) {
                    pool.answers += 1;
                }
                drop(hub);
                self.maybe_retrain(row.pool_id);
                Ok(Ack {
                    client_id: row.client_id,
                    duplicate: false,
                    answered,
                })
            }
            Err(e) => {
                let mut hub = self.hub();
                hub.answers.remove(&row.client_id);
                hub.answered.remove(&(row.annotator_id, row.pair as usize));
                if let Some(pool) = hub.pools.get_mut(&row.pool_id) {
                    let now = crate::clock::now_ms();
                    pool.queue
                        .unanswered(row.annotator_id, row.pair as usize, skip, now);
                }
                Err(e)
            }
        }
    }

    /// A retry of an answer still on its way to the database: waits (up to 10 s) for its fate.
    async fn wait_for_pending(
        self: &Arc<Self>,
        token: &str,
        a: &AnswerIn,
    ) -> Result<Ack, ServiceError> {
        for _ in 0..1000 {
            tokio::time::sleep(Duration::from_millis(10)).await;
            let state = self.hub().answers.get(&a.client_id).map(|k| k.stored);
            match state {
                Some(true) | None => return Box::pin(self.answer(token, a)).await,
                Some(false) => {}
            }
        }
        Err(ServiceError::Stopped(format!(
            "answer {} is still being stored: send it again",
            a.client_id
        )))
    }
}
