//! A person's answers as a dataset file: pair k is answer k (labels as P(b better), held-out
//! answers as validation pairs), the metadata records the session, and bad answers are refused
//! with the answer's number.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/tiny.rs"]
mod tiny;

use std::path::Path;

use ddt_learn::dataset::file::{dataset_bytes, parse_dataset};
use ddt_learn::dataset::human::{human_dataset, HumanLabel, LabellingInfo, HUMAN_LABELER};
use ddt_learn::dataset::Split;

fn info() -> LabellingInfo {
    LabellingInfo {
        labeller: "ada".into(),
        written: "2026-12-16T12:00:00Z".into(),
        source_name: "tiny.safetensors".into(),
        source_fingerprint: "sha256:ab".into(),
        strategy: "uncertain".into(),
        skipped: vec![7],
    }
}

fn answer(pair: usize, label: f32, held_out: bool) -> HumanLabel {
    HumanLabel {
        pair,
        label,
        swapped: pair.is_multiple_of(2),
        held_out,
        at_ms: 1000.0 * pair as f64,
    }
}

#[test]
fn answers_become_the_pairs_of_a_valid_file_with_the_session_in_its_metadata() {
    let pool = tiny::dataset();
    let labels = [
        answer(5, 1.0, false),
        answer(0, 0.5, false),
        answer(3, 0.0, true),
    ];
    let d = human_dataset(&pool, &labels, &info()).unwrap();
    d.validate(Path::new("human")).unwrap();
    assert_eq!(d.pairs.len(), 3);
    let splits: Vec<Split> = d.pairs.iter().map(|p| p.split).collect();
    assert_eq!(splits, [Split::Train, Split::Train, Split::Validation]);
    for (new, l) in d.pairs.iter().zip(&labels) {
        let old = pool.pairs[l.pair];
        assert_eq!(new.label, l.label);
        assert_eq!(
            d.snippets[new.a].true_return,
            pool.snippets[old.a].true_return
        );
        assert_eq!(
            d.snippets[new.b].true_return,
            pool.snippets[old.b].true_return
        );
    }
    // Pairs (5, 12), (0, 3), (3, 2): 5 distinct snippets of 3 states, each its own rows.
    assert_eq!(d.snippets.len(), 5);
    assert_eq!(d.observations.len(), 15);
    assert_eq!(d.meta.labeler, HUMAN_LABELER);
    assert_eq!(d.meta.source, "tiny.safetensors labelled by ada");
    let l = &d.meta.extra["labelling"];
    assert_eq!(l["source_pairs"], serde_json::json!([5, 0, 3]));
    assert_eq!(l["shown_swapped"], serde_json::json!([false, true, false]));
    assert_eq!(
        l["labelled_at_ms"],
        serde_json::json!([5000.0, 0.0, 3000.0])
    );
    assert_eq!(l["skipped_pairs"], serde_json::json!([7]));
    assert_eq!(l["source_labeler"], "true return");
    let bytes = dataset_bytes(Path::new("human"), &d).unwrap();
    assert_eq!(parse_dataset(Path::new("human"), &bytes).unwrap(), d);
}

#[test]
fn bad_answers_are_refused_naming_the_answer() {
    let pool = tiny::dataset();
    let e = |labels: &[HumanLabel]| {
        human_dataset(&pool, labels, &info())
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        e(&[answer(1, 1.0, false), answer(16, 1.0, false)]),
        "label 1: expected a pair of the pool (< 16), found 16"
    );
    assert_eq!(
        e(&[answer(2, 1.5, false)]),
        "label 0: expected a label in [0, 1], found 1.5"
    );
    assert_eq!(
        e(&[answer(2, 1.0, false), answer(2, 0.0, true)]),
        "label 1: expected each pair once, found pair 2 again"
    );
    assert_eq!(e(&[]), "labels: expected at least one, found 0");
}
