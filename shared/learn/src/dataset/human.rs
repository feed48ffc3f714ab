//! A person's labels of a pool's pairs, as a dataset file of its own: the labelled pairs' snippets
//! (only the observations they show), the person's labels, and under the metadata's
//! `extra.labelling` who labelled, when, which side each pair was shown on and what was skipped
//! (`trainer/DATASETS.md`, "Human labels"). The explorer's label mode writes it; `ddt-train`
//! reads it like any dataset.

use serde::{Deserialize, Serialize};

use crate::dataset::{PairRecord, PreferenceDataset, Split};
use crate::error::LearnError;

/// The labeler a file of human labels names in its metadata.
pub const HUMAN_LABELER: &str = "human";

/// Every this many-th answer is held out from training (it validates: picks the best epoch
/// and stops training), in the label tab and in `ddt-train label simulate` alike.
pub const HOLD_OUT_EVERY: usize = 5;

/// Whether the answer at `position` (0-based, in the order given) is held out.
pub fn is_held_out(position: usize) -> bool {
    (position + 1).is_multiple_of(HOLD_OUT_EVERY)
}

/// One answer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HumanLabel {
    /// The pair's index in the pool.
    pub pair: usize,
    /// P(the pair's second snippet, `b`, is better): 0, 1, or 0.5 for "equally good".
    pub label: f32,
    /// `b` was shown on the left (sides are drawn at random against position bias).
    pub swapped: bool,
    /// Held out from training: the file's validation pairs.
    pub held_out: bool,
    /// When it was given, milliseconds since the Unix epoch.
    pub at_ms: f64,
}

/// About the labelling, for the metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabellingInfo {
    /// Who labelled (a name the person gave, or "anonymous").
    pub labeller: String,
    /// When the file was written (RFC 3339).
    pub written: String,
    /// The pool's file name.
    pub source_name: String,
    /// The pool file's fingerprint ([`crate::dataset::file::fingerprint`]).
    pub source_fingerprint: String,
    /// How pairs were chosen (`random` / `uncertain`).
    pub strategy: String,
    /// Pool pairs skipped and not labelled since.
    pub skipped: Vec<usize>,
}

/// The dataset of `labels` (answers about `pool`'s pairs, in the order given): pair `k` of the
/// result is `labels[k]`, a validation pair when held out. Refuses a label outside [0, 1], a
/// pair the pool does not have, a pair labelled twice, or no labels.
pub fn human_dataset(
    pool: &PreferenceDataset,
    labels: &[HumanLabel],
    info: &LabellingInfo,
) -> Result<PreferenceDataset, LearnError> {
    let mut seen = vec![false; pool.pairs.len()];
    let mut records = Vec::with_capacity(labels.len());
    for (k, l) in labels.iter().enumerate() {
        let field = || format!("label {k}");
        let Some(p) = pool.pairs.get(l.pair) else {
            return Err(LearnError::config(
                field(),
                format!("a pair of the pool (< {})", pool.pairs.len()),
                l.pair,
            ));
        };
        if !(0.0..=1.0).contains(&l.label) {
            return Err(LearnError::config(field(), "a label in [0, 1]", l.label));
        }
        if std::mem::replace(&mut seen[l.pair], true) {
            return Err(LearnError::config(
                field(),
                "each pair once",
                format!("pair {} again", l.pair),
            ));
        }
        records.push(PairRecord {
            label: l.label,
            split: if l.held_out {
                Split::Validation
            } else {
                Split::Train
            },
            ..*p
        });
    }
    if records.is_empty() {
        return Err(LearnError::config("labels", "at least one", 0));
    }
    let mut out = pool.subset(&records);
    out.meta.labeler = HUMAN_LABELER.into();
    out.meta.source = format!("{} labelled by {}", info.source_name, info.labeller);
    out.meta.extra.insert(
        "labelling".into(),
        serde_json::json!({
            "labeller": info.labeller,
            "written": info.written,
            "source_file": info.source_name,
            "source_fingerprint": info.source_fingerprint,
            "source_labeler": pool.meta.labeler,
            "strategy": info.strategy,
            "source_pairs": labels.iter().map(|l| l.pair).collect::<Vec<_>>(),
            "shown_swapped": labels.iter().map(|l| l.swapped).collect::<Vec<_>>(),
            "labelled_at_ms": labels.iter().map(|l| l.at_ms).collect::<Vec<_>>(),
            "skipped_pairs": info.skipped,
        }),
    );
    Ok(out)
}
