//! The streaming reader gives exactly `RewardTree::from_json`'s outcome (the same tree, or the
//! same message) for any file cut into any chunks, and parses the nodes while bytes arrive.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/support.rs"]
mod support;

use ddt_core::{RewardTree, TreeStreamReader};
use proptest::prelude::*;

const FIXTURES: [&str; 4] = [
    include_str!("fixtures/cartpole_depth2_crl.json"),
    include_str!("fixtures/hostile_names.json"),
    include_str!("fixtures/image_depth1_il_normalized.json"),
    include_str!("fixtures/image_depth1_sophisticated.json"),
];

/// The stream reader's outcome for `bytes` in chunks of `chunk` bytes, as JSON of the tree or
/// the message.
fn streamed(bytes: &[u8], chunk: usize) -> Result<String, String> {
    let mut reader = TreeStreamReader::new(bytes.len());
    for part in bytes.chunks(chunk.max(1)) {
        reader.push(part).map_err(|e| e.to_string())?;
    }
    reader
        .finish()
        .map(|t| t.to_json())
        .map_err(|e| e.to_string())
}

/// `from_json`'s outcome for the same bytes (as the browser decodes them).
fn whole(bytes: &[u8]) -> Result<String, String> {
    RewardTree::from_json(&String::from_utf8_lossy(bytes))
        .map(|t| t.to_json())
        .map_err(|e| e.to_string())
}

#[test]
fn fixtures_in_any_chunks_read_as_from_json_reads_them() {
    for text in FIXTURES {
        let compact =
            serde_json::to_string(&serde_json::from_str::<serde_json::Value>(text).unwrap())
                .unwrap();
        for t in [text, compact.as_str()] {
            for chunk in [1, 2, 7, 64, 4096, t.len()] {
                assert_eq!(
                    streamed(t.as_bytes(), chunk),
                    whole(t.as_bytes()),
                    "chunk {chunk}"
                );
            }
            assert!(whole(t.as_bytes()).is_ok());
        }
    }
}

#[test]
fn nodes_are_parsed_before_the_file_has_arrived() {
    let text = include_str!("fixtures/cartpole_depth2_crl.json");
    let end = text.find("\"leaves\"").unwrap();
    let mut reader = TreeStreamReader::new(0);
    reader.push(&text.as_bytes()[..end]).unwrap();
    assert_eq!(reader.nodes_read(), 3);
    reader.push(&text.as_bytes()[end..]).unwrap();
    assert_eq!(
        reader.finish().unwrap().to_json(),
        RewardTree::from_json(text).unwrap().to_json()
    );
}

#[test]
fn unusual_but_valid_or_invalid_layouts_read_as_from_json_reads_them() {
    let base = include_str!("fixtures/cartpole_depth2_crl.json");
    let nodes_at = base.find("\"nodes\"").unwrap();
    let variants = [
        // Another `nodes` key nested before the real one (in metadata), and a string holding one.
        base.replacen(
            "{",
            r#"{"metadata": {"nodes": [1, {"a": "]"}]}, "note": "\"nodes\": [","#,
            1,
        ),
        // The key spelled with an escape (the same key to serde: read whole).
        base.replacen("\"nodes\"", r#""node\u0073""#, 1),
        // Two `nodes` keys (serde's duplicate field).
        base.replacen("{", r#"{"nodes": [], "#, 1),
        // Whitespace everywhere JSON allows it.
        base.replacen("\"nodes\": [", "\"nodes\"\r\n\t :\n [ \n", 1),
        // An empty array, a trailing comma, an element that is not an object, a stray bracket.
        format!(
            "{}\"nodes\": [], \"x\": {}",
            &base[..nodes_at],
            &base[nodes_at..]
        ),
        base.replacen("}\n  ]", "},\n  ]", 1),
        base.replacen("\"nodes\": [", "\"nodes\": [1, ", 1),
        base.replacen("\"nodes\": [", "\"nodes\": [{]}, ", 1),
        // Not an object at the root; text after the root.
        format!("[{base}]"),
        format!("{base} x"),
        // Another format's name or version.
        base.replacen("\"version\": 1", "\"version\": 2", 1),
        base.replacen("\"bias\": 0.0", "\"bias\": 1e39", 1),
    ];
    for v in &variants {
        for chunk in [1, 5, v.len()] {
            assert_eq!(streamed(v.as_bytes(), chunk), whole(v.as_bytes()), "{v}");
        }
    }
    // Invalid UTF-8 in a node: from_json's message for the decoded text.
    let mut bad = base.as_bytes().to_vec();
    let at = base.find("\"simple\"").unwrap() + 2;
    bad[at] = 0xff;
    assert_eq!(streamed(&bad, 3), whole(&bad));
    assert!(whole(&bad).is_err());
}

#[test]
fn a_file_past_the_bound_is_refused_as_it_grows() {
    let mut reader = TreeStreamReader::new(usize::MAX);
    let chunk = vec![b' '; 1 << 20];
    let mut refused = None;
    for i in 0..300 {
        if let Err(e) = reader.push(&chunk) {
            refused = Some((i, e.to_string()));
            break;
        }
    }
    let (i, e) = refused.unwrap();
    assert_eq!(i, 256, "{e}");
    assert!(e.contains("268435456"), "{e}");
}

proptest! {
    #[test]
    fn random_trees_in_random_chunks_read_as_from_json_reads_them(
        (file, _) in support::feature_tree(4),
        chunk in 1usize..300,
        pretty in any::<bool>(),
    ) {
        let text = if pretty {
            serde_json::to_string_pretty(&file).unwrap()
        } else {
            serde_json::to_string(&file).unwrap()
        };
        prop_assert_eq!(streamed(text.as_bytes(), chunk), whole(text.as_bytes()));
    }

    #[test]
    fn damaged_files_read_as_from_json_reads_them(
        which in 0usize..4,
        at in any::<prop::sample::Index>(),
        byte in prop::sample::select(b"{}[],:\"\\ 0-.e1anx\n".to_vec()),
        cut in any::<bool>(),
        chunk in 1usize..100,
    ) {
        let mut bytes = FIXTURES[which].as_bytes().to_vec();
        let i = at.index(bytes.len());
        if cut {
            bytes.truncate(i);
        } else {
            bytes[i] = byte;
        }
        prop_assert_eq!(streamed(&bytes, chunk), whole(&bytes));
    }
}
