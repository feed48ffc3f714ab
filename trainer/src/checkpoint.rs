//! What a run saves: a model's parameters ([`Snapshot`]), the checkpoint written atomically after
//! every epoch (model, Adam state, history, best model so far), and the model file of a neural
//! baseline (trees are exported in ddt-core's format instead).
//!
//! Everything is JSON with f32 values written in their shortest round-trip form, so a resumed
//! run continues from bit-identical parameters.

use std::path::Path;

use burn::tensor::Device;
use ddt_core::RewardTree;
use ndarray::ArrayView2;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::error::DataError;
use crate::evaluate::StateRewards;
use crate::model::{params, ConvTree, ModelConfig, NativeCnn, RewardModel, SimpleTree};
use crate::optim::Adam;
use crate::prefs::dataset::{PreferenceDataset, Split};
use crate::rng::Rng;
use crate::train::{EpochMetrics, TrainConfig};

/// Checkpoint and model files are bounded before they are read.
pub const MAX_CHECKPOINT_BYTES: u64 = 512 << 20;

/// A model's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Snapshot {
    /// A simple-node tree trained on the hand-derived gradient path.
    SimpleTree(SimpleTree),
    /// A sophisticated-node tree trained on the hand-derived gradient path.
    ConvTree(ConvTree),
    /// A burn module: its config and its float parameters in visiting order.
    Burn {
        /// The model.
        config: ModelConfig,
        /// Parameter values, one vector per tensor.
        params: Vec<Vec<f32>>,
    },
}

impl Snapshot {
    /// The model's configuration.
    pub fn config(&self) -> ModelConfig {
        match self {
            Self::SimpleTree(t) => ModelConfig::Ddt(t.config.clone()),
            Self::ConvTree(t) => ModelConfig::Ddt(t.config.clone()),
            Self::Burn { config, .. } => config.clone(),
        }
    }

    /// The burn module (on `device`) holding these parameters.
    pub fn module(&self, device: &Device) -> Result<RewardModel, DataError> {
        let (config, values) = match self {
            Self::SimpleTree(t) => {
                let tree = t
                    .export(Default::default())
                    .map_err(|e| DataError::parameter("snapshot", "a valid tree", e))?;
                let m = crate::model::RewardDdt::from_tree(&tree, t.config.train_beta, device)?;
                return Ok(RewardModel::Ddt(m));
            }
            Self::ConvTree(t) => {
                let tree = t
                    .export(Default::default())
                    .map_err(|e| DataError::parameter("snapshot", "a valid tree", e))?;
                let m = crate::model::RewardDdt::from_tree(&tree, t.config.train_beta, device)?;
                return Ok(RewardModel::Ddt(m));
            }
            Self::Burn { config, params } => (config, params),
        };
        // Lengths first: a file's config must not make init allocate more than the file holds.
        match config {
            ModelConfig::Cnn(c) => NativeCnn::check_params(c, values)?,
            ModelConfig::Mlp(c) => params::check_lengths("MLP", &c.parameter_lengths()?, values)?,
            ModelConfig::Ddt(_) => {}
        }
        let module = config.init(device, &mut Rng::new(0))?;
        params::load(module, values)
            .map_err(|e| DataError::parameter("model parameters", "the model's shapes", e))
    }

    /// The exported tree, for tree models (`None` for neural baselines).
    pub fn tree(
        &self,
        metadata: serde_json::Map<String, serde_json::Value>,
    ) -> Result<Option<RewardTree>, DataError> {
        let export = |r: Result<RewardTree, ddt_core::FormatError>| {
            r.map_err(|e| DataError::parameter("exported tree", "a valid tree", e))
        };
        match self {
            Self::SimpleTree(t) => Ok(Some(export(t.export(metadata))?)),
            Self::ConvTree(t) => Ok(Some(export(t.export(metadata))?)),
            Self::Burn {
                config: ModelConfig::Ddt(_),
                ..
            } => match self.module(&crate::train::cpu_device())? {
                RewardModel::Ddt(m) => Ok(Some(export(m.export(metadata))?)),
                _ => Ok(None),
            },
            Self::Burn { .. } => Ok(None),
        }
    }

    /// Something that scores states: the exported tree (ddt-core) or the network (burn, CPU).
    pub fn scorer(&self) -> Result<Box<dyn StateRewards>, DataError> {
        if let Some(tree) = self.tree(Default::default())? {
            return Ok(Box::new(tree));
        }
        // CNNs on the hand-written forward (an order of magnitude faster than burn's here).
        if let Self::Burn {
            config: ModelConfig::Cnn(c),
            params,
        } = self
        {
            return Ok(Box::new(NativeCnn::new(c, params.clone())?));
        }
        Ok(Box::new(NetworkScorer {
            model: self.module(&crate::train::cpu_device())?,
            input_len: self.config().input_len(),
        }))
    }
}

struct NetworkScorer {
    model: RewardModel,
    /// Values per state the network reads (burn would panic on another width).
    input_len: Option<usize>,
}

impl StateRewards for NetworkScorer {
    fn rewards(
        &self,
        states: ArrayView2<'_, f32>,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), DataError> {
        let (m, f) = states.dim();
        if let Some(n) = self.input_len {
            if n != f {
                return Err(DataError::parameter(
                    "states",
                    format!("{n} values per state (the network's input)"),
                    format!("{f}"),
                ));
            }
        }
        let x = burn::tensor::Tensor::from_data(
            burn::tensor::TensorData::new(states.iter().copied().collect::<Vec<f32>>(), [m, f]),
            &crate::train::cpu_device(),
        );
        let (r, _) = self.model.forward(x);
        Ok((crate::model::ddt::values(r), None))
    }
}

/// Identifies the dataset a checkpoint was trained on, so `--resume` refuses another one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetFingerprint {
    /// `meta.environment`.
    pub environment: String,
    /// `meta.seed`.
    pub seed: Option<u64>,
    /// Training pairs.
    pub train_pairs: usize,
    /// Validation pairs.
    pub validation_pairs: usize,
    /// Stored observations.
    pub observations: usize,
}

impl DatasetFingerprint {
    /// The fingerprint of `dataset`.
    pub fn of(dataset: &PreferenceDataset) -> Self {
        Self {
            environment: dataset.meta.environment.clone(),
            seed: dataset.meta.seed,
            train_pairs: dataset.pair_indices(Split::Train).len(),
            validation_pairs: dataset.pair_indices(Split::Validation).len(),
            observations: dataset.observations.len(),
        }
    }
}

/// The best model so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestModel {
    /// Its epoch.
    pub epoch: usize,
    /// Its validation loss.
    pub validation_loss: f64,
    /// Its parameters.
    pub model: Snapshot,
}

/// Everything needed to continue a run exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// "ddt-train-checkpoint".
    pub format: String,
    /// 1.
    pub version: u32,
    /// The run's optimisation settings.
    pub train: TrainConfig,
    /// The dataset it trains on.
    pub dataset: DatasetFingerprint,
    /// Epochs finished.
    pub epochs_done: usize,
    /// The model after the last finished epoch.
    pub model: Snapshot,
    /// Adam's state after it.
    pub adam: Adam,
    /// Every finished epoch's metrics.
    pub history: Vec<EpochMetrics>,
    /// The best model by validation loss.
    pub best: Option<BestModel>,
    /// Early stopping ended the run.
    pub stopped: bool,
}

/// Checkpoint format name.
pub const CHECKPOINT_FORMAT: &str = "ddt-train-checkpoint";

/// Model file format name (neural baselines).
pub const MODEL_FORMAT: &str = "ddt-train-model";

/// A trained neural baseline, as `ddt-train train` writes it (`model.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelFile {
    /// "ddt-train-model".
    pub format: String,
    /// 1.
    pub version: u32,
    /// The parameters.
    pub model: Snapshot,
    /// Free-form provenance.
    #[serde(default)]
    pub metadata: serde_json::Map<String, serde_json::Value>,
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), DataError> {
    let text = serde_json::to_vec(value)
        .map_err(|e| DataError::parameter(path.display().to_string(), "serialisable", e))?;
    ddt_core::io::write_atomic(path, &text).map_err(DataError::io(path))
}

fn read_json<T: DeserializeOwned>(path: &Path, format: &str) -> Result<T, DataError> {
    let len = std::fs::metadata(path).map_err(DataError::io(path))?.len();
    if len > MAX_CHECKPOINT_BYTES {
        return Err(DataError::invalid(
            path,
            "size",
            format!("a {format} file of at most {MAX_CHECKPOINT_BYTES} bytes"),
            format!("{len} bytes"),
        ));
    }
    let text = std::fs::read(path).map_err(DataError::io(path))?;
    let value: serde_json::Value = serde_json::from_slice(&text)
        .map_err(|e| DataError::invalid(path, "JSON", format!("{format} JSON"), e))?;
    let found = value
        .get("format")
        .and_then(|f| f.as_str())
        .unwrap_or("none");
    if found != format {
        return Err(DataError::invalid(path, "format", format, found));
    }
    let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
    if version != 1 {
        return Err(DataError::invalid(path, "version", "1", version));
    }
    serde_path_to_error::deserialize(value).map_err(|e| {
        DataError::invalid(
            path,
            e.path().to_string(),
            format!("a valid {format}"),
            e.inner(),
        )
    })
}

impl Checkpoint {
    /// Writes atomically (temp file, then rename): a crash leaves the previous checkpoint.
    pub fn write(&self, path: &Path) -> Result<(), DataError> {
        write_json(path, self)
    }

    /// Reads and checks a checkpoint.
    pub fn read(path: &Path) -> Result<Self, DataError> {
        read_json(path, CHECKPOINT_FORMAT)
    }
}

impl ModelFile {
    /// Writes atomically.
    pub fn write(&self, path: &Path) -> Result<(), DataError> {
        write_json(path, self)
    }

    /// Reads and checks a model file.
    pub fn read(path: &Path) -> Result<Self, DataError> {
        let file: Self = read_json(path, MODEL_FORMAT)?;
        // Shapes are checked by building the module.
        file.model
            .module(&crate::train::cpu_device())
            .map_err(|e| DataError::invalid(path, "model", "parameters matching the model", e))?;
        Ok(file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{CnnRewardConfig, MlpRewardConfig};

    fn model_file(dir: &Path, name: &str, model: Snapshot) -> std::path::PathBuf {
        let path = dir.join(name);
        ModelFile {
            format: MODEL_FORMAT.into(),
            version: 1,
            model,
            metadata: Default::default(),
        }
        .write(&path)
        .unwrap();
        path
    }

    /// A model file whose config asks for far more parameters than it holds is refused by its
    /// lengths, before any module is built (a hidden width of 2^40 would otherwise be allocated).
    #[test]
    fn oversized_configs_are_refused_before_allocation() {
        let dir = std::env::temp_dir().join(format!("ddt-model-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut cnn = CnnRewardConfig::mnist();
        cnn.hidden = vec![1 << 40];
        let path = model_file(
            &dir,
            "cnn.json",
            Snapshot::Burn {
                config: ModelConfig::Cnn(cnn),
                params: [245, 5, 125, 1, 10, 10, 10, 1]
                    .iter()
                    .map(|&n| vec![0.0; n])
                    .collect(),
            },
        );
        let e = ModelFile::read(&path).unwrap_err().to_string();
        let expected = (324u64 << 40).to_string();
        assert!(
            e.contains("cnn.json") && e.contains("CNN parameter 4") && e.contains(&expected),
            "{e}"
        );
        let path = model_file(
            &dir,
            "mlp.json",
            Snapshot::Burn {
                config: ModelConfig::Mlp(MlpRewardConfig {
                    input: 2,
                    hidden: vec![usize::MAX / 2, 3],
                }),
                params: vec![vec![0.0; 4]; 6],
            },
        );
        let e = ModelFile::read(&path).unwrap_err().to_string();
        assert!(e.contains("mlp.json") && e.contains("overflow"), "{e}");
        // A well-formed CNN file reads, and scores on the hand-written forward.
        let config = CnnRewardConfig::mnist();
        let module = config
            .init(&crate::train::cpu_device(), &mut Rng::new(1))
            .unwrap();
        let path = model_file(
            &dir,
            "ok.json",
            Snapshot::Burn {
                config: ModelConfig::Cnn(config),
                params: params::flatten(&module),
            },
        );
        let file = ModelFile::read(&path).unwrap();
        let states = ndarray::Array2::from_elem((3, 784), 0.5f32);
        let (r, argmax) = file.model.scorer().unwrap().rewards(states.view()).unwrap();
        assert_eq!((r.len(), argmax), (3, None));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
