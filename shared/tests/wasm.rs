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

/// Benchmark (ignored by the test command; `scripts/bench-wasm.sh` runs it): single-state
/// inference time of a depth-4 simple tree on 784 inputs, performance.now() over 10 batches of
/// 2,000 calls after 2,000 warm-up calls: the median batch per call beside the fastest and the
/// slowest.
#[wasm_bindgen_test]
#[ignore]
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
    let per_call = batch_times(&perf, 10, 2000, || {
        sink += tree.forward_state(&x, &mut buffers).unwrap().soft_reward;
    });
    console_log!(
        "wasm single-state depth-4 784-input forward: median {:.3} us/call (10 batches of 2000; fastest {:.3}, slowest {:.3}; sink {sink:.1})",
        1000.0 * median(&per_call),
        1000.0 * per_call[0],
        1000.0 * per_call[per_call.len() - 1]
    );
}

/// Sorted per-call times (ms) of `batches` batches of `calls` calls of `f`.
fn batch_times(
    perf: &web_sys::Performance,
    batches: usize,
    calls: usize,
    mut f: impl FnMut(),
) -> Vec<f64> {
    let mut per_call: Vec<f64> = (0..batches)
        .map(|_| {
            let t0 = perf.now();
            for _ in 0..calls {
                f();
            }
            (perf.now() - t0) / calls as f64
        })
        .collect();
    per_call.sort_by(f64::total_cmp);
    per_call
}

/// The median of sorted `v`.
fn median(v: &[f64]) -> f64 {
    let n = v.len();
    if n.is_multiple_of(2) {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    } else {
        v[n / 2]
    }
}

/// The shared convolution of the paper's Atari tree (depth 2, 3 sophisticated nodes: conv
/// 4 -> 4, kernel 7, stride 2 on 4x84x84, linear 6084 -> 1) against the per-node convolutions
/// it replaced, in the same run: 20 batches of 10 calls each after 20 warm-up calls, the median
/// batch per call of each (printed with the fastest and slowest). A regression guard on the
/// ratio, not on the clock: the shared path must stay at least twice as fast as the per-node
/// one (a ratio of 1 is the shared path gone; `scripts/bench-wasm.sh` and docs/performance.md give the
/// measured spread). Both give the same rewards within float rounding.
#[wasm_bindgen_test]
fn single_stack_depth2_atari_shared_convolution_beats_per_node() {
    let tree = ddt_core::RewardTree::from_json(&atari_tree_json()).unwrap();
    let mut buffers = tree.buffers();
    let x: Vec<f32> = (0..4 * 84 * 84)
        .map(|i| ((i * 37) % 256) as f32 / 255.0)
        .collect();
    let perf = web_sys::window().unwrap().performance().unwrap();
    let shared = tree.forward_state(&x, &mut buffers).unwrap().soft_reward;
    let per_node = tree
        .forward_state_per_node(&x, &mut buffers)
        .unwrap()
        .soft_reward;
    assert!((shared - per_node).abs() < 1e-4, "{shared} vs {per_node}");
    let mut sink = 0.0;
    for _ in 0..20 {
        sink += tree.forward_state(&x, &mut buffers).unwrap().soft_reward;
        sink += tree
            .forward_state_per_node(&x, &mut buffers)
            .unwrap()
            .soft_reward;
    }
    let fast = batch_times(&perf, 20, 10, || {
        sink += tree.forward_state(&x, &mut buffers).unwrap().soft_reward;
    });
    let slow = batch_times(&perf, 20, 10, || {
        sink += tree
            .forward_state_per_node(&x, &mut buffers)
            .unwrap()
            .soft_reward;
    });
    let ratio = median(&slow) / median(&fast);
    console_log!(
        "wasm single-stack depth-2 Atari forward: shared convolution median {:.3} ms/call (fastest {:.3}, slowest {:.3}), per-node {:.3} ms/call (fastest {:.3}, slowest {:.3}): {ratio:.2}x (20 batches of 10; sink {sink:.1})",
        median(&fast),
        fast[0],
        fast[fast.len() - 1],
        median(&slow),
        slow[0],
        slow[slow.len() - 1]
    );
    assert!(
        ratio >= 2.0,
        "regression guard: the shared convolution is {ratio:.2}x the per-node one (bound 2x)"
    );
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
