//! `ddt.RewardModel`: a neural baseline's `model.json` (the CartPole MLP, the MNIST and T-REX
//! CNNs) evaluated by ddt-learn's forward passes, the ones `ddt-train eval` runs; and
//! `ddt.load`, which opens any model file the project writes.

use std::path::{Path, PathBuf};

use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use ddt_core::format::InputSpec;
use ddt_learn::config::ModelConfig;
use ddt_learn::pairs::StateRewards;
use ddt_learn::snapshot::{is_model_file, model_path, ModelFile};
use ddt_learn::LearnError;

use crate::json::to_python;
use crate::observations::{check_outputs, parse, InputShape};
use crate::tree::{Mode, PyRewardTree};

/// Batches at least this long release the GIL while they run.
const RELEASE_GIL_ROWS: usize = 8;

/// A neural reward model (`model.json` of a baseline run): `reward(obs)` on the same numpy
/// arrays as [`RewardTree`](ddt.RewardTree) takes. It has one reward per state (no leaves), so
/// `mode="argmax"` is an error.
#[pyclass(frozen, name = "RewardModel", module = "ddt")]
pub struct PyRewardModel {
    file: ModelFile,
    scorer: Box<dyn StateRewards>,
    spec: InputSpec,
    input: InputShape,
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// File errors as `OSError`s, everything else as `ValueError`, with ddt-learn's message.
fn learn_error(e: LearnError) -> PyErr {
    match &e {
        LearnError::Io { source, .. } => crate::os_error(source.kind(), e.to_string()),
        _ => value_error(&e),
    }
}

impl PyRewardModel {
    fn new(file: ModelFile) -> PyResult<Self> {
        let scorer = file.model.scorer().map_err(value_error)?;
        let spec = model_input(&file)?;
        let input = InputShape::of(&spec);
        Ok(Self {
            file,
            scorer,
            spec,
            input,
        })
    }
}

/// The model's input: the `input` its metadata records (`ddt-train train` writes the dataset's
/// feature names there), else generic feature names or a [0, 1] image of the network's shape.
fn model_input(file: &ModelFile) -> PyResult<InputSpec> {
    let config = file.model.config();
    let len = config.input_len().unwrap_or(0);
    if let Some(recorded) = file.metadata.get("input") {
        let spec: InputSpec = serde_json::from_value(recorded.clone()).map_err(|e| {
            value_error(format!(
                "metadata.input: expected an input spec (shared/FORMAT.md), found {e}"
            ))
        })?;
        if spec.len_checked() != Some(len) {
            return Err(value_error(format!(
                "metadata.input: expected an input of {len} values (the network's), found {:?}",
                spec.len_checked()
            )));
        }
        return Ok(spec);
    }
    Ok(match config {
        ModelConfig::Cnn(c) => InputSpec::Image {
            channels: c.channels,
            height: c.height,
            width: c.width,
            value_range: [0.0, 1.0],
            normalization: None,
        },
        _ => InputSpec::Features {
            names: (0..len).map(|j| format!("feature_{j}")).collect(),
            display_ranges: None,
        },
    })
}

#[pymethods]
impl PyRewardModel {
    /// Reads and checks a baseline's model file (`model.json`); bad files raise `ValueError`
    /// naming the file, the field, what was expected and what was found.
    #[staticmethod]
    pub(crate) fn load(path: PathBuf) -> PyResult<Self> {
        Self::new(ModelFile::read(&path).map_err(learn_error)?)
    }

    /// Parses and checks a model file's JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        Self::new(ModelFile::parse(Path::new("<text>"), text.as_bytes()).map_err(value_error)?)
    }

    /// The reward of each state: a float for one state, a float32 array (N,) for a batch.
    /// `mode` is accepted for symmetry with trees; only "soft" exists for a network.
    #[pyo3(signature = (obs, mode = "soft"))]
    fn reward<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        mode: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        if Mode::parse(mode)? == Mode::Argmax {
            return Err(value_error(format!(
                "mode: expected 'soft' for a {} model (the argmax reward is a tree's), found \
                 'argmax'",
                self.kind()
            )));
        }
        let obs = parse(obs, &self.input)?;
        let view = obs.view()?;
        let run = || self.scorer.rewards(view);
        let (soft, _) = if obs.rows >= RELEASE_GIL_ROWS {
            py.detach(run)
        } else {
            run()
        }
        .map_err(value_error)?;
        check_outputs(&soft, &obs)?;
        if obs.single {
            return Ok(soft[0].into_pyobject(py)?.into_any());
        }
        Ok(soft.into_pyarray(py).into_any())
    }

    /// "mlp" or "cnn".
    #[getter]
    fn kind(&self) -> &'static str {
        match self.file.model.config() {
            ModelConfig::Cnn(_) => "cnn",
            ModelConfig::Mlp(_) => "mlp",
            ModelConfig::Ddt(_) => "ddt",
        }
    }

    /// The model file's metadata (environment, metrics, ...), a dict.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.file.metadata)
    }

    /// What one observation is, in the tree format's terms (see `RewardTree.input_spec`).
    #[getter]
    fn input_spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.spec)
    }

    /// The shape of one observation: (F,) or (C, H, W).
    #[getter]
    fn input_shape(&self) -> Vec<usize> {
        self.input.shape.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "RewardModel(kind={}, input={})",
            self.kind(),
            self.input.describe
        )
    }
}

/// Opens any reward model the project writes: a tree file, a baseline's `model.json`, or a
/// run directory holding either (its `tree.json`, else its `model.json`). Returns a
/// `RewardTree` or a `RewardModel`.
#[pyfunction]
pub fn load(py: Python<'_>, path: PathBuf) -> PyResult<Py<PyAny>> {
    let path = model_path(&path);
    if is_model_file(&path).map_err(learn_error)? {
        return Ok(Py::new(py, PyRewardModel::load(path)?)?.into_any());
    }
    Ok(Py::new(py, PyRewardTree::load(path)?)?.into_any())
}
