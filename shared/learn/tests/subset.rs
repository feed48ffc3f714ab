//! A dataset cut down to some pairs keeps exactly what those pairs show: each pair's states,
//! true returns and labels are the original's, only used rows remain (shared rows once), the
//! classes follow their rows, and the result is a valid dataset that survives its file.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

use std::path::Path;

use ddt_learn::dataset::file::{dataset_bytes, parse_dataset};
use ddt_learn::dataset::{
    DatasetMeta, ObservationData, ObservationStore, PairRecord, PreferenceDataset, SnippetRecord,
    Split,
};

/// 6 u8 rows of 2 values; 4 snippets of 2 steps that reuse rows (as MNIST grids do).
fn shared_rows() -> PreferenceDataset {
    let snippet = |offset, true_return| SnippetRecord {
        offset,
        len: 2,
        true_return,
    };
    let pair = |a, b, label, split| PairRecord { a, b, label, split };
    PreferenceDataset {
        observations: ObservationStore {
            shape: vec![2],
            data: ObservationData::U8 {
                data: (0..12).collect(),
                scale: 0.5,
            },
        },
        // Snippet 0: rows 5, 1; 1: rows 1, 2; 2: rows 0, 0; 3: rows 4, 5.
        steps: vec![5, 1, 1, 2, 0, 0, 4, 5],
        snippets: vec![
            snippet(0, 1.0),
            snippet(2, 2.0),
            snippet(4, 3.0),
            snippet(6, 4.0),
        ],
        pairs: vec![
            pair(0, 1, 1.0, Split::Train),
            pair(2, 3, 0.0, Split::Train),
            pair(3, 1, 0.5, Split::Validation),
        ],
        observation_classes: Some(vec![Some(0), Some(1), None, Some(3), Some(4), Some(5)]),
        meta: DatasetMeta::new("toy", "tests/subset.rs", None, "hand"),
    }
}

fn states(d: &PreferenceDataset, snippet: usize) -> Vec<f32> {
    let mut v = Vec::new();
    d.extend_snippet(snippet, &mut v);
    v
}

#[test]
fn a_subset_keeps_the_pairs_states_and_only_their_rows() {
    let full = shared_rows();
    let chosen = [full.pairs[2], full.pairs[0]];
    let sub = full.subset(&chosen);
    sub.validate(Path::new("subset")).unwrap();
    // Snippets in first-use order: 3, 1, 0; rows 4, 5, 1, 2 (5 and 1 shared, once each).
    assert_eq!(sub.snippets.len(), 3);
    assert_eq!(sub.observations.len(), 4);
    assert_eq!(sub.steps, vec![0, 1, 2, 3, 1, 2]);
    assert_eq!(
        sub.observation_classes,
        Some(vec![Some(4), Some(5), Some(1), None])
    );
    for (new, old) in sub.pairs.iter().zip(&chosen) {
        assert_eq!((new.label, new.split), (old.label, old.split));
        assert_eq!(states(&sub, new.a), states(&full, old.a));
        assert_eq!(states(&sub, new.b), states(&full, old.b));
        assert_eq!(
            sub.snippets[new.a].true_return,
            full.snippets[old.a].true_return
        );
    }
    // Row 4 of the original is bytes 8, 9 at scale 0.5.
    assert_eq!(states(&sub, 0)[..2], [4.0, 4.5]);
    let bytes = dataset_bytes(Path::new("subset"), &sub).unwrap();
    assert_eq!(parse_dataset(Path::new("subset"), &bytes).unwrap(), sub);
}

#[test]
fn the_subset_of_every_pair_drops_only_unused_rows() {
    let full = shared_rows();
    let sub = full.subset(&full.pairs);
    // Row 3 is in no snippet.
    assert_eq!(sub.observations.len(), 5);
    assert_eq!(sub.pairs.len(), 3);
    for (new, old) in sub.pairs.iter().zip(&full.pairs) {
        assert_eq!(states(&sub, new.a), states(&full, old.a));
        assert_eq!(states(&sub, new.b), states(&full, old.b));
    }
}
