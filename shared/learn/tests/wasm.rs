//! The learning code in a real browser (headless Chromium): a depth-2 tree trained for 20 steps
//! on a tiny dataset follows the native loss trajectory (the fixture `trajectory.rs` pins)
//! within 1e-5 relative, and a dataset file round-trips through the reader.
//! Run: `cargo test -p ddt-learn --target wasm32-unknown-unknown`.
#![cfg(target_arch = "wasm32")]
#![allow(missing_docs, clippy::unwrap_used)]

use wasm_bindgen_test::{console_log, wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

#[path = "common/tiny.rs"]
mod tiny;

const FIXTURE: &str = include_str!("fixtures/trajectory.json");

#[wasm_bindgen_test]
fn training_in_the_browser_follows_the_native_trajectory() {
    let (losses, validation) = tiny::trajectory(20);
    let fixture: serde_json::Value = serde_json::from_str(FIXTURE).unwrap();
    let want = |k: &str| -> Vec<f64> { serde_json::from_value(fixture[k].clone()).unwrap() };
    let (native, native_validation) = (want("losses"), want("validation"));
    assert_eq!(losses.len(), 20);
    let mut worst = 0.0f64;
    for (got, want) in losses
        .iter()
        .chain(&validation)
        .zip(native.iter().chain(&native_validation))
    {
        let rel = (got - want).abs() / want.abs().max(1e-12);
        worst = worst.max(rel);
        assert!(rel < 1e-5, "{got} vs native {want}");
    }
    console_log!("wasm training: 20 steps, worst relative difference to native {worst:e}");
}

#[wasm_bindgen_test]
fn a_dataset_file_round_trips_in_the_browser() {
    let data = tiny::dataset();
    let name = std::path::Path::new("tiny.safetensors");
    let bytes = ddt_learn::dataset::file::dataset_bytes(name, &data).unwrap();
    let back = ddt_learn::dataset::file::parse_dataset(name, &bytes).unwrap();
    assert_eq!(back, data);
    let e = ddt_learn::dataset::file::parse_dataset(name, &bytes[..bytes.len() - 1])
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("tiny.safetensors: data section"), "{e}");
}
