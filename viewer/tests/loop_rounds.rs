//! The loop bundle reader of the explorer's round picker: rounds, their trees and numbers read
//! back, bad bundles refused by field, and the `[` / `]` stepping kept within the rounds.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

use ddt_viewer::loop_rounds::{parse_rounds, stepped};

fn tree() -> serde_json::Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../www/trees/cartpole.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn round(k: usize, labels: usize, tree: serde_json::Value) -> serde_json::Value {
    serde_json::json!({
        "record": { "round": k, "agent_steps": 61440 * k, "labels_before": labels.saturating_sub(25), "labels_after": labels,
                    "return_in": 200.0, "return_out": 12.5, "theta_star_degrees": 9.18, "asked": 25 },
        "added": { "count": 25, "second": 10, "first": 9, "ties": 6, "mean_clip_return": 7.5 },
        "tree": tree,
    })
}

fn bundle(rounds: Vec<serde_json::Value>) -> String {
    serde_json::json!({ "format": "ddt-loop-rounds", "version": 1, "config": {}, "rounds": rounds })
        .to_string()
}

#[test]
fn rounds_read_back_with_their_trees_and_numbers() {
    let text = bundle(vec![round(0, 0, tree()), round(1, 25, tree())]);
    let rounds = parse_rounds(&text).unwrap();
    assert_eq!(rounds.len(), 2);
    assert_eq!(rounds[1].record.labels_after, 25);
    assert_eq!(rounds[1].added.ties, 6);
    assert_eq!(rounds[1].tree.input_len(), 2);
    let s = rounds[1].summary();
    assert!(s.starts_with("round 1: the agent (61440 steps, reward from 0 labels) returns 200.0 from the usual start, 12.5 from the edge; 25 labels added (10 second clip better, 9 first, 6 ties"), "{s}");
    assert!(s.ends_with("theta* at the edge +9.18°"), "{s}");
}

#[test]
fn bad_bundles_are_refused_by_field() {
    let mut other = tree();
    other["input"]["names"] = serde_json::json!(["a", "b"]);
    let mut broken = tree();
    broken["nodes"] = serde_json::json!([]);
    for (text, says) in [
        (bundle(vec![]), "rounds: expected 1 to"),
        (
            bundle(vec![round(0, 0, tree()), round(1, 25, other)]),
            "rounds[1].tree: expected the first round's input",
        ),
        (bundle(vec![round(0, 0, broken)]), "rounds[0].tree"),
        (
            serde_json::json!({ "format": "ddt-tree", "version": 1, "rounds": [] }).to_string(),
            "format: expected \"ddt-loop-rounds\"",
        ),
        ("{".to_string(), "a loop bundle's JSON"),
    ] {
        let err = parse_rounds(&text).unwrap_err();
        assert!(err.contains(says), "{err}");
    }
}

#[test]
fn stepping_stays_within_the_rounds() {
    assert_eq!(stepped(0, -1, 5), 0);
    assert_eq!(stepped(3, 1, 5), 4);
    assert_eq!(stepped(4, 1, 5), 4);
    assert_eq!(stepped(2, -1, 5), 1);
}
