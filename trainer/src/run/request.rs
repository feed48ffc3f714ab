//! What a run was asked to do, saved as its `config.json` before the first epoch, so
//! `--resume` finishes the same request: the dataset, the model, the training settings and
//! where else the result goes (`--out`). Also how a new run's directory is named.

use std::path::{Path, PathBuf};

use ddt_learn::config::ModelConfig;
use ddt_learn::dataset::merge::LabelChoice;
use ddt_learn::run_dir::RunDir;
use ddt_learn::train_config::TrainConfig;
use serde::{Deserialize, Serialize};

use crate::error::TrainerError;

/// `config.json` is small; anything much larger is not one.
const MAX_REQUEST_BYTES: u64 = 16 << 20;

/// A run's request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRequest {
    /// The dataset file.
    pub dataset: PathBuf,
    /// The model.
    pub model: ModelConfig,
    /// The training settings.
    pub train: TrainConfig,
    /// `--resample-train-pairs`: fresh MNIST gridworld pairs every epoch.
    #[serde(default)]
    pub resample_train_pairs: Option<usize>,
    /// `--mnist-dir` for the resampler.
    #[serde(default)]
    pub mnist_dir: Option<PathBuf>,
    /// Which labels of a merged label file train (`--labels`).
    #[serde(default)]
    pub labels: Option<LabelChoice>,
    /// `--out`: a copy of the best model, written when the run finishes (also when it
    /// finishes after `--resume`).
    #[serde(default)]
    pub out: Option<PathBuf>,
}

impl RunRequest {
    /// Writes `run`'s `config.json` (atomically; the directory must exist).
    pub fn write(&self, run: &RunDir) -> Result<(), TrainerError> {
        let path = run.config();
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| TrainerError::invalid(&path, "run config", "serialisable", e))?;
        ddt_core::io::write_atomic(&path, text.as_bytes()).map_err(TrainerError::io(&path))
    }

    /// Reads `run`'s `config.json`, bounded before it is read.
    pub fn read(run: &RunDir) -> Result<Self, TrainerError> {
        let path = run.config();
        let bytes = ddt_learn::snapshot::read_at_most(
            &path,
            MAX_REQUEST_BYTES,
            &format!("a run config of at most {MAX_REQUEST_BYTES} bytes"),
        )?;
        serde_json::from_slice(&bytes).map_err(|e| {
            TrainerError::invalid(
                &path,
                "run config",
                "a run config written by `ddt-train train`",
                e,
            )
        })
    }
}

/// A new run's directory under `runs`: `<environment>__<model>__<seed>__<UTC time>`.
pub fn new_run_dir(runs: &Path, environment: &str, model: &str, seed: u64) -> RunDir {
    RunDir::new(runs.join(format!(
        "{environment}__{model}__{seed}__{}",
        utc_stamp(time::OffsetDateTime::now_utc())
    )))
}

/// The time now as the metadata's `created` (and run names') `YYYYMMDDTHHMMSSZ`.
pub fn created_now() -> String {
    utc_stamp(time::OffsetDateTime::now_utc())
}

/// `at` as `YYYYMMDDTHHMMSSZ` (ISO 8601's basic format, UTC).
fn utc_stamp(at: time::OffsetDateTime) -> String {
    let at = at.to_offset(time::UtcOffset::UTC);
    format!(
        "{:04}{:02}{:02}T{:02}{:02}{:02}Z",
        at.year(),
        u8::from(at.month()),
        at.day(),
        at.hour(),
        at.minute(),
        at.second()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_utc_basic_format() {
        // 2024-02-29 23:59:58 UTC is 1709251198 s after the epoch (date -u -d @1709251198).
        let at = time::OffsetDateTime::from_unix_timestamp(1_709_251_198).unwrap();
        assert_eq!(utc_stamp(at), "20240229T235958Z");
        let plus_two = at.to_offset(time::UtcOffset::from_hms(2, 0, 0).unwrap());
        assert_eq!(
            utc_stamp(plus_two),
            "20240229T235958Z",
            "offsets are undone"
        );
        assert_eq!(
            utc_stamp(time::OffsetDateTime::UNIX_EPOCH),
            "19700101T000000Z"
        );
    }

    #[test]
    fn a_request_round_trips_and_a_foreign_file_is_named() {
        let dir = std::env::temp_dir().join(format!("ddt-run-request-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let run = RunDir::new(&dir);
        let request = RunRequest {
            dataset: "d.safetensors".into(),
            model: ModelConfig::Mlp(ddt_learn::config::MlpRewardConfig {
                input: 2,
                hidden: vec![4],
            }),
            train: TrainConfig {
                epochs: 3,
                batch_pairs: 8,
                learning_rate: 0.01,
                weight_decay: 0.0,
                patience: 2,
                penalty_lambda: 0.0,
                seed: 7,
                gradient: Default::default(),
                objective: Default::default(),
            },
            resample_train_pairs: None,
            mnist_dir: None,
            labels: None,
            out: Some("copy.json".into()),
        };
        request.write(&run).unwrap();
        assert_eq!(RunRequest::read(&run).unwrap(), request);
        std::fs::write(run.config(), "{\"dataset\": 3}").unwrap();
        let e = RunRequest::read(&run).unwrap_err().to_string();
        assert!(e.contains("config.json") && e.contains("run config"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
