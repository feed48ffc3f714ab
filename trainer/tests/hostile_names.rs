//! Files from strangers: feature names and file names with markup, entities, quotes, a CDATA
//! end and a right-to-left mark go through the real `ddt-train` (a tree file, and a dataset
//! trained on and explained); every SVG written parses as XML, holds no script element or event
//! attribute, and shows the names as given. Names the format refuses (a newline, 10,000
//! characters) are named errors, in trees and in datasets.
#![allow(missing_docs, clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use ddt_learn::dataset::file::{read_dataset, write_dataset};

const HOSTILE_TREE: &str = include_str!("../../shared/tests/fixtures/hostile_names.json");
const SCRIPT: &str = "<script>alert(1)</script>";
const QUOTES: &str = "pole&angle \"q\" 'a' ]]> \u{200F}rtl";

mod common;

use common::{ok, refused};

fn fresh(name: &str) -> PathBuf {
    common::fresh("hostile", name)
}

/// Parses every SVG in `dir` as XML and checks it holds no script and no event attribute;
/// returns all their texts.
fn svg_texts(dir: &Path) -> Vec<String> {
    let mut texts = Vec::new();
    let mut svgs = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "svg") {
            continue;
        }
        svgs += 1;
        let text = std::fs::read_to_string(&path).unwrap();
        let doc = roxmltree::Document::parse(&text)
            .unwrap_or_else(|e| panic!("{} is not XML: {e}", path.display()));
        for node in doc.descendants() {
            if node.is_element() {
                let tag = node.tag_name().name().to_ascii_lowercase();
                assert!(
                    tag != "script" && tag != "foreignobject",
                    "<{tag}> in {}",
                    path.display()
                );
                for a in node.attributes() {
                    assert!(
                        !a.name().to_ascii_lowercase().starts_with("on"),
                        "event attribute {} in {}",
                        a.name(),
                        path.display()
                    );
                }
            }
            if let Some(t) = node.text() {
                texts.push(t.to_string());
            }
        }
    }
    assert!(svgs > 0, "no SVG in {}", dir.display());
    texts
}

/// The dataset file at `path` with its feature name "velocity" changed to "two\nlines" in the
/// header (the metadata is JSON inside a JSON string, so the newline is written `\\n`).
fn with_newline_name(path: &Path) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[8..8 + n]).unwrap();
    assert!(header.contains("velocity"));
    let mut edited = header.trim_end().replacen("velocity", "two\\\\nlines", 1);
    while !edited.len().is_multiple_of(8) {
        edited.push(' ');
    }
    let mut out = (edited.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(edited.as_bytes());
    out.extend_from_slice(&bytes[8 + n..]);
    out
}

#[test]
fn a_hostile_tree_file_explains_into_valid_svg_showing_its_names() {
    let dir = fresh("tree");
    let file = "evil<b> & 'x'.json";
    std::fs::write(dir.join(file), HOSTILE_TREE).unwrap();
    ok(&["explain", file, "--out", "figs"], &dir);
    let texts = svg_texts(&dir.join("figs"));
    assert!(
        texts.iter().any(|t| t == file),
        "the file name as the title: {texts:?}"
    );
    let legend = texts
        .iter()
        .find(|t| t.starts_with("p(left) over"))
        .unwrap();
    assert!(
        legend.contains(SCRIPT) && legend.contains(QUOTES),
        "{legend}"
    );
    let printed = ok(&["inspect", file], &dir);
    assert!(printed.contains(SCRIPT), "{printed}");
}

#[test]
fn names_the_format_refuses_are_named_errors() {
    let dir = fresh("refused");
    let mut tree: serde_json::Value = serde_json::from_str(HOSTILE_TREE).unwrap();
    for (name, found) in [
        (
            "two\nlines".to_string(),
            "control character '\\n' at byte 3",
        ),
        ("x".repeat(10_000), "10000 characters"),
        (String::new(), "0 characters"),
    ] {
        tree["input"]["names"][0] = name.into();
        std::fs::write(dir.join("t.json"), tree.to_string()).unwrap();
        let err = refused(&["explain", "t.json"], &dir);
        assert!(
            err.contains("t.json") && err.contains("input.names[0]") && err.contains(found),
            "{err}"
        );
        assert!(
            err.contains("1..=256 characters without control characters"),
            "{err}"
        );
    }
}

#[test]
fn a_dataset_with_hostile_names_trains_and_explains_into_valid_svg() {
    let dir = fresh("dataset");
    common::cartpole_data(&dir, "cp.safetensors");
    let mut data = read_dataset(&dir.join("cp.safetensors")).unwrap();
    let n = data.meta.feature_names.len();
    assert_eq!(n, 4, "CartPole observations");
    data.meta.feature_names = [SCRIPT, "velocity", QUOTES, "angular velocity"]
        .map(String::from)
        .to_vec();
    write_dataset(&dir.join("evil.safetensors"), &data).unwrap();
    ok(
        &[
            "train",
            "--data",
            "evil.safetensors",
            "--preset",
            "fast",
            "--progress",
            "none",
            "--out",
            "tree.json",
        ],
        &dir,
    );
    let tree = std::fs::read_to_string(dir.join("tree.json")).unwrap();
    let tree: serde_json::Value = serde_json::from_str(&tree).unwrap();
    assert_eq!(tree["input"]["names"], serde_json::json!([SCRIPT, QUOTES]));
    ok(
        &[
            "explain",
            "tree.json",
            "--data",
            "evil.safetensors",
            "--out",
            "figs",
        ],
        &dir,
    );
    let texts = svg_texts(&dir.join("figs"));
    assert!(
        texts
            .iter()
            .any(|t| t.contains(SCRIPT) && t.contains(QUOTES)),
        "{texts:?}"
    );
    // The writer refuses a newline in a feature name, and so does the reader in a file made by
    // other code: the header edited by hand, as an outsider's writer might produce it.
    data.meta.feature_names[1] = "two\nlines".into();
    let err = write_dataset(&dir.join("never.safetensors"), &data).unwrap_err();
    assert!(
        err.to_string().contains("metadata.feature_names[1]"),
        "{err}"
    );
    assert!(!dir.join("never.safetensors").exists());
    std::fs::write(
        dir.join("bad.safetensors"),
        with_newline_name(&dir.join("evil.safetensors")),
    )
    .unwrap();
    let err = refused(&["data", "validate", "bad.safetensors"], &dir);
    assert!(
        err.contains("bad.safetensors") && err.contains("metadata.feature_names[1]"),
        "{err}"
    );
}

#[test]
fn a_dataset_of_huge_constant_values_validates_trains_and_exports() {
    // Every value 1e30 (and f32::MAX): finite, so the dataset is valid, and the display range
    // of a constant feature must still be a range in f32 (1e30 +- 1 is 1e30: the export failed
    // after training, leaving a run directory behind).
    use ddt_learn::dataset::store::ObservationData;
    for (name, value) in [("e30", 1e30_f32), ("max", f32::MAX)] {
        let dir = fresh(&format!("huge-{name}"));
        common::cartpole_data(&dir, "cp.safetensors");
        let mut data = read_dataset(&dir.join("cp.safetensors")).unwrap();
        match &mut data.observations.data {
            ObservationData::F32(v) => v.iter_mut().for_each(|x| *x = value),
            ObservationData::U8 { .. } => panic!("CartPole observations are f32"),
        }
        // Names other than CartPole's (whose display ranges are the track's and the angle's).
        data.meta.feature_names = ["p", "q", "r", "s"].map(String::from).to_vec();
        write_dataset(&dir.join("huge.safetensors"), &data).unwrap();
        let text = ok(&["data", "validate", "huge.safetensors"], &dir);
        assert!(text.contains("huge.safetensors: valid"), "{text}");
        ok(
            &[
                "train",
                "--data",
                "huge.safetensors",
                "--preset",
                "fast",
                "--progress",
                "none",
                "--out",
                "tree.json",
            ],
            &dir,
        );
        let tree: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("tree.json")).unwrap()).unwrap();
        for r in tree["input"]["display_ranges"].as_array().unwrap() {
            let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
            assert!(
                lo < hi && lo <= f64::from(value) && f64::from(value) <= hi,
                "{r}"
            );
        }
        let text = ok(&["inspect", "tree.json"], &dir);
        assert!(text.contains("features [p, r]"), "{text}");
    }
}
