//! # ddt-learn: learning reward trees from preferences, without burn
//!
//! The code that learns, in one definition for the command line (`ddt-train`), the browser
//! (wasm32) and Python: everything here is plain Rust on ndarray, with gradients derived by
//! hand and tested against burn's autodiff in ddt-train. In data-flow order:
//!
//! - [`dataset`]: the preference dataset and its safetensors file (`trainer/DATASETS.md`),
//!   read with every size bounded before allocation;
//! - [`pairs`]: the states of a batch of pairs, and preference accuracy on them;
//! - [`config`]: what a model is (trees, MLP, CNN), checked, with seeded initial parameters;
//! - [`loss`]: the Bradley-Terry loss with soft labels and its gradient per state (and the
//!   classification loss of [`classify`], a tree trained on labelled observations);
//! - [`tree`]: reward trees' forward and backward (simple and sophisticated nodes, CRL and IL
//!   leaves, trained beta, the routing penalty); [`conv`]: patches and LeakyReLU;
//! - [`baselines`]: the MLP's forward and the CNN's forward and backward;
//! - [`adam`]: Adam with weight decay, its state serialisable;
//! - [`presets`]: each environment's default model and training settings (`--preset`);
//! - [`query`]: which pairs a person labels next (random, or the most uncertain);
//! - [`rlhf`]: the RLHF loop's rounds (clips of an agent's episodes, queries, simulated
//!   teachers, the growing dataset, warm-started retraining);
//! - [`train_config`]: what a run is asked to do; [`learner`]: a model taking one optimiser
//!   step per batch; [`session`]: the training loop, driven batch by batch or with a deadline;
//!   [`checkpoint`]: what a run keeps to resume; [`metrics`]: what it reports every epoch;
//! - [`snapshot`]: a model's parameters as runs save them, and baselines' model files;
//!   [`run_dir`]: where a run keeps them (the one place its file names are spelled).
//!
//! [`rng`] seeds every stage; [`parallel`] is the one place work is spread over threads (none
//! on wasm32). Errors are [`LearnError`]s.

pub mod adam;
pub mod baselines;
pub mod checkpoint;
pub mod classify;
pub mod config;
pub mod conv;
pub mod dataset;
pub mod distill;
pub mod error;
pub mod learner;
pub mod loss;
pub mod metrics;
pub mod pairs;
pub mod parallel;
pub mod presets;
pub mod query;
pub mod rlhf;
pub mod rng;
pub mod run_dir;
pub mod session;
pub mod snapshot;
pub mod train_config;
pub mod tree;

pub use error::LearnError;
pub use session::TrainSession;
