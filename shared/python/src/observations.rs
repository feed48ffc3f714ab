//! Observations from Python: numpy arrays checked against what a model reads, borrowed without
//! a copy when they are C-contiguous float32, converted otherwise.

use ndarray::ArrayView2;
use numpy::{
    PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use ddt_core::format::InputSpec;

/// What one state of a model is: its shape, and for images the `[black, white]` range that
/// uint8 levels 0..255 are mapped onto.
#[derive(Debug, Clone)]
pub struct InputShape {
    /// [features] or [C, H, W].
    pub shape: Vec<usize>,
    /// Some for image inputs.
    pub u8_range: Option<[f32; 2]>,
    /// For messages: "features (cart_position, pole_angle)" or "images 1x28x28".
    pub describe: String,
}

impl InputShape {
    /// The shape an input spec declares.
    pub fn of(spec: &InputSpec) -> Self {
        match spec {
            InputSpec::Features { names, .. } => Self {
                shape: vec![names.len()],
                u8_range: None,
                describe: format!("features ({})", names.join(", ")),
            },
            InputSpec::Image {
                channels,
                height,
                width,
                value_range,
                ..
            } => Self {
                shape: vec![*channels, *height, *width],
                u8_range: Some(*value_range),
                describe: format!("images {channels}x{height}x{width}"),
            },
        }
    }

    /// Values per state.
    pub fn row_len(&self) -> usize {
        self.shape.iter().product()
    }
}

/// The values of a batch: the caller's array itself, or a converted copy.
enum Values<'py> {
    Borrowed(PyReadonlyArrayDyn<'py, f32>),
    Owned(Vec<f32>),
}

/// A checked batch of states, flattened to rows.
pub struct Observations<'py> {
    values: Values<'py>,
    /// States in the batch (1 for a single state).
    pub rows: usize,
    /// True when the caller passed one state without the batch axis.
    pub single: bool,
    row_len: usize,
}

impl Observations<'_> {
    /// The states, one per row.
    ///
    /// # Shapes
    /// - returns [rows, row_len]
    pub fn view(&self) -> PyResult<ArrayView2<'_, f32>> {
        let flat: &[f32] = match &self.values {
            // Borrowed only when C-contiguous (checked in `convert`).
            Values::Borrowed(a) => a
                .as_slice()
                .map_err(|e| PyValueError::new_err(e.to_string()))?,
            Values::Owned(v) => v,
        };
        ArrayView2::from_shape((self.rows, self.row_len), flat).map_err(|e| {
            PyValueError::new_err(format!(
                "observations: expected {} values per state, found {e}",
                self.row_len
            ))
        })
    }
}

fn shape_text(shape: &[usize]) -> String {
    let parts: Vec<String> = shape.iter().map(usize::to_string).collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

/// Checks `obs` against `input` and returns its rows; errors are `ValueError`s naming the
/// expected and the found shape or dtype. Anything that is not a numpy array goes through
/// `numpy.asarray` first.
pub fn parse<'py>(obs: &Bound<'py, PyAny>, input: &InputShape) -> PyResult<Observations<'py>> {
    let py = obs.py();
    let array: Bound<'py, PyUntypedArray> = match obs.cast::<PyUntypedArray>() {
        Ok(a) => a.clone(),
        Err(_) => {
            let converted = py.import("numpy")?.call_method1("asarray", (obs,))?;
            converted.cast_into::<PyUntypedArray>().map_err(|e| {
                PyValueError::new_err(format!("observations: expected a numpy array, found {e}"))
            })?
        }
    };
    let found = array.shape().to_vec();
    let want = &input.shape;
    let single = found.len() == want.len();
    let fits = (single && found[..] == want[..])
        || (found.len() == want.len() + 1 && found[1..] == want[..]);
    if !fits {
        let mut batch = vec![0];
        batch.extend(want);
        let batch = shape_text(&batch).replacen('0', "N", 1);
        return Err(PyValueError::new_err(format!(
            "observations: expected shape {batch} or {} for a model over {}, found {}",
            shape_text(want),
            input.describe,
            shape_text(&found)
        )));
    }
    let rows = if single { 1 } else { found[0] };
    let values = convert(&array, input)?;
    Ok(Observations {
        values,
        rows,
        single,
        row_len: input.row_len(),
    })
}

/// The array's values as f32: borrowed if C-contiguous float32, else copied (float64 rounded,
/// uint8 levels mapped linearly onto the image's value range).
fn convert<'py>(array: &Bound<'py, PyUntypedArray>, input: &InputShape) -> PyResult<Values<'py>> {
    let py = array.py();
    let dtype = array.dtype();
    if dtype.is_equiv_to(&numpy::dtype::<f32>(py)) {
        let a = array.cast::<PyArrayDyn<f32>>()?.readonly();
        // Row-major only: a Fortran-ordered array is contiguous too, in the other order.
        if array.is_c_contiguous() && a.as_slice().is_ok() {
            return Ok(Values::Borrowed(a));
        }
        return Ok(Values::Owned(a.as_array().iter().copied().collect()));
    }
    if dtype.is_equiv_to(&numpy::dtype::<f64>(py)) {
        let a = array.cast::<PyArrayDyn<f64>>()?.readonly();
        return Ok(Values::Owned(
            a.as_array().iter().map(|&v| v as f32).collect(),
        ));
    }
    if dtype.is_equiv_to(&numpy::dtype::<u8>(py)) {
        let Some([black, white]) = input.u8_range else {
            return Err(PyValueError::new_err(format!(
                "observations: expected float32 or float64 for a model over {} (uint8 is for \
                 image models), found uint8",
                input.describe
            )));
        };
        let a = array.cast::<PyArrayDyn<u8>>()?.readonly();
        let scale = (white - black) / 255.0;
        return Ok(Values::Owned(
            a.as_array()
                .iter()
                .map(|&l| black + f32::from(l) * scale)
                .collect(),
        ));
    }
    let expected = if input.u8_range.is_some() {
        "float32, float64 or uint8"
    } else {
        "float32 or float64"
    };
    Err(PyValueError::new_err(format!(
        "observations: expected dtype {expected} for a model over {}, found {}",
        input.describe, dtype
    )))
}

/// An error for the first state whose output is NaN, naming the first non-finite value of its
/// observation: NaN anywhere in a state makes every reward of that state NaN, so this is
/// where a NaN input is reported (infinities saturate a node's sigmoid and give a limit,
/// unless they meet a zero weight or each other and make NaN too).
pub fn check_outputs(outputs: &[f32], obs: &Observations<'_>) -> PyResult<()> {
    let Some(state) = outputs.iter().position(|v| v.is_nan()) else {
        return Ok(());
    };
    let view = obs.view()?;
    let row = view.row(state);
    let at = row
        .iter()
        .position(|v| !v.is_finite())
        .map_or("no non-finite input value".to_string(), |j| {
            format!("{} at value {j}", row[j])
        });
    let which = if obs.single {
        "the state".to_string()
    } else {
        format!("state {state}")
    };
    Err(PyValueError::new_err(format!(
        "observations: {which} gives a NaN reward: expected finite values, found {at}"
    )))
}
