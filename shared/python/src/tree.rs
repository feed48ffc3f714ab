//! `ddt.RewardTree`: ddt-core's reward tree, read and evaluated by ddt-core itself.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use ddt_core::error::TreeFileError;
use ddt_core::{BatchOutput, RewardTree};

use crate::json::to_python;
use crate::observations::{check_outputs, parse, InputShape, Observations};

/// Batches at least this long release the GIL while they run (a single state costs less than
/// the release).
const RELEASE_GIL_ROWS: usize = 32;

/// Which reward a call returns.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The path-weighted mean of leaf rewards.
    Soft,
    /// The most likely leaf's argmax reward.
    Argmax,
}

impl Mode {
    /// "soft" or "argmax"; anything else is a `ValueError`.
    pub fn parse(mode: &str) -> PyResult<Self> {
        match mode {
            "soft" => Ok(Self::Soft),
            "argmax" => Ok(Self::Argmax),
            other => Err(PyValueError::new_err(format!(
                "mode: expected 'soft' or 'argmax', found {other:?}"
            ))),
        }
    }
}

/// A reward decision tree (shared/FORMAT.md), evaluated by the same code as `ddt-train` and the
/// browser explorer.
///
/// Observations are numpy arrays: (N, F) float32 or float64 for a tree over F features,
/// (N, C, H, W) uint8, float32 or float64 for a tree over images (uint8 levels 0..255 map
/// linearly onto the input spec's `value_range`, float values are taken as raw pixels in that
/// range), or one state without the batch axis. C-contiguous float32 input is read without a
/// copy, and the GIL is released during batch inference. A state holding NaN raises
/// `ValueError` naming it; infinities saturate the nodes they reach.
#[pyclass(frozen, name = "RewardTree", module = "ddt")]
pub struct PyRewardTree {
    pub(crate) tree: RewardTree,
    pub(crate) input: InputShape,
}

impl PyRewardTree {
    /// Wraps a validated tree.
    pub fn new(tree: RewardTree) -> Self {
        let input = InputShape::of(tree.input());
        Self { tree, input }
    }

    /// The batch outputs of `obs`, with the GIL released for long batches.
    fn batch(&self, py: Python<'_>, obs: &Observations<'_>) -> PyResult<BatchOutput> {
        let view = obs.view()?;
        let run = || self.tree.forward_batch(view);
        let out = if obs.rows >= RELEASE_GIL_ROWS {
            py.detach(run)
        } else {
            run()
        };
        let out = out.map_err(|e| PyValueError::new_err(e.to_string()))?;
        check_outputs(out.soft_reward.as_slice().unwrap_or(&[]), obs)?;
        Ok(out)
    }

    /// One per-state array of the batch outputs (`pick`), without the batch axis for a single
    /// state.
    ///
    /// # Shapes
    /// - returns [N, K], or [K] for one state
    fn per_state<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        pick: impl FnOnce(BatchOutput) -> ndarray::Array2<f32>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let obs = parse(obs, &self.input)?;
        let values = pick(self.batch(py, &obs)?);
        Ok(if obs.single {
            values.row(0).to_owned().into_pyarray(py).into_any()
        } else {
            values.into_pyarray(py).into_any()
        })
    }
}

#[pymethods]
impl PyRewardTree {
    /// Reads and validates a tree file. Bad files raise `ValueError` with ddt-core's message:
    /// the file, the JSON path, what was expected and what was found.
    #[staticmethod]
    pub(crate) fn load(path: PathBuf) -> PyResult<Self> {
        ddt_core::io::read_tree_file(&path)
            .map(Self::new)
            .map_err(|e| match &e {
                TreeFileError::Io { source, .. } => crate::os_error(source.kind(), e.to_string()),
                TreeFileError::Format { .. } => PyValueError::new_err(e.to_string()),
            })
    }

    /// Parses and validates a tree from its JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        RewardTree::from_json(text)
            .map(Self::new)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The reward of each state: `mode="soft"` (sum over leaves of path probability times leaf
    /// reward) or `mode="argmax"` (the reward of the most likely leaf). A float for one state,
    /// a float32 array (N,) for a batch.
    #[pyo3(signature = (obs, mode = "soft"))]
    fn reward<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        mode: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mode = Mode::parse(mode)?;
        let obs = parse(obs, &self.input)?;
        if obs.single {
            let view = obs.view()?;
            let mut buffers = self.tree.buffers();
            let out = self
                .tree
                .forward_state(view.row(0).as_slice().unwrap_or(&[]), &mut buffers)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            check_outputs(&[out.soft_reward], &obs)?;
            let value = match mode {
                Mode::Soft => out.soft_reward,
                Mode::Argmax => out.argmax_reward,
            };
            return Ok(value.into_pyobject(py)?.into_any());
        }
        let out = self.batch(py, &obs)?;
        let rewards = match mode {
            Mode::Soft => out.soft_reward,
            Mode::Argmax => out.argmax_reward,
        };
        Ok(rewards.into_pyarray(py).into_any())
    }

    /// p(left) at every internal node (heap order): (N, nodes) float32, or (nodes,) for one
    /// state.
    fn routing<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.per_state(py, obs, |out| out.routing)
    }

    /// The path probability of every leaf, left to right: (N, leaves) float32 (rows sum to
    /// 1), or (leaves,) for one state.
    fn path_probabilities<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.per_state(py, obs, |out| out.path)
    }

    /// The most likely leaf of each state (index from the left): int for one state, an int64
    /// array (N,) for a batch.
    fn leaf<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let obs = parse(obs, &self.input)?;
        let out = self.batch(py, &obs)?;
        let leaves: Vec<i64> = out.argmax_leaf.iter().map(|&l| l as i64).collect();
        Ok(if obs.single {
            leaves[0].into_pyobject(py)?.into_any()
        } else {
            PyArray1::from_vec(py, leaves).into_any()
        })
    }

    /// The tree file's free-form metadata (environment, dataset, training, metrics), a dict.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.tree.spec().metadata)
    }

    /// What one observation is, as the file declares it: `{"kind": "features", "names": [...]}`
    /// or `{"kind": "image", "channels": C, "height": H, "width": W, "value_range": [lo, hi]}`.
    #[getter]
    fn input_spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, self.tree.input())
    }

    /// The shape of one observation: (F,) or (C, H, W).
    #[getter]
    fn input_shape(&self) -> Vec<usize> {
        self.input.shape.clone()
    }

    /// Depth D (2^D - 1 internal nodes, 2^D leaves).
    #[getter]
    fn depth(&self) -> usize {
        self.tree.depth()
    }

    /// Internal nodes.
    #[getter]
    fn n_nodes(&self) -> usize {
        self.tree.n_nodes()
    }

    /// Leaves.
    #[getter]
    fn n_leaves(&self) -> usize {
        self.tree.n_leaves()
    }

    /// Each leaf's expected reward, left to right.
    #[getter]
    fn leaf_rewards(&self) -> Vec<f32> {
        self.tree.leaf_rewards().to_vec()
    }

    /// The tree as JSON text (shared/FORMAT.md).
    fn to_json(&self) -> String {
        self.tree.to_json()
    }

    fn __repr__(&self) -> String {
        format!(
            "RewardTree(depth={}, leaves={}, input={})",
            self.tree.depth(),
            self.tree.n_leaves(),
            self.input.describe
        )
    }
}
