//! # ddt (Python): reward trees and the project's reward models on numpy arrays
//!
//! The native half of the `ddt` Python package (`ddt._ddt`): ddt-core's reader and inference
//! for trees, ddt-learn's forward passes for the baselines' `model.json`, so a reward computed
//! in Python is the number `ddt-train` and the browser compute; ddt-learn's dataset reader and
//! writer; ddt-learn's RLHF rounds (`ddt.RewardLoop`). The pure-Python half
//! (`python/ddt/`) adds the gymnasium and Stable-Baselines3 wrappers and the Atari
//! preprocessing.

mod bench;
mod dataset_file;
mod json;
mod model;
mod observations;
mod reward_loop;
mod tree;

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError};
use pyo3::prelude::*;

/// An OS error as Python's matching exception (`FileNotFoundError`, ...), carrying `message`.
pub(crate) fn os_error(kind: std::io::ErrorKind, message: String) -> PyErr {
    match kind {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

/// Reward trees and reward models from ddt, on numpy arrays.
#[pymodule]
mod _ddt {
    #[pymodule_export]
    use super::bench::{native_batch_seconds, native_state_seconds};
    #[pymodule_export]
    use super::dataset_file::{read_dataset_tensors, write_dataset_tensors};
    #[pymodule_export]
    use super::model::{load, PyRewardModel};
    #[pymodule_export]
    use super::reward_loop::PyRewardLoop;
    #[pymodule_export]
    use super::tree::PyRewardTree;
}
