//! The training loop's loss trajectory on a tiny dataset is pinned: the native run must equal
//! the committed fixture (which the wasm32 test in `wasm.rs` compares the browser's run to).
//! Regenerate after an intended change with `DDT_WRITE_FIXTURES=1 cargo test -p ddt-learn
//! --test trajectory`.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/tiny.rs"]
mod tiny;

const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/trajectory.json"
);

#[test]
fn the_native_trajectory_matches_the_fixture() {
    let (losses, validation) = tiny::trajectory(20);
    assert_eq!(losses.len(), 20);
    // Six full epochs and part of the seventh (3 batches per epoch).
    assert_eq!(validation.len(), 6);
    if std::env::var_os("DDT_WRITE_FIXTURES").is_some() {
        let text = serde_json::json!({ "losses": losses, "validation": validation }).to_string();
        std::fs::write(FIXTURE, text + "\n").unwrap();
    }
    let fixture: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(FIXTURE).unwrap()).unwrap();
    let want = |k: &str| -> Vec<f64> { serde_json::from_value(fixture[k].clone()).unwrap() };
    // Within 1e-6 relative rather than bit for bit: the GEMM kernel ndarray picks depends on
    // the CPU's features (AVX, FMA), which reorders f32 sums in the last bits.
    let close = |got: &[f64], want: &[f64], what: &str| {
        assert_eq!(got.len(), want.len(), "{what}");
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() <= 1e-6 * w.abs(),
                "{what}: {g} vs fixture {w}"
            );
        }
    };
    close(&losses, &want("losses"), "batch losses");
    close(&validation, &want("validation"), "validation losses");
    // It learns: the last epoch's mean loss is below the first's (ln 2 = 0.693 at the start).
    assert!(losses[19] < losses[2], "{losses:?}");
}
