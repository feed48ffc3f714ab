//! The label tab's training speed: one epoch of the page's tree (the pool's preset, as
//! `ddt-train train` and the tab train it) on 100 answers of each bundled pool (the pools' own
//! labels, every 5th held out), median of 20 epochs after 20 of warm-up (the browser compiles hot
//! wasm again, optimised, after a while). Ignored by the test
//! command (it measures, it does not check); `scripts/bench-label.sh` runs it natively and in
//! headless Chromium (release) in one go and prints the two side by side.
#![allow(missing_docs, clippy::unwrap_used)]

use ddt_learn::dataset::file::parse_dataset;
use ddt_learn::dataset::human::{human_dataset, HumanLabel, LabellingInfo};
use ddt_learn::dataset::Split;
use ddt_learn::learner::NativeLearner;
use ddt_learn::metrics::Step;
use ddt_learn::presets::{default_model, default_train, preset_values, ModelKind, Preset};
use ddt_learn::TrainSession;

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

const POOLS: [(&str, &[u8]); 2] = [
    (
        "cartpole",
        include_bytes!("../../www/pools/cartpole.safetensors"),
    ),
    (
        "mnist-0-3",
        include_bytes!("../../www/pools/mnist-0-3.safetensors"),
    ),
];

#[cfg(target_arch = "wasm32")]
fn now_ms() -> f64 {
    web_sys::window().unwrap().performance().unwrap().now()
}

#[cfg(not(target_arch = "wasm32"))]
fn now_ms() -> f64 {
    use std::sync::OnceLock;
    static START: OnceLock<std::time::Instant> = OnceLock::new();
    START
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_secs_f64()
        * 1e3
}

/// Epochs run before timing, and timed.
const WARM_UP: usize = 20;
/// See [`WARM_UP`].
const MEASURED: usize = 20;

/// Median milliseconds of one epoch on 100 answers of `bytes`' pool.
fn epoch_ms(name: &str, bytes: &[u8]) -> f64 {
    let pool = parse_dataset(std::path::Path::new(name), bytes).unwrap();
    let labels: Vec<HumanLabel> = pool
        .pair_indices(Split::Train)
        .into_iter()
        .take(100)
        .enumerate()
        .map(|(k, pair)| HumanLabel {
            pair,
            label: pool.pairs[pair].label,
            swapped: false,
            held_out: (k + 1) % 5 == 0,
            at_ms: 0.0,
        })
        .collect();
    let info = LabellingInfo {
        labeller: "bench".into(),
        written: String::new(),
        source_name: name.into(),
        source_fingerprint: String::new(),
        strategy: "random".into(),
        skipped: vec![],
    };
    let data = human_dataset(&pool, &labels, &info).unwrap();
    let preset = preset_values(&pool.meta.environment, Preset::Paper, ModelKind::Ddt);
    let model = default_model(&pool, ModelKind::Ddt, &preset).unwrap();
    let mut config = default_train(&preset);
    config.epochs = WARM_UP + MEASURED;
    config.patience = config.epochs;
    let mut rng = TrainSession::<NativeLearner>::init_rng(&config);
    let learner = NativeLearner::init(&model, config.gradient, &mut rng)
        .unwrap()
        .unwrap();
    let mut session = TrainSession::new_owned(data, &model, &config, learner).unwrap();
    let mut times = Vec::new();
    let mut t0 = now_ms();
    loop {
        match session.step().unwrap() {
            Step::Epoch(_) => {
                let t = now_ms();
                times.push(t - t0);
                t0 = t;
            }
            Step::Finished => break,
            Step::Batch { .. } => {}
        }
    }
    let mut measured = times[WARM_UP..].to_vec();
    measured.sort_by(f64::total_cmp);
    measured[measured.len() / 2]
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
#[ignore = "a measurement: scripts/bench-label.sh runs it"]
fn one_epoch_on_100_answers() {
    let target = if cfg!(target_arch = "wasm32") {
        "wasm"
    } else {
        "native"
    };
    for (name, bytes) in POOLS {
        let ms = epoch_ms(name, bytes);
        let line = format!("label-bench {target} {name}: one epoch on 100 answers (80 train, 20 held out), median of {MEASURED}: {ms:.3} ms");
        #[cfg(target_arch = "wasm32")]
        wasm_bindgen_test::console_log!("{line}");
        #[cfg(not(target_arch = "wasm32"))]
        println!("{line}");
        assert!(ms.is_finite() && ms >= 0.0);
    }
}
