//! Native timings for `python -m ddt.bench`: the same inference timed inside Rust, in the same
//! process, so the Python call's overhead is measured against it and not against a guess.

use std::time::Instant;

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::tree::PyRewardTree;

/// Seconds per call of ddt-core's batch inference (`forward_batch`) on `states` (N, input
/// values), the median of `repeats` timed calls, the GIL released.
#[pyfunction]
pub fn native_batch_seconds(
    py: Python<'_>,
    tree: &PyRewardTree,
    states: PyReadonlyArray2<'_, f32>,
    repeats: usize,
) -> PyResult<f64> {
    let view = states.as_array();
    if view.ncols() != tree.tree.input_len() {
        return Err(PyValueError::new_err(format!(
            "states: expected (N, {}), found {:?}",
            tree.tree.input_len(),
            states.shape()
        )));
    }
    py.detach(|| {
        let mut times = Vec::with_capacity(repeats.max(1));
        for _ in 0..repeats.max(1) {
            let t0 = Instant::now();
            let out = tree.tree.forward_batch(view);
            times.push(t0.elapsed().as_secs_f64());
            std::hint::black_box(out).map_err(|e| PyValueError::new_err(e.to_string()))?;
        }
        Ok(median(&mut times))
    })
}

/// Seconds per single-state call of ddt-core's allocation-free `forward_state` on `state`,
/// averaged over `calls` calls.
#[pyfunction]
pub fn native_state_seconds(
    tree: &PyRewardTree,
    state: PyReadonlyArray1<'_, f32>,
    calls: usize,
) -> PyResult<f64> {
    let state = state
        .as_slice()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut buffers = tree.tree.buffers();
    let calls = calls.max(1);
    let t0 = Instant::now();
    for _ in 0..calls {
        let out = tree
            .tree
            .forward_state(std::hint::black_box(state), &mut buffers)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        std::hint::black_box(out);
    }
    Ok(t0.elapsed().as_secs_f64() / calls as f64)
}

fn median(times: &mut [f64]) -> f64 {
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}
