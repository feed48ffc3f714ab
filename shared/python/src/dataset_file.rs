//! `ddt.read_dataset` / `ddt.write_dataset` (their native half): preference dataset files
//! (`trainer/DATASETS.md`) through ddt-learn's reader and writer, so a file Python writes is
//! checked as `ddt-train`, the browser and the label tab check it, and written as they write it.
//!
//! Tensors cross the boundary as (name, dtype, shape, little-endian bytes); `python/ddt/dataset.py`
//! turns them into numpy arrays and back.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use ddt_learn::dataset::file::{dataset_bytes, parse_dataset, read_dataset};
use ddt_learn::LearnError;

/// One tensor: its name, safetensors dtype (`F32`, `U8`, `I64`, ...), shape and bytes.
type RawTensor = (String, String, Vec<usize>, Vec<u8>);

/// File errors as `OSError`s, everything else as `ValueError`, with ddt-learn's message.
fn learn_error(e: LearnError) -> PyErr {
    match &e {
        LearnError::Io { source, .. } => crate::os_error(source.kind(), e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn dtype(path: &std::path::Path, name: &str, dtype: &str) -> PyResult<Dtype> {
    Ok(match dtype {
        "F32" => Dtype::F32,
        "F64" => Dtype::F64,
        "U8" => Dtype::U8,
        "U16" => Dtype::U16,
        "I32" => Dtype::I32,
        "I64" => Dtype::I64,
        other => {
            return Err(PyValueError::new_err(format!(
                "{}: {name}: expected a dtype of F32, F64, U8, U16, I32 or I64, found {other}",
                path.display()
            )))
        }
    })
}

/// Checks `tensors` and `meta_json` (the `ddt` metadata) with ddt-learn's reader, then writes
/// them with its writer to `path` (atomically: a temporary file, then rename).
#[pyfunction]
pub fn write_dataset_tensors(
    py: Python<'_>,
    path: PathBuf,
    tensors: Vec<RawTensor>,
    meta_json: String,
) -> PyResult<()> {
    let mut views = Vec::with_capacity(tensors.len());
    for (name, dt, shape, bytes) in &tensors {
        let view = TensorView::new(dtype(&path, name, dt)?, shape.clone(), bytes)
            .map_err(|e| PyValueError::new_err(format!("{}: {name}: {e}", path.display())))?;
        views.push((name.clone(), view));
    }
    // The map type is safetensors' own (hashbrown's without std), so it is collected into.
    let metadata = [("ddt".to_string(), meta_json)].into_iter().collect();
    let bytes = safetensors::tensor::serialize(views, Some(metadata))
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
    let names: Vec<String> = tensors.iter().map(|t| t.0.clone()).collect();
    py.detach(|| {
        let dataset = parse_dataset(&path, &bytes)?;
        let written = dataset_bytes(&path, &dataset)?;
        // A tensor the format does not know would be dropped by the writer: refuse it instead.
        if let Ok(file) = SafeTensors::deserialize(&written) {
            let kept = file.names();
            if let Some(lost) = names.iter().find(|n| !kept.contains(&n.as_str())) {
                return Err(LearnError::invalid(
                    &path,
                    lost.as_str(),
                    "a tensor of the dataset format (trainer/DATASETS.md lists them)",
                    "a tensor it does not define",
                ));
            }
        }
        ddt_core::io::write_atomic(&path, &written).map_err(LearnError::io(&path))
    })
    .map_err(learn_error)
}

/// The tensors and the `ddt` metadata (JSON) of the dataset at `path`, read, bounded and checked
/// by ddt-learn.
#[pyfunction]
pub fn read_dataset_tensors(py: Python<'_>, path: PathBuf) -> PyResult<(Vec<RawTensor>, String)> {
    let (bytes, meta) = py
        .detach(|| {
            let dataset = read_dataset(&path)?;
            let meta = serde_json::to_string(&dataset.meta)
                .map_err(|e| LearnError::invalid(&path, "metadata", "serialisable metadata", e))?;
            Ok((dataset_bytes(&path, &dataset)?, meta))
        })
        .map_err(learn_error)?;
    let file = SafeTensors::deserialize(&bytes)
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
    let mut tensors: Vec<RawTensor> = file
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            (
                name,
                format!("{:?}", view.dtype()),
                view.shape().to_vec(),
                view.data().to_vec(),
            )
        })
        .collect();
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    Ok((tensors, meta))
}
