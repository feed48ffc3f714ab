//! A loop run as one file for the explorer (`?loop=URL`): every round's record, its tree, and a
//! summary of the labels it added, so a person can step through the rounds and watch a node's
//! meaning change with the agent's behaviour (`viewer/src/loop_rounds.rs` reads it).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::record::{LoopDir, RoundRecord};
use crate::error::TrainerError;
use ddt_learn::dataset::file::read_dataset;

/// The bundle's `format`.
pub const BUNDLE_FORMAT: &str = "ddt-loop-rounds";

/// The labels a round added, counted.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AddedLabels {
    /// Answers.
    pub count: usize,
    /// Of those, the second clip preferred (label 1).
    pub second: usize,
    /// The first preferred (label 0).
    pub first: usize,
    /// Ties (anything else).
    pub ties: usize,
    /// Mean true return of the clips shown.
    pub mean_clip_return: f64,
}

/// One round in the bundle.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BundledRound {
    /// The round's record.
    pub record: RoundRecord,
    /// The labels it added.
    pub added: AddedLabels,
    /// Its tree (`shared/FORMAT.md`).
    pub tree: serde_json::Value,
}

/// The rounds of the loop run in `run` (a `seed-N` directory), in order.
pub fn bundle(run: &Path) -> Result<serde_json::Value, TrainerError> {
    let dir = LoopDir::new(run);
    let summary = dir.file(LoopDir::SUMMARY);
    let records: Vec<RoundRecord> =
        serde_json::from_slice(&ddt_learn::snapshot::read_bounded(&summary, "loop rounds")?)
            .map_err(|e| TrainerError::invalid(&summary, "JSON", "a loop run's rounds", e))?;
    let mut rounds = Vec::with_capacity(records.len());
    let mut seen = 0;
    for rec in records {
        let round_dir = dir.round(rec.round);
        let tree_path = round_dir.join(LoopDir::TREE);
        let tree = ddt_core::io::read_tree_file(&tree_path)?;
        let mut added = AddedLabels::default();
        let labels = round_dir.join(LoopDir::LABELS);
        if labels.exists() {
            let d = read_dataset(&labels)?;
            let new = &d.pairs[seen.min(d.pairs.len())..];
            added.count = new.len();
            added.second = new.iter().filter(|p| p.label == 1.0).count();
            added.first = new.iter().filter(|p| p.label == 0.0).count();
            added.ties = added.count - added.second - added.first;
            let returns: Vec<f64> = new
                .iter()
                .flat_map(|p| [p.a, p.b])
                .map(|s| f64::from(d.snippets[s].true_return))
                .collect();
            added.mean_clip_return = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
            seen = d.pairs.len();
        }
        let tree: serde_json::Value = serde_json::from_str(&tree.to_json())
            .map_err(|e| TrainerError::input("tree", "JSON", e))?;
        rounds.push(BundledRound {
            record: rec,
            added,
            tree,
        });
    }
    let config: serde_json::Value = serde_json::from_slice(&ddt_learn::snapshot::read_bounded(
        &dir.file(LoopDir::CONFIG),
        "loop config",
    )?)
    .map_err(|e| {
        TrainerError::invalid(dir.file(LoopDir::CONFIG), "JSON", "a loop run's config", e)
    })?;
    Ok(
        serde_json::json!({ "format": BUNDLE_FORMAT, "version": 1, "config": config, "rounds": rounds }),
    )
}
