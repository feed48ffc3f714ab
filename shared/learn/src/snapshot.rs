//! A model's parameters as a run saves them ([`Snapshot`]), and the model file of a neural
//! baseline ([`ModelFile`], `model.json`; trees are exported in ddt-core's format instead).
//!
//! Everything is JSON with f32 values written in their shortest round-trip form, so a resumed
//! run continues from bit-identical parameters. Files are bounded before they are read, and a
//! file's configuration is checked against the lengths it holds before anything is built.

use std::path::Path;

use ddt_core::RewardTree;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::baselines::{NativeCnn, NativeMlp};
use crate::config::{check_lengths, check_slot_lengths, ModelConfig, NodeConfig, RewardDdtConfig};
use crate::error::LearnError;
use crate::pairs::StateRewards;
use crate::tree::{SimpleTree, SophisticatedTree};

/// Checkpoint and model files are bounded before they are read.
pub const MAX_MODEL_FILE_BYTES: u64 = 512 << 20;

/// Model file format name (neural baselines).
pub const MODEL_FORMAT: &str = "ddt-train-model";

/// A model's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Snapshot {
    /// A simple-node tree trained on the hand-derived gradient.
    SimpleTree(SimpleTree),
    /// A sophisticated-node tree trained on the hand-derived gradient (stored as `conv_tree`,
    /// its name in files written before the rename).
    #[serde(rename = "conv_tree")]
    SophisticatedTree(SophisticatedTree),
    /// Any model as a list of float tensors in burn's visiting order (the baselines, and trees
    /// trained with `--gradient autodiff`): its config and the values.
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
            Self::SophisticatedTree(t) => ModelConfig::Ddt(t.config.clone()),
            Self::Burn { config, .. } => config.clone(),
        }
    }

    /// Checks the parameters against the configuration (lengths only; nothing is built).
    pub fn check(&self) -> Result<(), LearnError> {
        match self {
            Self::Burn {
                config: ModelConfig::Cnn(c),
                params,
            } => NativeCnn::check_params(c, params),
            Self::Burn {
                config: ModelConfig::Mlp(c),
                params,
            } => check_lengths("MLP", &c.parameter_lengths()?, params),
            Self::Burn {
                config: ModelConfig::Ddt(c),
                params,
            } => check_lengths("tree", &tree_lengths(c)?, params),
            // A checkpoint's trees are checked too: their vectors are read as [input, nodes]
            // matrices and must have the config's lengths.
            Self::SimpleTree(t) => {
                check_slot_lengths("tree", &tree_slot_lengths(&t.config)?, &t.slot_lengths())
            }
            Self::SophisticatedTree(t) => {
                check_slot_lengths("tree", &tree_slot_lengths(&t.config)?, &t.slot_lengths())
            }
        }
    }

    /// The exported tree, for tree models (`None` for neural baselines).
    pub fn tree(
        &self,
        metadata: serde_json::Map<String, serde_json::Value>,
    ) -> Result<Option<RewardTree>, LearnError> {
        let exported = match self {
            Self::SimpleTree(t) => t.export(metadata),
            Self::SophisticatedTree(t) => t.export(metadata),
            Self::Burn {
                config: ModelConfig::Ddt(c),
                params,
            } => match tree_from_visit_order(c, params)? {
                Self::SimpleTree(t) => t.export(metadata),
                Self::SophisticatedTree(t) => t.export(metadata),
                Self::Burn { .. } => unreachable!("a tree from its parameters"),
            },
            Self::Burn { .. } => return Ok(None),
        };
        exported
            .map(Some)
            .map_err(|e| LearnError::input("exported tree", "a valid tree", e))
    }

    /// Something that scores states: the exported tree (ddt-core) or the network's forward.
    pub fn scorer(&self) -> Result<Box<dyn StateRewards>, LearnError> {
        if let Some(tree) = self.tree(Default::default())? {
            return Ok(Box::new(tree));
        }
        match self {
            Self::Burn {
                config: ModelConfig::Cnn(c),
                params,
            } => Ok(Box::new(NativeCnn::new(c, params.clone())?)),
            Self::Burn {
                config: ModelConfig::Mlp(c),
                params,
            } => Ok(Box::new(NativeMlp::new(c, params.clone())?)),
            _ => unreachable!("trees returned above"),
        }
    }
}

/// The parameter lengths of a tree in burn's visiting order: simple nodes' weights
/// [input_len, n] and biases [n], or per sophisticated node its kernels, their biases, the
/// linear weights and bias; then the leaf logits [n + 1, c], then log beta if trained. Sizes
/// that overflow are an error (nothing is allocated from them).
pub fn tree_lengths(c: &RewardDdtConfig) -> Result<Vec<usize>, LearnError> {
    let (input_len, conv) = c.check()?;
    let n = c.n_nodes();
    let mul = |a: usize, b: usize| {
        a.checked_mul(b).ok_or_else(|| {
            LearnError::config("tree shapes", "sizes that fit in memory", "an overflow")
        })
    };
    let mut lengths = match (conv, &c.node, &c.input) {
        (None, _, _) => vec![mul(input_len, n)?, n],
        (
            Some((o, h, w)),
            NodeConfig::Sophisticated { kernel, .. },
            ddt_core::format::InputSpec::Image { channels, .. },
        ) => {
            let kernels = mul(mul(mul(o, *channels)?, *kernel)?, *kernel)?;
            [kernels, o, mul(mul(o, h)?, w)?, 1].repeat(n)
        }
        _ => unreachable!("checked: sophisticated nodes read images"),
    };
    lengths.push(mul(n + 1, c.leaves.rewards().len())?);
    if c.train_beta {
        lengths.push(1);
    }
    Ok(lengths)
}

/// The lengths of a hand-derived tree's slots ([`SimpleTree`]'s are the visiting order's;
/// [`SophisticatedTree`] concatenates each kind of node parameter over the nodes).
fn tree_slot_lengths(c: &RewardDdtConfig) -> Result<Vec<usize>, LearnError> {
    let lengths = tree_lengths(c)?;
    if c.node == NodeConfig::Simple {
        return Ok(lengths);
    }
    let nodes = 4 * c.n_nodes();
    let mut slots: Vec<usize> = (0..4)
        .map(|k| lengths[..nodes].iter().skip(k).step_by(4).sum())
        .collect();
    slots.extend(&lengths[nodes..]);
    Ok(slots)
}

/// The hand-derived tree holding parameters `params` given in burn's visiting order
/// ([`tree_lengths`]).
fn tree_from_visit_order(c: &RewardDdtConfig, params: &[Vec<f32>]) -> Result<Snapshot, LearnError> {
    check_lengths("tree", &tree_lengths(c)?, params)?;
    let n = c.n_nodes();
    let (leaves_at, node_params) = match c.node {
        NodeConfig::Simple => (2, 2),
        NodeConfig::Sophisticated { .. } => (4 * n, 4 * n),
    };
    let log_beta = if c.train_beta {
        params[leaves_at + 1][0]
    } else {
        c.beta.ln()
    };
    let leaf_logits = params[leaves_at].clone();
    if c.node == NodeConfig::Simple {
        return Ok(Snapshot::SimpleTree(SimpleTree {
            config: c.clone(),
            weights: params[0].clone(),
            bias: params[1].clone(),
            leaf_logits,
            log_beta,
        }));
    }
    let kind = |k: usize| -> Vec<f32> {
        params[..node_params]
            .iter()
            .skip(k)
            .step_by(4)
            .flatten()
            .copied()
            .collect()
    };
    Ok(Snapshot::SophisticatedTree(SophisticatedTree {
        config: c.clone(),
        conv_weights: kind(0),
        conv_bias: kind(1),
        linear_weights: kind(2),
        linear_bias: kind(3),
        leaf_logits,
        log_beta,
    }))
}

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

impl ModelFile {
    /// Parses and checks a model file's text; `path` names it in errors.
    pub fn parse(path: &Path, text: &[u8]) -> Result<Self, LearnError> {
        let file: Self = parse_json(path, text, MODEL_FORMAT)?;
        file.model
            .check()
            .map_err(|e| LearnError::invalid(path, "model", "parameters matching the model", e))?;
        Ok(file)
    }

    /// Writes atomically.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn write(&self, path: &Path) -> Result<(), LearnError> {
        write_json(path, self)
    }

    /// Reads and checks a model file.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read(path: &Path) -> Result<Self, LearnError> {
        Self::parse(path, &read_bounded(path, MODEL_FORMAT)?)
    }
}

/// A reward tree file, a baseline's model file, or a run directory holding either (its
/// `tree.json`, else its `model.json`), as something that scores states. A model file is told
/// by its `format` in the first bytes; anything else is read as a tree.
#[cfg(not(target_arch = "wasm32"))]
pub fn load_scorer(path: &Path) -> Result<Box<dyn StateRewards>, LearnError> {
    let path = model_path(path);
    if is_model_file(&path)? {
        return ModelFile::read(&path)?.model.scorer();
    }
    match ddt_core::io::read_tree_file(&path) {
        Ok(tree) => Ok(Box::new(tree)),
        Err(ddt_core::error::TreeFileError::Io { file, source }) => {
            Err(LearnError::Io { file, source })
        }
        Err(ddt_core::error::TreeFileError::Format { file, source }) => Err(LearnError::invalid(
            file,
            "tree",
            "a reward tree (shared/FORMAT.md) or a ddt-train-model file",
            source,
        )),
    }
}

/// The model file `path` names: itself, or for a run directory its best model
/// ([`crate::run_dir::RunDir::best_model`]).
#[cfg(not(target_arch = "wasm32"))]
pub fn model_path(path: &Path) -> std::path::PathBuf {
    if path.is_dir() {
        crate::run_dir::RunDir::new(path).best_model()
    } else {
        path.to_path_buf()
    }
}

/// True when the file at `path` is a baseline's model file (its `format` in the first bytes is
/// [`MODEL_FORMAT`]); anything else is read as a tree.
#[cfg(not(target_arch = "wasm32"))]
pub fn is_model_file(path: &Path) -> Result<bool, LearnError> {
    let mut head = [0u8; 256];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .map_err(LearnError::io(path))?;
    Ok(String::from_utf8_lossy(&head[..n]).contains(MODEL_FORMAT))
}

/// Writes `value` as JSON atomically (temp file, then rename): a crash leaves the old file.
#[cfg(not(target_arch = "wasm32"))]
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), LearnError> {
    let text = serde_json::to_vec(value)
        .map_err(|e| LearnError::invalid(path, "JSON", "serialisable values", e))?;
    ddt_core::io::write_atomic(path, &text).map_err(LearnError::io(path))
}

/// The bytes of a `format` file, refused before reading if over [`MAX_MODEL_FILE_BYTES`].
#[cfg(not(target_arch = "wasm32"))]
pub fn read_bounded(path: &Path, format: &str) -> Result<Vec<u8>, LearnError> {
    read_at_most(
        path,
        MAX_MODEL_FILE_BYTES,
        &format!("a {format} file of at most {MAX_MODEL_FILE_BYTES} bytes"),
    )
}

/// The bytes of the file at `path`, refused before reading if over `most` bytes (`expected`
/// says what was expected, for the error).
#[cfg(not(target_arch = "wasm32"))]
pub fn read_at_most(path: &Path, most: u64, expected: &str) -> Result<Vec<u8>, LearnError> {
    let len = std::fs::metadata(path).map_err(LearnError::io(path))?.len();
    if len > most {
        return Err(LearnError::invalid(
            path,
            "size",
            expected,
            format!("{len} bytes"),
        ));
    }
    std::fs::read(path).map_err(LearnError::io(path))
}

/// Parses a versioned JSON file whose `format` field must be `format` and `version` 1; errors
/// name the JSON path.
pub fn parse_json<T: DeserializeOwned>(
    path: &Path,
    text: &[u8],
    format: &str,
) -> Result<T, LearnError> {
    if text.len() as u64 > MAX_MODEL_FILE_BYTES {
        return Err(LearnError::invalid(
            path,
            "size",
            format!("a {format} file of at most {MAX_MODEL_FILE_BYTES} bytes"),
            format!("{} bytes", text.len()),
        ));
    }
    let value: serde_json::Value = serde_json::from_slice(text)
        .map_err(|e| LearnError::invalid(path, "JSON", format!("{format} JSON"), e))?;
    let found = value
        .get("format")
        .and_then(|f| f.as_str())
        .unwrap_or("none");
    if found != format {
        return Err(LearnError::invalid(path, "format", format, found));
    }
    let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
    if version != 1 {
        return Err(LearnError::invalid(path, "version", "1", version));
    }
    serde_path_to_error::deserialize(value).map_err(|e| {
        LearnError::invalid(
            path,
            e.path().to_string(),
            format!("a valid {format}"),
            e.inner(),
        )
    })
}

#[cfg(test)]
#[cfg(not(target_arch = "wasm32"))]
mod tests {
    use super::*;
    use crate::config::{CnnRewardConfig, MlpRewardConfig};
    use crate::rng::Rng;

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
        let params = config.draw(&mut Rng::new(1)).unwrap();
        let path = model_file(
            &dir,
            "ok.json",
            Snapshot::Burn {
                config: ModelConfig::Cnn(config),
                params,
            },
        );
        let file = ModelFile::read(&path).unwrap();
        let states = ndarray::Array2::from_elem((3, 784), 0.5f32);
        let (r, argmax) = file.model.scorer().unwrap().rewards(states.view()).unwrap();
        assert_eq!((r.len(), argmax), (3, None));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
