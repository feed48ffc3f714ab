//! A loop run's rounds (`ddt-train loop bundle`, format `ddt-loop-rounds`): each round's tree,
//! the agent's returns and the labels it added, read and checked here so the explorer can step
//! through them (`?loop=URL`, [`crate::explore::loop_panel`]). Pure logic, tested natively.

use std::sync::Arc;

use ddt_core::RewardTree;
use serde::Deserialize;

/// The `format` a bundle carries.
pub const BUNDLE_FORMAT: &str = "ddt-loop-rounds";
/// Bundles longer than this are refused before parsing.
pub const MAX_BUNDLE_BYTES: usize = 64 << 20;
/// Rounds a bundle may hold.
pub const MAX_ROUNDS: usize = 10_000;

/// The labels a round added.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct Added {
    /// Answers.
    pub count: usize,
    /// The second clip preferred.
    pub second: usize,
    /// The first preferred.
    pub first: usize,
    /// Ties.
    pub ties: usize,
    /// Mean true return of the clips shown.
    pub mean_clip_return: f64,
}

/// A round's numbers (the parts of `round.json` shown).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Record {
    /// The round.
    pub round: usize,
    /// Agent steps so far.
    pub agent_steps: usize,
    /// Labels the agent's reward this round was trained on.
    pub labels_before: usize,
    /// Labels after the round's answers.
    pub labels_after: usize,
    /// Mean true return from the usual start.
    pub return_in: f64,
    /// From the track's edge.
    pub return_out: f64,
    /// The round's tree's preferred pole angle at x = 2.4, degrees.
    pub theta_star_degrees: f64,
}

/// One round: its numbers, its labels, its tree.
#[derive(Debug, Clone)]
pub struct Round {
    /// The record.
    pub record: Record,
    /// The labels added.
    pub added: Added,
    /// The tree (validated by ddt-core).
    pub tree: Arc<RewardTree>,
}

impl Round {
    /// The line the panel shows.
    pub fn summary(&self) -> String {
        let r = &self.record;
        let a = &self.added;
        let asked = if a.count == 0 {
            "no labels added".to_string()
        } else {
            format!(
                "{} labels added ({} second clip better, {} first, {} ties; clips' mean true return {:.1})",
                a.count, a.second, a.first, a.ties, a.mean_clip_return
            )
        };
        format!(
            "round {}: the agent ({} steps, reward from {} labels) returns {:.1} from the usual start, {:.1} from the edge; {asked}; the tree now has {} labels, theta* at the edge {:+.2}°",
            r.round, r.agent_steps, r.labels_before, r.return_in, r.return_out, r.labels_after, r.theta_star_degrees
        )
    }
}

#[derive(Deserialize)]
struct RawRound {
    record: Record,
    #[serde(default)]
    added: Added,
    tree: serde_json::Value,
}

#[derive(Deserialize)]
struct RawBundle {
    format: String,
    version: u32,
    rounds: Vec<RawRound>,
}

/// The rounds in `text`, or what is wrong with it (named by field).
pub fn parse_rounds(text: &str) -> Result<Vec<Round>, String> {
    if text.len() > MAX_BUNDLE_BYTES {
        return Err(format!(
            "expected at most {MAX_BUNDLE_BYTES} bytes, found {}",
            text.len()
        ));
    }
    let raw: RawBundle =
        serde_json::from_str(text).map_err(|e| format!("a loop bundle's JSON: {e}"))?;
    if raw.format != BUNDLE_FORMAT || raw.version != 1 {
        return Err(format!(
            "format: expected \"{BUNDLE_FORMAT}\" version 1, found {:?} version {}",
            raw.format, raw.version
        ));
    }
    if raw.rounds.is_empty() || raw.rounds.len() > MAX_ROUNDS {
        return Err(format!(
            "rounds: expected 1 to {MAX_ROUNDS}, found {}",
            raw.rounds.len()
        ));
    }
    let mut rounds = Vec::with_capacity(raw.rounds.len());
    for (k, r) in raw.rounds.into_iter().enumerate() {
        let tree = RewardTree::from_json(&r.tree.to_string())
            .map_err(|e| format!("rounds[{k}].tree: {e}"))?;
        if let Some(first) = rounds.first().map(|f: &Round| f.tree.clone()) {
            if first.input() != tree.input() {
                return Err(format!(
                    "rounds[{k}].tree: expected the first round's input, found another"
                ));
            }
        }
        rounds.push(Round {
            record: r.record,
            added: r.added,
            tree: Arc::new(tree),
        });
    }
    Ok(rounds)
}

/// The round after `current` by `step` (-1 or +1), kept within the rounds.
pub fn stepped(current: usize, step: isize, rounds: usize) -> usize {
    current
        .saturating_add_signed(step)
        .min(rounds.saturating_sub(1))
}
