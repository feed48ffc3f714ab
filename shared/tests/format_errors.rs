//! Every rule of the format rejects a broken file with a message naming the JSON path, what
//! was expected and what was found; no input panics the reader.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

use ddt_core::{FormatError, RewardTree};
use serde_json::{json, Value};

const CARTPOLE: &str = include_str!("fixtures/cartpole_depth2_crl.json");
const SOPHISTICATED: &str = include_str!("fixtures/image_depth1_sophisticated.json");

fn mutated(base: &str, edit: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(base).unwrap();
    edit(&mut v);
    v.to_string()
}

fn error_of(text: &str) -> FormatError {
    RewardTree::from_json(text).expect_err("must be rejected")
}

#[track_caller]
fn assert_message(text: &str, parts: &[&str]) {
    let msg = error_of(text).to_string();
    for p in parts {
        assert!(msg.contains(p), "message {msg:?} lacks {p:?}");
    }
}

#[test]
fn unknown_format_and_version() {
    assert_message(
        &mutated(CARTPOLE, |v| v["format"] = json!("onnx")),
        &["`format`", "ddt-reward-tree", "onnx"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| v["version"] = json!(2)),
        &["`version`", "expected 1", "found 2"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| {
            v.as_object_mut().unwrap().remove("format");
        }),
        &["`format`", "no `format` field"],
    );
    assert_message("[1, 2, 3]", &["`.`"]);
    assert_message("{\"format\": \"ddt-reward-tree\", \"version\": 1", &["EOF"]);
}

#[test]
fn wrong_lengths_name_the_array() {
    assert_message(
        &mutated(CARTPOLE, |v| v["nodes"][1]["weights"] = json!([1.0])),
        &["nodes[1].weights", "expected 2 weights", "found 1"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| {
            v["nodes"].as_array_mut().unwrap().pop();
        }),
        &["`nodes`", "3 nodes", "found 2 nodes"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| v["leaves"]["logits"][3] = json!([0.0])),
        &["leaves.logits[3]", "expected 2 logits", "found 1"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| {
            v["leaves"]["logits"].as_array_mut().unwrap().pop();
        }),
        &["leaves.logits", "expected 4 logit vectors"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| v["input"]["display_ranges"] = json!([[0, 1]])),
        &["input.display_ranges", "expected 2"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| {
            v["input"]["display_ranges"][1] = json!([1, -1])
        }),
        &["input.display_ranges[1]", "low < high"],
    );
}

#[test]
fn feature_names_are_bounded_and_free_of_control_characters() {
    for (name, found) in [
        ("a\tb".to_string(), "control character '\\t' at byte 1"),
        (
            "\u{85}".to_string(),
            "control character '\\u{85}' at byte 0",
        ),
        ("y".repeat(257), "257 characters"),
        (String::new(), "0 characters"),
    ] {
        let text = mutated(CARTPOLE, |v| v["input"]["names"][1] = name.clone().into());
        assert_message(
            &text,
            &[
                "input.names[1]",
                "expected 1..=256 characters without control characters",
                found,
            ],
        );
    }
    // Markup, quotes and right-to-left marks are names like any other (escaped where drawn).
    let text = mutated(CARTPOLE, |v| {
        v["input"]["names"][1] = "<b>\"&\u{200F}".into()
    });
    assert!(RewardTree::from_json(&text).is_ok());
    let text = mutated(CARTPOLE, |v| {
        v["input"]["names"][1] = "\u{e9}".repeat(256).into()
    });
    assert!(
        RewardTree::from_json(&text).is_ok(),
        "256 characters (512 bytes) fit"
    );
}

#[test]
fn depth_out_of_range_is_rejected_before_allocating() {
    // 2^63 nodes would never fit: the depth check comes first.
    assert_message(
        &mutated(CARTPOLE, |v| v["depth"] = json!(63)),
        &["`depth`", "1..=12", "found 63"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| v["depth"] = json!(0)),
        &["`depth`", "found 0"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| v["depth"] = json!(-1)),
        &["depth", "invalid value"],
    );
}

#[test]
fn non_finite_numbers_and_bad_rewards() {
    // JSON has no NaN; a literal beyond f32's range is refused where it is read (it would be
    // infinity in f32), in a node's field as anywhere else.
    let text = CARTPOLE.replacen("\"bias\": 1.0", "\"bias\": 1e39", 1);
    assert_message(&text, &["nodes[2].bias", "number out of range", "line 14"]);
    let text = CARTPOLE.replacen("[0.0, 10.0]", "[0.0, 1e40]", 1);
    assert_message(&text, &["nodes[0].weights[1]", "number out of range"]);
    let text = CARTPOLE.replacen("\"beta\": 1.0", "\"beta\": -1e39", 1);
    assert_message(&text, &["beta", "number out of range"]);
    assert_message(
        &mutated(CARTPOLE, |v| v["beta"] = json!(0.0)),
        &["`beta`", "> 0"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| v["leaves"]["rewards"] = json!([])),
        &["leaves.rewards", "found 0"],
    );
    assert_message(
        &mutated(
            CARTPOLE,
            |v| v["leaves"] = json!({"kind": "interpolation", "r_min": 1.0, "r_max": 1.0, "logits": [[0,0],[0,0],[0,0],[0,0]]}),
        ),
        &["`leaves`", "r_min < r_max", "r_min = 1, r_max = 1"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| v["nodes"][0]["weights"][0] = json!("big")),
        &["nodes[0]", "invalid type", "expected f32", "line 1"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| v["nodes"][0]["kind"] = json!("oblique")),
        &["nodes[0]", "unknown variant"],
    );
    assert_message(
        &mutated(CARTPOLE, |v| v["nodes"][0]["extra"] = json!(1)),
        &["nodes[0]", "unknown field"],
    );
}

#[test]
fn node_objects_are_read_in_any_order_with_serde_s_messages() {
    // `kind` anywhere in the object (the reader picks the variant at the end).
    let last = CARTPOLE.replacen(
        r#"{"kind": "simple", "weights": [0.0, 10.0], "bias": 0.0}"#,
        r#"{"bias": 0.0, "weights": [0.0, 10.0], "kind": "simple"}"#,
        1,
    );
    assert_ne!(last, CARTPOLE);
    let (a, b) = (
        RewardTree::from_json(&last).unwrap(),
        RewardTree::from_json(CARTPOLE).unwrap(),
    );
    assert_eq!(a.spec(), b.spec());
    let node = |edit: fn(&mut Value)| mutated(CARTPOLE, |v| edit(&mut v["nodes"][1]));
    assert_message(
        &node(|n| n.as_object_mut().unwrap().remove("kind").map(drop).unwrap()),
        &["nodes[1]", "missing field `kind`"],
    );
    assert_message(
        &node(|n| n.as_object_mut().unwrap().remove("bias").map(drop).unwrap()),
        &["nodes[1]", "missing field `bias`"],
    );
    assert_message(
        &node(|n| n["leaky_relu_slope"] = json!(0.01)),
        &[
            "nodes[1]",
            "unknown field `leaky_relu_slope`",
            "`kind`, `weights`, `bias`",
        ],
    );
    assert_message(
        &node(|n| n["kind"] = json!("sophisticated")),
        &["nodes[1]", "missing field `conv`"],
    );
    assert_message(
        &node(|n| *n = json!([1, 2])),
        &["nodes[1]", "invalid type: sequence", "a node object"],
    );
    let twice = CARTPOLE.replacen(r#""bias": 0.0}"#, r#""bias": 0.0, "bias": 1.0}"#, 1);
    assert_message(&twice, &["nodes[0]", "duplicate field `bias`"]);
    assert_message(
        &node(|n| n["weights"][0] = json!(null)),
        &["nodes[1].weights[0]", "invalid type: null", "expected f32"],
    );
}

#[test]
fn convolutions_that_do_not_fit_the_input() {
    assert_message(
        &mutated(SOPHISTICATED, |v| {
            v["nodes"][0]["conv"]["kernel"] = json!(4)
        }),
        &[
            "nodes[0].conv.kernel",
            "no larger than the padded input",
            "found 4",
        ],
    );
    assert_message(
        &mutated(SOPHISTICATED, |v| {
            v["nodes"][0]["conv"]["stride"] = json!(0)
        }),
        &["nodes[0].conv.stride", ">= 1"],
    );
    assert_message(
        &mutated(SOPHISTICATED, |v| {
            v["nodes"][0]["weights"] = json!([1.0, 2.0])
        }),
        &["nodes[0].weights", "1 x 2 x 2", "found 2"],
    );
    assert_message(
        &mutated(SOPHISTICATED, |v| {
            v["nodes"][0]["conv"]["weights"] = json!([1.0])
        }),
        &["nodes[0].conv.weights", "expected 8", "found 1"],
    );
    assert_message(
        &mutated(SOPHISTICATED, |v| {
            v["input"] = json!({"kind": "features", "names": ["a"]})
        }),
        &["nodes[0].kind", "need an image input"],
    );
    assert_message(
        &mutated(SOPHISTICATED, |v| v["input"]["height"] = json!(1u64 << 40)),
        &["`input`", "channels x height x width"],
    );
    assert_message(
        &mutated(SOPHISTICATED, |v| {
            v["input"]["normalization"] = json!({"mean": [0, 0], "std": [1, 0]})
        }),
        &["input.normalization.std[1]", "> 0"],
    );
}

#[test]
fn oversized_text_is_refused_before_parsing() {
    let text = " ".repeat(ddt_core::format::MAX_FILE_BYTES + 1);
    assert!(matches!(error_of(&text), FormatError::TooLarge { .. }));
}

#[test]
fn mismatched_observations_name_expected_and_found_shapes() {
    let tree = RewardTree::from_json(CARTPOLE).unwrap();
    let mut b = tree.buffers();
    let e = tree
        .forward_state(&[1.0, 2.0, 3.0], &mut b)
        .unwrap_err()
        .to_string();
    assert!(e.contains("[2]") && e.contains("[3]"), "{e}");
    let e = tree
        .forward_batch(ndarray::Array2::zeros((4, 3)).view())
        .unwrap_err()
        .to_string();
    assert!(e.contains("[4, 2]") && e.contains("[4, 3]"), "{e}");
    let other = RewardTree::from_json(SOPHISTICATED).unwrap();
    let e = tree
        .forward_state(&[0.0, 0.0], &mut other.buffers())
        .unwrap_err()
        .to_string();
    assert!(e.contains("buffers"), "{e}");
    let e = tree
        .forward_batch_nd(ndarray::ArrayD::zeros(vec![3, 2, 1]).view())
        .unwrap_err()
        .to_string();
    assert!(e.contains("[3, 2]"), "{e}");
    assert!(tree.pixel_heatmaps().is_err());
}

#[test]
fn every_prefix_and_byte_flip_of_a_golden_file_is_handled() {
    // A cheap exhaustive sweep that keeps the reader honest in every test run; the long fuzz
    // run is `cargo run --release -p ddt-core --example fuzz_reader`.
    for text in [CARTPOLE, SOPHISTICATED] {
        let bytes = text.as_bytes();
        for cut in 0..bytes.len() {
            let _ = RewardTree::from_json(&String::from_utf8_lossy(&bytes[..cut]));
        }
        for i in 0..bytes.len() {
            for b in [b'9', b'-', b'[', b'"', b'e'] {
                let mut m = bytes.to_vec();
                m[i] = b;
                let _ = RewardTree::from_json(&String::from_utf8_lossy(&m));
            }
        }
    }
}

#[test]
fn the_fuzz_regressions_are_rejected_or_read_without_panicking() {
    // shared/fuzz/regressions holds the smallest input of each distinct error (variant and JSON
    // path) the fuzzer found (shared/examples/fuzz_reader.rs `minimise`); each must still
    // produce an error or a valid tree.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("corpus directory") {
        let bytes = std::fs::read(entry.expect("entry").path()).expect("readable");
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(tree) = RewardTree::from_json(&text) {
            RewardTree::from_json(&tree.to_json())
                .expect("a tree that was read can be written and read");
        }
        n += 1;
    }
    assert!(n > 100, "the regression set has only {n} files");
}
