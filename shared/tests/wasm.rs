//! The wasm32 build gives the native build's numbers, in a real browser (headless Chromium).
//! Run: `cargo test -p ddt-core --target wasm32-unknown-unknown`.
#![cfg(target_arch = "wasm32")]
#![allow(missing_docs, clippy::unwrap_used)]

use wasm_bindgen_test::{console_log, wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

#[path = "common/golden_cases.rs"]
mod golden_cases;

#[wasm_bindgen_test]
fn golden_cases_match_the_hand_computed_numbers_in_wasm() {
    for case in golden_cases::cases() {
        golden_cases::check_case(&case).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[wasm_bindgen_test]
fn the_transcendentals_give_the_native_bits_in_wasm() {
    golden_cases::check_pinned_transcendentals().unwrap_or_else(|e| panic!("{e}"));
}

#[wasm_bindgen_test]
fn golden_heatmap_matches_in_wasm() {
    let tree = ddt_core::RewardTree::from_json(golden_cases::IMAGE_IL).unwrap();
    let h = tree.pixel_heatmap(0).unwrap();
    for (got, want) in h.values.iter().zip(golden_cases::IMAGE_IL_HEATMAP) {
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    }
}

#[wasm_bindgen_test]
fn bad_files_are_rejected_with_the_same_message_in_wasm() {
    let text = golden_cases::CARTPOLE.replacen("\"depth\": 2", "\"depth\": 40", 1);
    let e = ddt_core::RewardTree::from_json(&text)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "at `depth`: expected an integer in 1..=12, found 40");
}

/// Single-state inference time of a depth-4 simple tree on 784 inputs, measured with
/// performance.now() over 20,000 calls (printed; the assertion only guards a gross regression).
#[wasm_bindgen_test]
fn single_state_depth4_mnist_timing() {
    let text = bench_tree_json(4, 784);
    let tree = ddt_core::RewardTree::from_json(&text).unwrap();
    let mut buffers = tree.buffers();
    let x: Vec<f32> = (0..784).map(|i| ((i * 37) % 100) as f32 / 100.0).collect();
    let perf = web_sys::window().unwrap().performance().unwrap();
    let mut sink = 0.0;
    for _ in 0..2000 {
        sink += tree.forward_state(&x, &mut buffers).unwrap().soft_reward;
    }
    let calls = 20_000;
    let t0 = perf.now();
    for _ in 0..calls {
        sink += tree.forward_state(&x, &mut buffers).unwrap().soft_reward;
    }
    let us = (perf.now() - t0) * 1000.0 / calls as f64;
    console_log!("wasm single-state depth-4 784-input forward: {us:.3} us/call (sink {sink:.1})");
    assert!(us < 1000.0, "{us} us per call");
}

/// Single-stack inference time of the paper's Atari tree (depth 2, 3 sophisticated nodes:
/// conv 4 -> 4, kernel 7, stride 2 on 4x84x84, linear 6084 -> 1), performance.now() over 20
/// batches of 10 calls after 20 warm-up calls: the median batch per call (the steady state; a
/// batch that ran while V8 was still compiling the optimised code, or beside another process,
/// is an outlier, not the median), the fastest and slowest batch and the mean over all 200
/// (printed; the target is under 1 ms; the assertion only guards a gross regression).
#[wasm_bindgen_test]
fn single_stack_depth2_atari_timing() {
    let tree = ddt_core::RewardTree::from_json(&atari_tree_json()).unwrap();
    let mut buffers = tree.buffers();
    let x: Vec<f32> = (0..4 * 84 * 84)
        .map(|i| ((i * 37) % 256) as f32 / 255.0)
        .collect();
    let perf = web_sys::window().unwrap().performance().unwrap();
    let mut sink = 0.0;
    for _ in 0..20 {
        sink += tree.forward_state(&x, &mut buffers).unwrap().soft_reward;
    }
    let (batches, calls) = (20, 10);
    let mut per_call: Vec<f64> = (0..batches)
        .map(|_| {
            let t0 = perf.now();
            for _ in 0..calls {
                sink += tree.forward_state(&x, &mut buffers).unwrap().soft_reward;
            }
            (perf.now() - t0) / calls as f64
        })
        .collect();
    let mean = per_call.iter().sum::<f64>() / batches as f64;
    per_call.sort_by(f64::total_cmp);
    let median = (per_call[batches / 2 - 1] + per_call[batches / 2]) / 2.0;
    console_log!(
        "wasm single-stack depth-2 Atari forward: {median:.3} ms/call (median of {batches} batches of {calls}; fastest {:.3}, slowest {:.3}, mean {mean:.3}; sink {sink:.1})",
        per_call[0],
        per_call[batches - 1]
    );
    assert!(median < 100.0, "{median} ms per call");
}

fn atari_tree_json() -> String {
    let values = |n: usize, seed: usize, scale: f32| -> String {
        (0..n)
            .map(|j| {
                format!(
                    "{:.4}",
                    (((seed * 131 + j * 17) % 200) as f32 - 100.0) * scale
                )
            })
            .collect::<Vec<_>>()
            .join(",")
    };
    let nodes: Vec<String> = (0..3)
        .map(|i| {
            format!(
                "{{\"kind\":\"sophisticated\",\"conv\":{{\"out_channels\":4,\"kernel\":7,\"stride\":2,\"padding\":0,\"weights\":[{}],\"bias\":[0.01,0.02,0.03,0.04]}},\"leaky_relu_slope\":0.01,\"weights\":[{}],\"bias\":0.1}}",
                values(4 * 4 * 49, i, 1e-3),
                values(6084, i + 7, 1e-4)
            )
        })
        .collect();
    format!(
        "{{\"format\":\"ddt-reward-tree\",\"version\":1,\"input\":{{\"kind\":\"image\",\"channels\":4,\"height\":84,\"width\":84,\"value_range\":[0,1]}},\"depth\":2,\"beta\":1.0,\"nodes\":[{}],\"leaves\":{{\"kind\":\"interpolation\",\"r_min\":0,\"r_max\":1,\"logits\":[[0.1,0.0],[0.2,0.0],[0.3,0.0],[0.4,0.0]]}}}}",
        nodes.join(",")
    )
}

fn bench_tree_json(depth: usize, dim: usize) -> String {
    let n_nodes = (1 << depth) - 1;
    let nodes: Vec<String> = (0..n_nodes)
        .map(|i| {
            let w: Vec<String> = (0..dim)
                .map(|j| {
                    format!(
                        "{:.4}",
                        (((i * 131 + j * 17) % 200) as f32 - 100.0) / 1000.0
                    )
                })
                .collect();
            format!(
                "{{\"kind\":\"simple\",\"weights\":[{}],\"bias\":0.1}}",
                w.join(",")
            )
        })
        .collect();
    let logits: Vec<String> = (0..1 << depth)
        .map(|l| format!("[{}, 0.0]", l as f32 * 0.1))
        .collect();
    format!(
        "{{\"format\":\"ddt-reward-tree\",\"version\":1,\"input\":{{\"kind\":\"image\",\"channels\":1,\"height\":28,\"width\":{},\"value_range\":[0,1]}},\"depth\":{depth},\"beta\":1.0,\"nodes\":[{}],\"leaves\":{{\"kind\":\"interpolation\",\"r_min\":0,\"r_max\":9,\"logits\":[{}]}}}}",
        dim / 28,
        nodes.join(","),
        logits.join(",")
    )
}
