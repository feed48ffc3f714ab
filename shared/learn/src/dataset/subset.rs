//! A dataset cut down to some of its pairs: only the snippets, steps and observation rows those
//! pairs use, renumbered. The browser trains on the labelled pairs of a pool this way (without
//! copying the pool), and bundled pools are written with only the rows their pairs show.

use std::collections::HashMap;

use crate::dataset::{ObservationData, ObservationStore, PairRecord, PreferenceDataset};

/// Renumbers indices in first-use order.
#[derive(Default)]
struct Renumbering {
    new_of_old: HashMap<usize, usize>,
    old: Vec<usize>,
}

impl Renumbering {
    fn index(&mut self, old: usize) -> usize {
        *self.new_of_old.entry(old).or_insert_with(|| {
            self.old.push(old);
            self.old.len() - 1
        })
    }
}

impl PreferenceDataset {
    /// The dataset of `pairs` (records, in this order; their snippet indices refer to this
    /// dataset): every snippet they use once, with its steps, and the observation rows (and
    /// classes) those steps read; metadata as is. Indices out of range panic, as indexing
    /// does: callers pass records of a validated dataset.
    pub fn subset(&self, pairs: &[PairRecord]) -> PreferenceDataset {
        let mut snippets = Renumbering::default();
        let new_pairs: Vec<PairRecord> = pairs
            .iter()
            .map(|p| PairRecord {
                a: snippets.index(p.a),
                b: snippets.index(p.b),
                ..*p
            })
            .collect();
        let mut rows = Renumbering::default();
        let mut steps = Vec::new();
        let mut new_snippets = Vec::with_capacity(snippets.old.len());
        for &s in &snippets.old {
            let old = self.snippets[s];
            let offset = steps.len();
            steps.extend(self.snippet_steps(s).iter().map(|&r| rows.index(r)));
            new_snippets.push(crate::dataset::SnippetRecord { offset, ..old });
        }
        PreferenceDataset {
            observations: self.observations.rows(&rows.old),
            steps,
            snippets: new_snippets,
            pairs: new_pairs,
            observation_classes: self
                .observation_classes
                .as_ref()
                .map(|c| rows.old.iter().map(|&r| c[r]).collect()),
            meta: self.meta.clone(),
        }
    }
}

impl ObservationStore {
    /// A store of rows `rows` of this one, in that order (same shape and encoding).
    pub fn rows(&self, rows: &[usize]) -> ObservationStore {
        let n = self.row_len();
        let data = match &self.data {
            ObservationData::F32(v) => ObservationData::F32(
                rows.iter()
                    .flat_map(|&r| &v[r * n..(r + 1) * n])
                    .copied()
                    .collect(),
            ),
            ObservationData::U8 { data, scale } => ObservationData::U8 {
                data: rows
                    .iter()
                    .flat_map(|&r| &data[r * n..(r + 1) * n])
                    .copied()
                    .collect(),
                scale: *scale,
            },
        };
        ObservationStore {
            shape: self.shape.clone(),
            data,
        }
    }
}
