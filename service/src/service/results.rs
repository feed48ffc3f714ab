//! What the admin reads: per pool the answers so far, agreement between annotators (the
//! `data merge` code: Cohen's kappa per two annotators, Fleiss' kappa over all, each against the
//! others' majority) and the consensus export, a dataset file `ddt-train train` reads.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use ddt_learn::dataset::file::dataset_bytes;
use ddt_learn::dataset::human::{human_dataset, is_held_out, HumanLabel, LabellingInfo};
use ddt_learn::dataset::merge::{
    agreements, choose_labels, fleiss_kappa, majority_agreement, merge, Agreement, FleissKappa,
    LabelChoice, MajorityAgreement,
};
use ddt_learn::dataset::PreferenceDataset;

use crate::answer::Answer;
use crate::error::ServiceError;
use crate::service::pools::summary;
use crate::service::{PoolSummary, Service};
use crate::store::AnswerRow;

/// Which label a pool pair's answers become in an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExportLabels {
    /// The answer most annotators gave; a tie between answers is 0.5 (the default).
    #[default]
    Majority,
    /// The mean answer, a soft label.
    Mean,
}

/// One annotator's share.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct AnnotatorStats {
    /// Their id.
    pub id: i64,
    /// Their name.
    pub name: String,
    /// Answers (skips included).
    pub answers: usize,
    /// Skips.
    pub skips: usize,
    /// Median time per answer, ms.
    pub median_took_ms: Option<i64>,
}

/// A pool's live results.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PoolStats {
    /// The pool.
    pub pool: PoolSummary,
    /// Answers stored (skips included).
    pub answers: usize,
    /// Pool pairs with at least one answer that is not a skip.
    pub pairs_answered: usize,
    /// Pool pairs with `overlap` such answers.
    pub pairs_complete: usize,
    /// Pairs leased now.
    pub leased: usize,
    /// Per annotator.
    pub annotators: Vec<AnnotatorStats>,
    /// Cohen's kappa of every two annotators who share pairs.
    pub cohen: Vec<Agreement>,
    /// Fleiss' kappa over the pairs several answered.
    pub fleiss: Option<FleissKappa>,
    /// Each annotator against the others' majority.
    pub majority: Vec<MajorityAgreement>,
    /// Per batch (the upload, then each file the pool grew by): how far it is answered.
    pub batches: Vec<crate::service::BatchStats>,
    /// The live tree's numbers (None before the first).
    pub tree: Option<crate::live_tree::LiveTreeInfo>,
    /// A live tree is training now.
    pub training: bool,
    /// Why the last training failed, if it did.
    pub tree_error: Option<String>,
}

fn merged_answers(
    pool: &PreferenceDataset,
    pool_name: &str,
    fingerprint: &str,
    names: &BTreeMap<i64, String>,
    answers: &[AnswerRow],
) -> Result<Option<PreferenceDataset>, ServiceError> {
    let mut per = BTreeMap::<i64, Vec<HumanLabel>>::new();
    for a in answers {
        if let Some(label) = a.answer.label(a.shown_swapped) {
            per.entry(a.annotator_id).or_default().push(HumanLabel {
                pair: a.pair as usize,
                label,
                swapped: a.shown_swapped,
                held_out: is_held_out(a.pair as usize),
                at_ms: a.received_ms as f64,
            });
        }
    }
    let mut files = Vec::new();
    for (id, labels) in per {
        let name = names
            .get(&id)
            .cloned()
            .unwrap_or_else(|| format!("annotator-{id}"));
        let info = LabellingInfo {
            labeller: name.clone(),
            written: crate::clock::rfc3339_now(),
            source_name: pool_name.into(),
            source_fingerprint: fingerprint.into(),
            strategy: "service".into(),
            skipped: Vec::new(),
        };
        let d = human_dataset(pool, &labels, &info)?;
        files.push((PathBuf::from(format!("{pool_name}/{name}")), d));
    }
    if files.is_empty() {
        return Ok(None);
    }
    Ok(Some(merge(&files)?))
}

/// A pool's dataset, row, annotator names, stored answers, and (summary, leases now).
type PoolAnswers = (
    std::sync::Arc<PreferenceDataset>,
    crate::store::PoolRow,
    BTreeMap<i64, String>,
    Vec<AnswerRow>,
    (PoolSummary, usize),
);

fn median(mut v: Vec<i64>) -> Option<i64> {
    v.sort_unstable();
    v.get(v.len() / 2).copied()
}

impl Service {
    async fn pool_answers(&self, pool: i64) -> Result<PoolAnswers, ServiceError> {
        let (dataset, row, names, leased) = {
            let hub = self.hub();
            let p = hub
                .pools
                .get(&pool)
                .ok_or_else(|| ServiceError::NotFound(format!("no pool {pool}")))?;
            let names: BTreeMap<i64, String> = hub
                .annotators
                .values()
                .filter(|a| a.pool_id == pool)
                .map(|a| (a.id, a.name.clone()))
                .collect();
            (
                p.dataset.clone(),
                p.row.clone(),
                names,
                (summary(p), p.queue.leases()),
            )
        };
        let answers = self.store.answers(Some(pool)).await?;
        Ok((dataset, row, names, answers, leased))
    }

    /// A pool's results so far.
    pub async fn stats(&self, pool: i64) -> Result<PoolStats, ServiceError> {
        let (dataset, row, names, answers, (pool_summary, leased)) =
            self.pool_answers(pool).await?;
        let mut per_pair = BTreeMap::<i64, usize>::new();
        for a in answers.iter().filter(|a| a.answer != Answer::Skip) {
            *per_pair.entry(a.pair).or_default() += 1;
        }
        let annotators = names
            .iter()
            .map(|(&id, name)| {
                let mine: Vec<&AnswerRow> =
                    answers.iter().filter(|a| a.annotator_id == id).collect();
                AnnotatorStats {
                    id,
                    name: name.clone(),
                    answers: mine.len(),
                    skips: mine.iter().filter(|a| a.answer == Answer::Skip).count(),
                    median_took_ms: median(mine.iter().map(|a| a.took_ms).collect()),
                }
            })
            .collect();
        let merged = merged_answers(&dataset, &row.name, &row.fingerprint, &names, &answers)?;
        let (tree, training, tree_error, batches) = {
            let hub = self.hub();
            let p = hub.pools.get(&pool);
            let live = p.map(|p| &p.live);
            (
                live.and_then(|l| l.tree.as_ref().map(|t| t.info.clone())),
                live.is_some_and(|l| l.training),
                live.and_then(|l| l.error.clone()),
                p.map(|p| {
                    crate::service::batches::batch_stats(
                        &p.batches,
                        &dataset,
                        &per_pair,
                        row.overlap as usize,
                    )
                })
                .unwrap_or_default(),
            )
        };
        let here = Path::new(&row.name);
        let (cohen, fleiss, majority) = match &merged {
            Some(m) => (
                agreements(here, m)?,
                fleiss_kappa(here, m)?,
                majority_agreement(here, m)?,
            ),
            None => (Vec::new(), None, Vec::new()),
        };
        Ok(PoolStats {
            pool: pool_summary,
            answers: answers.len(),
            pairs_answered: per_pair.len(),
            pairs_complete: per_pair
                .values()
                .filter(|&&n| n >= row.overlap as usize)
                .count(),
            leased,
            annotators,
            cohen,
            fleiss,
            majority,
            batches,
            tree,
            training,
            tree_error,
        })
    }

    /// The consensus of `pool`'s answers so far (None before any answer that is not a skip).
    pub(crate) async fn consensus(
        &self,
        pool: i64,
        labels: ExportLabels,
    ) -> Result<Option<Consensus>, ServiceError> {
        let (dataset, row, names, answers, _) = self.pool_answers(pool).await?;
        let Some(merged) = merged_answers(&dataset, &row.name, &row.fingerprint, &names, &answers)?
        else {
            return Ok(None);
        };
        let file = PathBuf::from(format!("{}-consensus.safetensors", row.name));
        let choice = match labels {
            ExportLabels::Majority => LabelChoice::Majority,
            ExportLabels::Mean => LabelChoice::Mean,
        };
        Ok(Some(Consensus {
            dataset: choose_labels(&file, &merged, &choice)?,
            file,
            row,
            names,
            answers,
        }))
    }

    /// The consensus dataset file of `pool`: one pair per answered pool pair, labelled as
    /// `labels` says, every answer (skips too) under `extra.service.answers`.
    pub async fn export(&self, pool: i64, labels: ExportLabels) -> Result<Vec<u8>, ServiceError> {
        let c = self
            .consensus(pool, labels)
            .await?
            .ok_or_else(|| ServiceError::NotFound(format!("pool {pool} has no answers yet")))?;
        let mut out = c.dataset;
        let listed: Vec<serde_json::Value> = c
            .answers
            .iter()
            .map(|a| {
                serde_json::json!({
                    "pair": a.pair,
                    "labeller": c.names.get(&a.annotator_id),
                    "answer": a.answer.name(),
                    "shown_swapped": a.shown_swapped,
                    "label": a.answer.label(a.shown_swapped),
                    "took_ms": a.took_ms,
                    "received_ms": a.received_ms,
                    "client_id": a.client_id,
                })
            })
            .collect();
        out.meta.extra.insert(
            "service".into(),
            serde_json::json!({ "pool": c.row.name, "pool_id": c.row.id, "labels": labels, "answers": listed }),
        );
        let bytes = dataset_bytes(&c.file, &out)?;
        let name = match labels {
            ExportLabels::Majority => "majority",
            ExportLabels::Mean => "mean",
        };
        let fingerprint = ddt_learn::dataset::file::fingerprint(&bytes);
        let n = c.answers.len() as i64;
        self.store
            .insert_export(pool, name, n, &fingerprint, crate::clock::now_ms())
            .await?;
        Ok(bytes)
    }

    /// `pool`'s live tree as a tree file's JSON (404 before the first).
    pub fn tree_json(&self, pool: i64) -> Result<String, ServiceError> {
        let hub = self.hub();
        let p = hub
            .pools
            .get(&pool)
            .ok_or_else(|| ServiceError::NotFound(format!("no pool {pool}")))?;
        p.live
            .tree
            .as_ref()
            .map(|t| t.tree.to_json())
            .ok_or_else(|| ServiceError::NotFound(format!("pool {pool} has no live tree yet")))
    }
}

/// A pool's consensus and what it was made from.
pub(crate) struct Consensus {
    /// One pair per answered pool pair.
    pub dataset: PreferenceDataset,
    /// Its file name.
    pub file: PathBuf,
    pub row: crate::store::PoolRow,
    pub names: BTreeMap<i64, String>,
    pub answers: Vec<AnswerRow>,
}
