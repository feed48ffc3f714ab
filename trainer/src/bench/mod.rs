//! `ddt-train bench`: training throughput of reward trees and the CNN baselines, measured here.
//!
//! Each case times full optimiser steps (forward, Bradley-Terry loss, backward, Adam) on
//! batches of the paper's shapes with random pixels and labels (the speed does not depend on
//! the values), twice in the same run: on the hand-derived gradient that training uses, and on
//! burn's autodiff (the baseline). As a further in-run reference it times ddt-core's inference
//! over the same batch's states. The MNIST cases (simple nodes) run on one thread; the Atari
//! case (sophisticated nodes) and the CNN baselines time the hand-derived path on one thread
//! and on all cores. PPO (`ppo`) is timed end to end, hand-derived against autodiff.

pub mod ppo;

use std::ops::Range;
use std::time::{Duration, Instant};

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Tensor, TensorData};
use ddt_core::format::InputSpec;
use ddt_core::RewardTree;

use ddt_learn::adam::{Adam, AdamSettings};
use ddt_learn::baselines::NativeCnn;
use ddt_learn::pairs::PairStates;
use ddt_learn::rng::Rng;
use ddt_learn::tree::{SimpleTree, SophisticatedTree};

use crate::model::{cpu_device, params, BurnInit, LeafConfig, NodeConfig, RewardDdtConfig};
use crate::train::{bradley_terry_loss, PairTensors};

/// One measured case.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchResult {
    /// What was measured.
    pub name: String,
    /// Optimiser steps timed.
    pub steps: usize,
    /// Hand-derived steps timed.
    pub native_steps: usize,
    /// Preference pairs per second through full training steps, hand-derived gradient.
    pub native_pairs_per_second: f64,
    /// Preference pairs per second through full training steps, burn autodiff.
    pub train_pairs_per_second: f64,
    /// States per second through ddt-core inference of the exported tree (the same states).
    pub inference_states_per_second: f64,
}

/// One case's random inputs: `m` = batch x 2 x snippet images of 784 pixels, the selection
/// matrix that sums each snippet, and the pairs' labels.
struct BenchInputs {
    batch: usize,
    snippet: usize,
    m: usize,
    pixels: Vec<f32>,
    sel: Vec<f32>,
    labels: Vec<f32>,
}

impl BenchInputs {
    fn draw(batch: usize, snippet: usize, rng: &mut Rng) -> Self {
        let m = batch * 2 * snippet;
        let pixels: Vec<f32> = (0..m * 784).map(|_| rng.uniform() as f32).collect();
        let sel: Vec<f32> = (0..m)
            .flat_map(|r| (0..2 * batch).map(move |c| if r / snippet == c { 1.0 } else { 0.0 }))
            .collect();
        let labels: Vec<f32> = (0..batch)
            .map(|_| if rng.bernoulli(0.5) { 1.0 } else { 0.0 })
            .collect();
        Self {
            batch,
            snippet,
            m,
            pixels,
            sel,
            labels,
        }
    }

    /// The states as a fresh array (every step copies them, as training does from a dataset).
    fn states(&self) -> ndarray::Array2<f32> {
        ndarray::Array2::from_shape_vec((self.m, 784), self.pixels.clone())
            .unwrap_or_else(|e| panic!("{e}"))
    }
}

/// Runs `step` 10 times to warm up, then for at least `min_time`; returns the steps timed and
/// the seconds they took.
fn timed(min_time: Duration, mut step: impl FnMut()) -> (usize, f64) {
    for _ in 0..10 {
        step();
    }
    let (t0, mut steps) = (Instant::now(), 0);
    while t0.elapsed() < min_time {
        step();
        steps += 1;
    }
    (steps, t0.elapsed().as_secs_f64())
}

/// Times burn-autodiff training steps of `model`; returns the trained model, steps and seconds.
fn burn_steps(
    model: crate::model::RewardDdt,
    inputs: &BenchInputs,
    min_time: Duration,
) -> (crate::model::RewardDdt, usize, f64) {
    let device = cpu_device().autodiff();
    let mut optim = AdamConfig::new().init();
    let (m, batch) = (inputs.m, inputs.batch);
    let mut step = |model: crate::model::RewardDdt| {
        // Tensors are rebuilt every step, as training does from the dataset.
        let x = Tensor::<2>::from_data(TensorData::new(inputs.pixels.clone(), [m, 784]), &device);
        let s =
            Tensor::<2>::from_data(TensorData::new(inputs.sel.clone(), [m, 2 * batch]), &device);
        let y = Tensor::<1>::from_data(TensorData::new(inputs.labels.clone(), [batch]), &device);
        let loss = bradley_terry_loss(model.forward(x).soft_reward, s, y);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        optim.step(1e-3, model, grads)
    };
    // `step` consumes the model and returns the updated one.
    let mut slot = Some(model);
    let (steps, seconds) = timed(min_time, || slot = slot.take().map(&mut step));
    let model = slot.unwrap_or_else(|| panic!("every step returns the model"));
    (model, steps, seconds)
}

/// Times hand-derived training steps of `tree`'s simple twin; returns steps and seconds.
fn native_steps(tree: &RewardTree, inputs: &BenchInputs, min_time: Duration) -> (usize, f64) {
    let mut simple = SimpleTree::from_tree(tree, false).unwrap_or_else(|e| panic!("{e}"));
    let mut adam = Adam::new(AdamSettings::new(1e-3, 0.0), &simple.slot_lengths());
    let snippet = inputs.snippet;
    let ranges: Vec<_> = (0..inputs.batch)
        .map(|k| {
            let a = 2 * k * snippet;
            (a..a + snippet, a + snippet..a + 2 * snippet)
        })
        .collect();
    timed(min_time, || {
        let ps = PairStates {
            states: inputs.states(),
            ranges: ranges.clone(),
            labels: inputs.labels.clone(),
            targets: None,
            classes: None,
        };
        let (_, grads) = simple.loss_and_grads(&ps.as_batch(), 0.0);
        simple.apply(&mut adam, &grads);
    })
}

/// Times `depth`-deep IL trees on batches of `batch` pairs of two `snippet`-image snippets.
pub fn bench_case(
    name: &str,
    depth: usize,
    batch: usize,
    snippet: usize,
    r_max: f32,
    min_time: Duration,
) -> BenchResult {
    let device = cpu_device().autodiff();
    let mut rng = Rng::new(1);
    let config = RewardDdtConfig {
        input: InputSpec::Image {
            channels: 1,
            height: 28,
            width: 28,
            value_range: [0.0, 1.0],
            normalization: None,
        },
        depth,
        beta: 1.0,
        train_beta: false,
        node: NodeConfig::Simple,
        leaves: LeafConfig::Interpolation { r_min: 0.0, r_max },
    };
    let model = config
        .init(&device, &mut rng)
        .unwrap_or_else(|e| panic!("bench config: {e}"));
    let inputs = BenchInputs::draw(batch, snippet, &mut rng);
    let (model, steps, train_seconds) = burn_steps(model, &inputs, min_time);
    let tree = model
        .export(Default::default())
        .unwrap_or_else(|e| panic!("export: {e}"));
    let (native_steps, native_seconds) = native_steps(&tree, &inputs, min_time);
    let states = inputs.states();
    let (t1, mut calls) = (Instant::now(), 0);
    while t1.elapsed() < min_time / 4 {
        std::hint::black_box(
            tree.forward_batch(states.view())
                .unwrap_or_else(|e| panic!("{e}")),
        );
        calls += 1;
    }
    BenchResult {
        name: name.into(),
        steps,
        native_steps,
        native_pairs_per_second: (native_steps * batch) as f64 / native_seconds,
        train_pairs_per_second: (steps * batch) as f64 / train_seconds,
        inference_states_per_second: (calls * inputs.m) as f64 / t1.elapsed().as_secs_f64(),
    }
}

/// The two cases: MNIST 0-3 (depth 2, 5 images) and 0-9 (depth 4, 10 images), batch 32.
pub fn run(min_time: Duration) -> Vec<BenchResult> {
    vec![
        bench_case(
            "mnist-0-3 depth-2 IL, batch 32 pairs x 2 x 5 images",
            2,
            32,
            5,
            3.0,
            min_time,
        ),
        bench_case(
            "mnist-0-9 depth-4 IL, batch 32 pairs x 2 x 10 images",
            4,
            32,
            10,
            9.0,
            min_time,
        ),
    ]
}

/// States [M * f], each pair's (a, b) rows, labels.
type RandomPairs = (Vec<f32>, Vec<(Range<usize>, Range<usize>)>, Vec<f32>);

/// `pairs` pairs of `snippet`-state snippets of `f` values each, uniform in [0, 1), stored
/// pair by pair (a's states, then b's), with random 0/1 labels.
fn random_pairs(rng: &mut Rng, pairs: usize, snippet: usize, f: usize) -> RandomPairs {
    let pixels = (0..pairs * 2 * snippet * f)
        .map(|_| rng.uniform() as f32)
        .collect();
    let ranges = (0..pairs)
        .map(|k| {
            let a = 2 * k * snippet;
            (a..a + snippet, a + snippet..a + 2 * snippet)
        })
        .collect();
    let labels = (0..pairs)
        .map(|_| if rng.bernoulli(0.5) { 1.0 } else { 0.0 })
        .collect();
    (pixels, ranges, labels)
}

/// States per second of `step` (which handles `states` states), after one warm-up call, over at
/// least `min` and at least one call.
fn states_per_second(states: usize, min: Duration, step: &mut dyn FnMut()) -> f64 {
    step();
    let (t0, mut steps) = (Instant::now(), 0);
    while steps == 0 || t0.elapsed() < min {
        step();
        steps += 1;
    }
    (steps * states) as f64 / t0.elapsed().as_secs_f64()
}

/// The Atari case: what one sophisticated-node step costs.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ConvBenchResult {
    /// What was measured.
    pub name: String,
    /// Stacks per second through full training steps, hand-derived gradient, one thread.
    pub native_stacks_per_second: f64,
    /// The same on `threads` threads.
    pub native_threaded_stacks_per_second: f64,
    /// Threads of the threaded measurement.
    pub threads: usize,
    /// Stacks per second through full training steps, burn autodiff (ndarray backend).
    pub burn_stacks_per_second: f64,
    /// Stacks per second through ddt-core inference of the exported tree, one thread.
    pub inference_stacks_per_second: f64,
    /// The same through ddt-core's per-node convolutions (the path before the shared one).
    pub inference_per_node_stacks_per_second: f64,
}

/// The paper's Atari tree: depth 2, conv 4 -> 4, kernel 7, stride 2 on 4 x 84 x 84 stacks, IL
/// leaves.
fn atari_config() -> RewardDdtConfig {
    RewardDdtConfig {
        input: InputSpec::Image {
            channels: 4,
            height: 84,
            width: 84,
            value_range: [0.0, 1.0],
            normalization: None,
        },
        depth: 2,
        beta: 1.0,
        train_beta: false,
        node: NodeConfig::Sophisticated {
            out_channels: 4,
            kernel: 7,
            stride: 2,
            padding: 0,
            leaky_relu_slope: 0.01,
        },
        leaves: LeafConfig::Interpolation {
            r_min: 0.0,
            r_max: 1.0,
        },
    }
}

/// Times full steps of the paper's Atari tree (depth 2, conv 4 -> 4, kernel 7, stride 2 on
/// 4 x 84 x 84 stacks, IL leaves, penalty 0.05) on `pairs` pairs of 25-stack snippets.
pub fn bench_atari(pairs: usize, min_time: Duration) -> ConvBenchResult {
    let device = cpu_device().autodiff();
    let mut rng = Rng::new(2);
    let config = atari_config();
    let mut model = config
        .init(&device, &mut rng)
        .unwrap_or_else(|e| panic!("bench config: {e}"));
    let snippet = 25;
    let m = pairs * 2 * snippet;
    let f = 4 * 84 * 84;
    let (pixels, ranges, labels) = random_pairs(&mut rng, pairs, snippet, f);
    let batch = || PairStates {
        states: ndarray::Array2::from_shape_vec((m, f), pixels.clone())
            .unwrap_or_else(|e| panic!("{e}")),
        ranges: ranges.clone(),
        labels: labels.clone(),
        targets: None,
        classes: None,
    };
    let timed = |min: Duration, step: &mut dyn FnMut()| states_per_second(m, min, step);
    let mut optim = AdamConfig::new().init();
    let burn = timed(min_time, &mut || {
        let ps = batch();
        let (x, sel, y) = ps.tensors(&device);
        let out = model.forward(x);
        let loss =
            bradley_terry_loss(out.soft_reward.clone(), sel, y) + model.routing_penalty(&out, 0.05);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(1e-4, model.clone(), grads);
    });
    let tree = model
        .export(Default::default())
        .unwrap_or_else(|e| panic!("export: {e}"));
    let threads = ddt_learn::parallel::threads();
    let native = |threads: usize| {
        let mut conv = SophisticatedTree::from_tree(&tree, false).unwrap_or_else(|e| panic!("{e}"));
        let mut adam = Adam::new(AdamSettings::new(1e-4, 0.0), &conv.slot_lengths());
        timed(min_time, &mut || {
            let ps = batch();
            let (_, grads) = conv
                .loss_and_grads(&ps.as_batch(), 0.05, threads)
                .unwrap_or_else(|e| panic!("{e}"));
            conv.apply(&mut adam, &grads);
        })
    };
    let one = native(1);
    let all = native(threads);
    let (inference, per_node) = atari_inference(&tree, &batch().states, min_time / 4);
    ConvBenchResult {
        name: format!(
            "atari depth-2 sophisticated IL (conv 4->4 k7 s2, penalty 0.05), batch {pairs} pairs x 2 x 25 stacks"
        ),
        native_stacks_per_second: one,
        native_threaded_stacks_per_second: all,
        threads,
        burn_stacks_per_second: burn,
        inference_stacks_per_second: inference,
        inference_per_node_stacks_per_second: per_node,
    }
}

/// ddt-core's inference of `states` in stacks per second, one thread: the batch forward (all
/// nodes' convolutions on shared patches), then state by state through per-node convolutions.
fn atari_inference(tree: &RewardTree, states: &ndarray::Array2<f32>, min: Duration) -> (f64, f64) {
    let m = states.nrows();
    let shared = states_per_second(m, min, &mut || {
        std::hint::black_box(
            tree.forward_batch(states.view())
                .unwrap_or_else(|e| panic!("{e}")),
        );
    });
    let mut buffers = tree.buffers();
    let per_node = states_per_second(m, min, &mut || {
        for row in states.outer_iter() {
            let row = row.as_slice().unwrap_or(&[]);
            std::hint::black_box(
                tree.forward_state_per_node(row, &mut buffers)
                    .unwrap_or_else(|e| panic!("{e}")),
            );
        }
    });
    (shared, per_node)
}

/// A CNN baseline's step and forward throughput, hand-derived vs burn.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CnnBenchResult {
    /// What was measured.
    pub name: String,
    /// States per second through full training steps (forward, loss, backward, Adam), burn
    /// autodiff (ndarray backend).
    pub burn_states_per_second: f64,
    /// The same on the hand-derived gradient, one thread.
    pub native_states_per_second: f64,
    /// The same on `threads` threads.
    pub native_threaded_states_per_second: f64,
    /// Threads of the threaded measurements.
    pub threads: usize,
    /// States per second through burn's forward alone (how validation scored them before).
    pub burn_forward_states_per_second: f64,
    /// States per second through the hand-written forward, `threads` threads (validation now).
    pub native_forward_states_per_second: f64,
}

/// Times full training steps of the CNN `config` on `pairs` pairs of `snippet`-state snippets
/// with random inputs and labels, on burn's autodiff and on the hand-derived gradient.
pub fn bench_cnn(
    name: &str,
    config: &crate::model::CnnRewardConfig,
    pairs: usize,
    snippet: usize,
    min_time: Duration,
) -> CnnBenchResult {
    let device = cpu_device().autodiff();
    let mut rng = Rng::new(4);
    let m = pairs * 2 * snippet;
    let f = config.input_len();
    let (pixels, ranges, labels) = random_pairs(&mut rng, pairs, snippet, f);
    // The batch's states are copied into a fresh array every step, as training gathers them.
    let batch = || PairStates {
        states: ndarray::Array2::from_shape_vec((m, f), pixels.clone())
            .unwrap_or_else(|e| panic!("{e}")),
        ranges: ranges.clone(),
        labels: labels.clone(),
        targets: None,
        classes: None,
    };
    let timed = |min: Duration, step: &mut dyn FnMut()| states_per_second(m, min, step);
    let mut model = config
        .init(&device, &mut Rng::new(5))
        .unwrap_or_else(|e| panic!("bench config: {e}"));
    let native_model =
        NativeCnn::new(config, params::flatten(&model)).unwrap_or_else(|e| panic!("{e}"));
    let mut optim = AdamConfig::new().init();
    let burn = timed(min_time, &mut || {
        let ps = batch();
        let (x, sel, y) = ps.tensors(&device);
        let loss = bradley_terry_loss(model.forward(x), sel, y);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(1e-4, model.clone(), grads);
    });
    let threads = ddt_learn::parallel::threads();
    let native = |threads: usize| {
        let mut cnn = native_model.clone();
        let mut adam = Adam::new(AdamSettings::new(1e-4, 0.0), &cnn.slot_lengths());
        timed(min_time, &mut || {
            let ps = batch();
            let (_, grads) = cnn
                .loss_and_grads(&ps.as_batch(), threads)
                .unwrap_or_else(|e| panic!("{e}"));
            cnn.apply(&mut adam, &grads);
        })
    };
    let one = native(1);
    let all = native(threads);
    let plain = cpu_device();
    let inference_model = config
        .init(&plain, &mut Rng::new(5))
        .unwrap_or_else(|e| panic!("bench config: {e}"));
    let burn_forward = timed(min_time / 2, &mut || {
        let x = Tensor::<2>::from_data(TensorData::new(pixels.clone(), [m, f]), &plain);
        std::hint::black_box(crate::model::ddt::values(inference_model.forward(x)));
    });
    let states = batch().states;
    let native_forward = timed(min_time / 2, &mut || {
        std::hint::black_box(
            native_model
                .rewards_on(states.view(), threads)
                .unwrap_or_else(|e| panic!("{e}")),
        );
    });
    CnnBenchResult {
        name: name.into(),
        burn_states_per_second: burn,
        native_states_per_second: one,
        native_threaded_states_per_second: all,
        threads,
        burn_forward_states_per_second: burn_forward,
        native_forward_states_per_second: native_forward,
    }
}

/// The paper's two CNN baselines at their training batches: MNIST (32 pairs x 2 x 5 digits)
/// and T-REX on Atari (1 pair x 2 x 25 stacks).
pub fn run_cnn(min_time: Duration) -> Vec<CnnBenchResult> {
    vec![
        bench_cnn(
            "MNIST CNN (conv 1->5 k7, conv 5->1 k5, FC 324-10-1), batch 32 pairs x 2 x 5 digits",
            &crate::model::CnnRewardConfig::mnist(),
            32,
            5,
            min_time,
        ),
        bench_cnn(
            "T-REX CNN (4 convs of 16, k 7/5/3/3, FC 784-64-1), batch 1 pair x 2 x 25 stacks",
            &crate::model::CnnRewardConfig::trex(),
            1,
            25,
            min_time,
        ),
    ]
}
