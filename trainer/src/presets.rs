//! Hyperparameter presets, default models and training settings: ddt-learn's, the one
//! definition the explorer's label mode uses too.

pub use ddt_learn::presets::*;
