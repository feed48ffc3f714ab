//! # ddt-core: reward decision trees, one definition for the trainer, the CLI and the browser
//!
//! A reward DDT maps an observation to a reward through a complete binary tree of soft
//! decisions. Internal node i routes an observation left with probability
//! p_i(x) = sigmoid(beta * (w_i . h_i(x) + b_i)); a leaf's path probability is the product of
//! the turns along its path; each leaf holds a distribution Q_l over reward values. The **soft
//! reward** is the path-weighted mean of leaf rewards; the **argmax reward** is the reward of the
//! single most likely leaf, traceable to a handful of binary decisions.
//!
//! This crate is the only definition of a trained tree. It holds:
//! - [`format`]: the versioned JSON file (documented in `shared/FORMAT.md`) and
//!   [`RewardTree`], the validated tree ([`RewardTree::from_json`] checks every rule and never
//!   panics on bad input);
//! - [`inference`]: batched and single-state (allocation-free) forward passes;
//! - [`explain`]: pixel heatmaps, 2-D routing maps, synthetic traces, leaf usage, text.
//!
//! It depends on ndarray and serde only, and compiles to `wasm32-unknown-unknown`: the browser
//! explorer runs this very code, so its numbers are the command line's numbers.
//!
//! ```
//! use ddt_core::RewardTree;
//! // A depth-1 tree over one feature: p(left) = sigmoid(2x), leaves worth 0 (left) and 1.
//! let tree = RewardTree::from_json(r#"{
//!   "format": "ddt-reward-tree", "version": 1,
//!   "input": {"kind": "features", "names": ["x"]},
//!   "depth": 1, "beta": 1.0,
//!   "nodes": [{"kind": "simple", "weights": [2.0], "bias": 0.0}],
//!   "leaves": {"kind": "interpolation", "r_min": 0.0, "r_max": 1.0,
//!              "logits": [[30.0, 0.0], [0.0, 30.0]]}
//! }"#).unwrap();
//! let mut buffers = tree.buffers();
//! let out = tree.forward_state(&[0.0], &mut buffers).unwrap();
//! assert!((out.soft_reward - 0.5).abs() < 1e-6); // halfway at the decision boundary
//! ```

pub mod codec;
mod direct_conv;
pub mod error;
pub mod explain;
pub mod format;
pub mod inference;
#[cfg(not(target_arch = "wasm32"))]
pub mod io;
mod lane_routing;
pub mod math;
mod node_reader;
pub mod samples;
pub mod stream_reader;
pub mod tree;

pub use error::{FormatError, InputError};
pub use inference::{BatchOutput, InferenceBuffers, StateOutput};
pub use stream_reader::TreeStreamReader;
pub use tree::{ConvGeometry, LeafKind, RewardTree};
