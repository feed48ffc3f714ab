//! `ddt.RewardLoop`: ddt-learn's RLHF round logic (`ddt_learn::rlhf`) for an agent that lives in
//! Python (Stable-Baselines3 in `ddt.rlhf`): the same clips, candidates, query rules, teachers,
//! growing dataset and warm-started retraining as `ddt-train loop cartpole`.

use std::path::{Path, PathBuf};

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};

use ddt_core::format::InputSpec;
use ddt_learn::config::{ModelConfig, NodeConfig, RewardDdtConfig};
use ddt_learn::dataset::file::{dataset_bytes, fingerprint, read_dataset};
use ddt_learn::dataset::DatasetMeta;
use ddt_learn::presets::{default_train, preset_values, ModelKind, Preset};
use ddt_learn::rlhf::clips::Episode;
use ddt_learn::rlhf::labels::empty_like;
use ddt_learn::rlhf::reward_loop::{LoopConfig, LoopState, Proposal, RewardLoop};
use ddt_learn::rlhf::select::QueryRule;
use ddt_learn::rlhf::teacher::{Teacher, TeacherKind};
use ddt_learn::LearnError;

use crate::json::to_python;
use crate::tree::PyRewardTree;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn learn_error(e: LearnError) -> PyErr {
    match &e {
        LearnError::Io { source, .. } => crate::os_error(source.kind(), e.to_string()),
        _ => value_error(e),
    }
}

fn query_rule(name: &str) -> PyResult<QueryRule> {
    match name {
        "random" => Ok(QueryRule::Random),
        "uncertain" => Ok(QueryRule::Uncertain),
        "disagreement" => Ok(QueryRule::Disagreement),
        other => Err(value_error(format!(
            "query: expected 'random', 'uncertain' or 'disagreement', found {other:?}"
        ))),
    }
}

fn teacher_kind(name: &str) -> PyResult<TeacherKind> {
    TeacherKind::ALL
        .into_iter()
        .find(|k| k.name() == name)
        .ok_or_else(|| value_error(format!("teacher: expected one of oracle, stochastic, mistake, myopic, skip, equal, found {name:?}")))
}

/// What `save` writes beside the labels: the loop's state and the pool it started from.
#[derive(Serialize, Deserialize)]
struct SavedLoop {
    format: String,
    version: u32,
    state: LoopState,
    pool: Option<PathBuf>,
    feature_names: Vec<String>,
    environment: String,
}

const SAVED_FORMAT: &str = "ddt-python-loop";

/// The RLHF loop's rounds for an agent outside Rust: `propose` cuts the agent's episodes into
/// clips and chooses the queries, `simulate` answers them with one of B-Pref's teachers (or a
/// person answers the pool `write_queries` wrote), `add` appends the answers, `retrain` trains
/// the tree from its previous weights, `tree` is the reward the agent goes on with.
#[pyclass(name = "RewardLoop", module = "ddt")]
pub struct PyRewardLoop {
    inner: RewardLoop,
    proposal: Option<Proposal>,
    pool_path: Option<PathBuf>,
    feature_names: Vec<String>,
    environment: String,
}

/// A tree over `names` at `environment`'s preset (the generic one for an unknown name).
fn tree_model(
    environment: &str,
    names: &[String],
) -> (ModelConfig, ddt_learn::train_config::TrainConfig) {
    let p = preset_values(environment, Preset::Paper, ModelKind::Ddt);
    let model = ModelConfig::Ddt(RewardDdtConfig {
        input: InputSpec::Features {
            names: names.to_vec(),
            display_ranges: None,
        },
        depth: p.depth,
        beta: 1.0,
        train_beta: false,
        node: NodeConfig::Simple,
        leaves: p.leaves.clone(),
    });
    (model, default_train(&p))
}

/// The pool at `path` (its observations must be the features), or an empty one.
fn pool_of(
    path: Option<&Path>,
    environment: &str,
    names: &[String],
) -> PyResult<ddt_learn::dataset::PreferenceDataset> {
    match path {
        Some(p) => {
            let d = read_dataset(p).map_err(learn_error)?;
            let features = ddt_learn::train_config::model_features(&d);
            if features.len() != names.len() || d.observations.row_len() != names.len() {
                return Err(value_error(format!(
                    "{}: expected observations of the {} features {names:?} (the loop's), found {} values of which the model reads {}",
                    p.display(), names.len(), d.observations.row_len(), features.len()
                )));
            }
            Ok(d)
        }
        None => {
            let mut meta = DatasetMeta::new(
                environment,
                "RLHF loop (Python), no initial pool",
                None,
                "none",
            );
            meta.feature_names = names.to_vec();
            Ok(empty_like(meta, names.len()))
        }
    }
}

#[pymethods]
impl PyRewardLoop {
    /// A loop over feature vectors named `feature_names`; `environment` picks the training
    /// preset (`"cartpole"`, else the generic one) and names the datasets; `pool` an initial
    /// dataset file of the same features.
    #[new]
    #[pyo3(signature = (feature_names, *, environment = "gym", pool = None, clip_len = 50, per_round = 10, candidates_per_query = 10, query = "disagreement", ensemble = 3, warm_start = true, retrain_pairs = Some(5000), seed = 0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        feature_names: Vec<String>,
        environment: &str,
        pool: Option<PathBuf>,
        clip_len: usize,
        per_round: usize,
        candidates_per_query: usize,
        query: &str,
        ensemble: usize,
        warm_start: bool,
        retrain_pairs: Option<usize>,
        seed: u64,
    ) -> PyResult<Self> {
        if feature_names.is_empty() {
            return Err(value_error(
                "feature_names: expected at least one, found none",
            ));
        }
        let config = LoopConfig {
            clip_len,
            per_round,
            candidates_per_query,
            query: query_rule(query)?,
            ensemble,
            warm_start,
            retrain_pairs,
            seed,
        };
        let (model, train) = tree_model(environment, &feature_names);
        let data = pool_of(pool.as_deref(), environment, &feature_names)?;
        let inner = RewardLoop::new(config, model, train, data).map_err(learn_error)?;
        Ok(Self {
            inner,
            proposal: None,
            pool_path: pool,
            feature_names,
            environment: environment.into(),
        })
    }

    /// This round's queries about `episodes` (a list of (features float32 (T, F), true rewards
    /// float32 (T,))), each `episode_len` steps in the environment's terms; `count` queries
    /// (default: `per_round`). Returns how many were chosen.
    #[pyo3(signature = (episodes, episode_len, count = None))]
    fn propose(
        &mut self,
        py: Python<'_>,
        episodes: Vec<(PyReadonlyArray2<'_, f32>, PyReadonlyArray1<'_, f32>)>,
        episode_len: usize,
        count: Option<usize>,
    ) -> PyResult<usize> {
        let f = self.feature_names.len();
        let mut list = Vec::with_capacity(episodes.len());
        for (i, (obs, rewards)) in episodes.iter().enumerate() {
            let (obs, rewards) = (obs.as_array(), rewards.as_array());
            if obs.ncols() != f || obs.nrows() != rewards.len() {
                return Err(value_error(format!("episodes[{i}]: expected (T, {f}) features and (T,) rewards, found {:?} and {:?}", obs.shape(), rewards.shape())));
            }
            if obs.iter().chain(rewards.iter()).any(|v| !v.is_finite()) {
                return Err(value_error(format!(
                    "episodes[{i}]: expected finite numbers, found NaN or infinity"
                )));
            }
            list.push(Episode {
                observations: obs.iter().copied().collect(),
                rewards: rewards.to_vec(),
            });
        }
        let count = count.unwrap_or(self.inner.state().config.per_round);
        let inner = &self.inner;
        let proposal = py
            .detach(|| inner.propose(&list, episode_len, count))
            .map_err(learn_error)?;
        let n = proposal.pool.pairs.len();
        self.proposal = Some(proposal);
        Ok(n)
    }

    /// The current proposal's queries as a label pool file at `path` (the explorer's label tab
    /// opens it); returns its fingerprint, which an answers file names.
    fn write_queries(&self, path: PathBuf) -> PyResult<String> {
        let p = self.current()?;
        let bytes = dataset_bytes(&path, &p.pool).map_err(learn_error)?;
        ddt_core::io::write_atomic(&path, &bytes)
            .map_err(|e| crate::os_error(e.kind(), format!("{}: {e}", path.display())))?;
        Ok(fingerprint(&bytes))
    }

    /// The answers of B-Pref's `teacher` ("oracle", "stochastic", "mistake", "myopic", "skip",
    /// "equal") to the current proposal: a list of (query, P(second clip preferred)), skipped
    /// queries left out.
    fn simulate(&self, teacher: &str) -> PyResult<Vec<(usize, f32)>> {
        let t = Teacher::preset(teacher_kind(teacher)?);
        self.inner
            .simulate(&t, self.current()?)
            .map_err(learn_error)
    }

    /// Appends `answers` ((query, label in [0, 1])) about the current proposal; refused as a
    /// whole (nothing added) if one is bad.
    fn add(&mut self, answers: Vec<(usize, f32)>, source: &str) -> PyResult<()> {
        let p = self
            .proposal
            .take()
            .ok_or_else(|| value_error("add: no proposal (call propose first)"))?;
        let result = self.inner.add(&p, &answers, source).map_err(learn_error);
        if result.is_err() {
            self.proposal = Some(p);
        }
        result
    }

    /// Retrains the tree (and the ensemble) from their previous weights; returns
    /// {"epochs", "best_epoch", "validation_accuracy"}.
    fn retrain<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let inner = &mut self.inner;
        let done = py.detach(|| inner.retrain()).map_err(learn_error)?;
        to_python(py, &done)
    }

    /// The current reward tree.
    fn tree(&self) -> PyResult<PyRewardTree> {
        let tree = self
            .inner
            .tree(Default::default())
            .map_err(learn_error)?
            .ok_or_else(|| value_error("the loop's model is not a tree"))?;
        Ok(PyRewardTree::new(tree))
    }

    /// Answers the loop holds (the pool's not counted).
    #[getter]
    fn answered(&self) -> usize {
        self.inner.state().answered
    }

    /// The current proposal's return scale, clips and candidates.
    #[getter]
    fn proposal_info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let p = self.current()?;
        to_python(
            py,
            &serde_json::json!({ "margin": p.margin, "clips": p.clips, "candidates": p.candidates, "queries": p.pool.pairs.len() }),
        )
    }

    /// Writes the loop (state and labels) into directory `dir`, each file atomically.
    fn save(&self, dir: PathBuf) -> PyResult<()> {
        let io = |e: std::io::Error, p: &Path| {
            crate::os_error(e.kind(), format!("{}: {e}", p.display()))
        };
        std::fs::create_dir_all(&dir).map_err(|e| io(e, &dir))?;
        let labels = dir.join("labels.safetensors");
        if !self.inner.labels().pairs.is_empty() {
            let bytes = dataset_bytes(&labels, self.inner.labels()).map_err(learn_error)?;
            ddt_core::io::write_atomic(&labels, &bytes).map_err(|e| io(e, &labels))?;
        }
        let saved = SavedLoop {
            format: SAVED_FORMAT.into(),
            version: 1,
            state: self.inner.state().clone(),
            pool: self.pool_path.clone(),
            feature_names: self.feature_names.clone(),
            environment: self.environment.clone(),
        };
        let path = dir.join("loop.json");
        let text = serde_json::to_string(&saved).map_err(value_error)?;
        ddt_core::io::write_atomic(&path, text.as_bytes()).map_err(|e| io(e, &path))
    }

    /// The loop `save` wrote into `dir`.
    #[staticmethod]
    fn restore(dir: PathBuf) -> PyResult<Self> {
        let path = dir.join("loop.json");
        let bytes = ddt_learn::snapshot::read_bounded(&path, SAVED_FORMAT).map_err(learn_error)?;
        let saved: SavedLoop =
            ddt_learn::snapshot::parse_json(&path, &bytes, SAVED_FORMAT).map_err(learn_error)?;
        let pool = pool_of(
            saved.pool.as_deref(),
            &saved.environment,
            &saved.feature_names,
        )?;
        let labels_path = dir.join("labels.safetensors");
        let labels = if saved.state.answered > 0 {
            read_dataset(&labels_path).map_err(learn_error)?
        } else {
            empty_like(pool.meta.clone(), saved.feature_names.len())
        };
        let config = saved.state.config.clone();
        let inner = RewardLoop::restore(saved.state, pool, labels, &config).map_err(learn_error)?;
        Ok(Self {
            inner,
            proposal: None,
            pool_path: saved.pool,
            feature_names: saved.feature_names,
            environment: saved.environment,
        })
    }
}

impl PyRewardLoop {
    fn current(&self) -> PyResult<&Proposal> {
        self.proposal
            .as_ref()
            .ok_or_else(|| value_error("no proposal (call propose first)"))
    }
}
