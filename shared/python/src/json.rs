//! Rust values as Python objects, through JSON (metadata and input specs are small).

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// `value` as the Python object `json.loads` makes of its JSON.
pub fn to_python<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| PyValueError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}
