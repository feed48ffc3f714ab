//! `ddt-train train`: a run directory from a dataset, a model and settings.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};

use ddt_learn::checkpoint::Checkpoint;
use ddt_learn::config::{CnnRewardConfig, LeafConfig, ModelConfig, NodeConfig};
use ddt_learn::dataset::file::read_dataset_with_record;
use ddt_learn::dataset::merge::{choose_labels, LabelChoice};
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::distill::regression_targets;
use ddt_learn::metrics::TrainOutcome;
use ddt_learn::presets;
use ddt_learn::run_dir::RunDir;
use ddt_learn::train_config::Objective;
use ddt_learn::train_config::{GradientEngine, TrainConfig};
use ddt_train::error::TrainerError;
use ddt_train::progress::{ProgressMode, Reporter};
use ddt_train::recipes::{self, GridworldDataConfig};
use ddt_train::run::files::{best_metrics, write_best_model, write_metrics, BestModelOutput};
use ddt_train::run::request::{created_now, new_run_dir, RunRequest};
use ddt_train::train::{train, TrainRequest};

use super::args::*;
use super::data::load_mnist;

fn leaves_from_settings(s: &TrainSettings, p: &presets::PresetValues) -> LeafConfig {
    match s.leaves {
        None => p.leaves.clone(),
        Some(LeavesArg::Il) => {
            let LeafConfig::Interpolation { r_min, r_max } = p.leaves.as_interpolation() else {
                unreachable!("as_interpolation gives IL leaves")
            };
            LeafConfig::Interpolation {
                r_min: s.r_min.unwrap_or(r_min),
                r_max: s.r_max.unwrap_or(r_max),
            }
        }
        Some(LeavesArg::Crl) => {
            let LeafConfig::Classes { rewards } = p.leaves.as_classes() else {
                unreachable!("as_classes gives CRL leaves")
            };
            LeafConfig::Classes {
                rewards: s.rewards.clone().unwrap_or(rewards),
            }
        }
    }
}

/// The model of a new run: the settings (flags over the TOML file), then the kind's default
/// ([`presets::default_model`]).
fn model_from_settings(
    a: &TrainArgs,
    s: &TrainSettings,
    p: &presets::PresetValues,
    kind: presets::ModelKind,
    data: &std::path::Path,
    dataset: &PreferenceDataset,
) -> Result<ModelConfig> {
    let mut model = presets::default_model(dataset, kind, p)
        .with_context(|| format!("{}: the model", data.display()))?;
    match &mut model {
        ModelConfig::Ddt(tree) => {
            tree.depth = s.depth.unwrap_or(tree.depth);
            tree.beta = s.beta.unwrap_or(tree.beta);
            tree.train_beta = s.train_beta || tree.train_beta;
            let sophisticated = matches!(tree.node, NodeConfig::Sophisticated { .. });
            tree.node = match s.node {
                Some(NodeArg::Simple) => NodeConfig::Simple,
                None if !sophisticated => NodeConfig::Simple,
                Some(NodeArg::Sophisticated) | None => {
                    presets::sophisticated_node(a.conv_channels, a.conv_kernel, a.conv_stride)
                }
            };
            tree.leaves = leaves_from_settings(s, p);
        }
        ModelConfig::Mlp(mlp) => {
            if let Some(hidden) = s.hidden.clone() {
                mlp.hidden = hidden;
            }
        }
        ModelConfig::Cnn(cnn) => {
            if let Some(arch) = s.cnn {
                let mut chosen = match arch {
                    CnnArg::Mnist => CnnRewardConfig::mnist(),
                    CnnArg::Trex => CnnRewardConfig::trex(),
                };
                (chosen.channels, chosen.height, chosen.width) =
                    (cnn.channels, cnn.height, cnn.width);
                chosen.shapes()?;
                *cnn = chosen;
            }
        }
    }
    Ok(model)
}

/// `--classify`: class leaves with one value per class of the dataset (0 .. K-1) unless the
/// flags or the file give the leaves; the model must be a tree.
fn classifier_leaves(
    s: &TrainSettings,
    model: &mut ModelConfig,
    data: &std::path::Path,
    dataset: &PreferenceDataset,
) -> Result<()> {
    let rows = ddt_learn::classify::labelled_split(dataset)
        .with_context(|| format!("{}: --classify", data.display()))?;
    let ModelConfig::Ddt(tree) = model else {
        anyhow::bail!(
            "--classify trains a tree; --model {} is not one",
            model.short_name()
        );
    };
    if s.leaves.is_none() && s.rewards.is_none() {
        tree.leaves = LeafConfig::Classes {
            rewards: (0..rows.classes).map(|k| k as f32).collect(),
        };
    }
    ddt_learn::classify::check_classifier(model, rows.classes)
        .with_context(|| format!("{}: --classify", data.display()))
}

/// The model and training settings of a new run, from the preset, the TOML file and the flags.
fn new_run_request(
    a: &TrainArgs,
    data: &std::path::Path,
    dataset: &PreferenceDataset,
) -> Result<RunRequest> {
    let file: TrainSettings = match &a.config {
        Some(p) => toml::from_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("{}: not a valid training config", p.display()))?,
        None => TrainSettings::default(),
    };
    let s = &a.settings.over(&file);
    let kind = match s.model.unwrap_or(ModelArg::Ddt) {
        ModelArg::Ddt => presets::ModelKind::Ddt,
        ModelArg::Mlp => presets::ModelKind::Mlp,
        ModelArg::Cnn => presets::ModelKind::Cnn,
    };
    let preset = match a.preset {
        Preset::Fast => presets::Preset::Fast,
        Preset::Paper => presets::Preset::Paper,
    };
    let p = presets::preset_values(&dataset.meta.environment, preset, kind);
    let mut model = model_from_settings(a, s, &p, kind, data, dataset)?;
    if a.classify {
        classifier_leaves(s, &mut model, data, dataset)?;
    }
    let d = presets::default_train(&p);
    let train = TrainConfig {
        epochs: s.epochs.unwrap_or(d.epochs),
        batch_pairs: s.batch_pairs.unwrap_or(d.batch_pairs),
        learning_rate: s.learning_rate.unwrap_or(d.learning_rate),
        weight_decay: s.weight_decay.unwrap_or(d.weight_decay),
        patience: s.patience.unwrap_or(d.patience),
        penalty_lambda: s.penalty.unwrap_or(d.penalty_lambda),
        seed: s.seed.unwrap_or(d.seed),
        gradient: match a.gradient {
            GradientArg::Auto => GradientEngine::Auto,
            GradientArg::Autodiff => GradientEngine::Autodiff,
        },
        objective: if a.classify {
            Objective::Classification
        } else {
            Objective::Preference
        },
    };
    Ok(RunRequest {
        dataset: data.to_path_buf(),
        model,
        train,
        resample_train_pairs: a.resample_train_pairs,
        mnist_dir: a.mnist_dir.clone(),
        labels: a.labels.clone(),
        out: a.out.clone(),
    })
}

#[cfg(feature = "burn")]
#[allow(deprecated)] // burn's wgpu constructor is current; only the feature gate matters here
fn device(arg: DeviceArg) -> Result<burn::tensor::Device> {
    match arg {
        DeviceArg::Cpu => Ok(ddt_train::model::cpu_device()),
        #[cfg(feature = "wgpu")]
        DeviceArg::Wgpu => Ok(burn::tensor::Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
        #[cfg(not(feature = "wgpu"))]
        DeviceArg::Wgpu => anyhow::bail!(
            "--device wgpu: this ddt-train was built without the GPU backend; rebuild with `cargo build --release -p ddt-train --features wgpu`"
        ),
    }
}

/// A new run: settings from the flags, a fresh directory. A resumed one: the run's own, and its
/// checkpoint.
/// A dataset as read, with its file record for tree metadata.
type ReadDataset = (PreferenceDataset, serde_json::Value);

/// The labels `choice` picks from a merged label file (`data merge`), or the file as read; the
/// record (tree metadata) says which.
fn chosen_labels(
    read: ReadDataset,
    data: &std::path::Path,
    choice: Option<&LabelChoice>,
) -> Result<ReadDataset> {
    let Some(c) = choice else {
        return Ok(read);
    };
    let (d, mut record) = read;
    let chosen = choose_labels(data, &d, c)?;
    record["labels"] = serde_json::to_value(c)?;
    Ok((chosen, record))
}

/// The run's request, directory and (resuming) checkpoint; a new run also returns its dataset,
/// read once. A resumed run keeps its whole request (`--out` included); `--epochs` and `--out`
/// given with `--resume` replace the request's.
fn run_request(
    a: &TrainArgs,
) -> Result<(RunRequest, RunDir, Option<Checkpoint>, Option<ReadDataset>)> {
    Ok(match &a.resume {
        Some(dir) => {
            let run = RunDir::new(dir);
            let mut request = RunRequest::read(&run)?;
            let checkpoint = Checkpoint::read(&run.checkpoint())?;
            if let Some(e) = a.settings.epochs {
                request.train.epochs = e;
            }
            if a.out.is_some() {
                request.out.clone_from(&a.out);
            }
            (request, run, Some(checkpoint), None)
        }
        None => {
            let data = a.data.clone().context("--data is required")?;
            let read = read_dataset_with_record(&data)?;
            let (dataset, record) = chosen_labels(read, &data, a.labels.as_ref())?;
            let request = new_run_request(a, &data, &dataset)?;
            let run = new_run_dir(
                &a.runs,
                &dataset.meta.environment,
                &request.model.short_name(),
                request.train.seed,
            );
            (request, run, None, Some((dataset, record)))
        }
    })
}

/// The metadata every exported tree of the run carries: environment, dataset (by name, size and
/// fingerprint), training settings, creation time.
fn run_metadata(
    cfg: &RunRequest,
    dataset: &PreferenceDataset,
    mut record: serde_json::Value,
) -> Result<serde_json::Map<String, serde_json::Value>> {
    let mut metadata = serde_json::Map::new();
    metadata.insert(
        "environment".into(),
        dataset.meta.environment.clone().into(),
    );
    record["source"] = dataset.meta.source.clone().into();
    record["seed"] = serde_json::json!(dataset.meta.seed);
    metadata.insert("dataset".into(), record);
    metadata.insert("training".into(), serde_json::to_value(&cfg.train)?);
    metadata.insert("created".into(), created_now().into());
    Ok(metadata)
}

/// With `--resample-train-pairs`: fresh MNIST gridworld training pairs for every epoch.
type EpochPairs = Box<dyn Fn(usize) -> Result<PreferenceDataset, ddt_train::error::LearnError>>;

/// The resampler of `--resample-train-pairs`, checked before the run directory is made, so a
/// bad request leaves nothing behind.
fn resampler(cfg: &RunRequest, dataset: &PreferenceDataset) -> Result<Option<EpochPairs>> {
    Ok(match cfg.resample_train_pairs {
        None => None,
        Some(n) => {
            let mut recipe: GridworldDataConfig = dataset
                .meta
                .extra
                .get("config")
                .and_then(|c| serde_json::from_value(c.clone()).ok())
                .with_context(|| format!("{}: --resample-train-pairs needs an MNIST gridworld dataset made by `ddt-train data create` (its metadata has no gridworld config)", cfg.dataset.display()))?;
            recipe.train_pairs = n;
            recipe.validation_pairs = 0;
            let images = load_mnist(cfg.mnist_dir.as_deref(), None)?;
            let seed = dataset.meta.seed.unwrap_or(0);
            Some(Box::new(move |epoch: usize| {
                recipes::gridworld(&recipe, &images, seed ^ (0x5EED_0000 + epoch as u64))
                    .map_err(TrainerError::into_learn)
            }))
        }
    })
}

/// Runs `ddt-train train`; returns the run directory.
/// The regression objective's per-state targets for `cfg`'s model (a tree: the teacher's
/// rewards mapped onto its leaves' reward range), switching `cfg` to that objective; `None`
/// (and a check that the run does not need them) without a teacher.
fn regression_targets_for(
    cfg: &mut RunRequest,
    teacher_rewards: Option<&[f32]>,
) -> Result<Option<Vec<f32>>> {
    let Some(rewards) = teacher_rewards else {
        anyhow::ensure!(
            cfg.train.objective != Objective::Regression,
            "this run regresses a teacher's per-state rewards, which are not stored with it: \
             start it again with `ddt-train distill --objective regress` (such runs do not resume)"
        );
        return Ok(None);
    };
    let ModelConfig::Ddt(tree) = &cfg.model else {
        anyhow::bail!(
            "--objective regress trains a tree (its leaves' reward range receives the teacher's \
             rewards); this run's model is {}",
            cfg.model.short_name()
        );
    };
    let (lo, hi) = tree.leaves.reward_range();
    cfg.train.objective = Objective::Regression;
    Ok(Some(regression_targets(rewards, lo, hi)))
}

/// The hand-derived gradients run on the CPU: a GPU would silently go unused.
fn check_device(a: &TrainArgs, cfg: &RunRequest) -> Result<()> {
    anyhow::ensure!(
        a.device == DeviceArg::Cpu || cfg.train.gradient == GradientEngine::Autodiff,
        "--device wgpu: every model trains on hand-derived CPU gradients by default; add --gradient autodiff to train this {} on burn's GPU backend (a build with `--features wgpu`)",
        cfg.model.short_name()
    );
    Ok(())
}

/// The line a run with a progress bar starts with: what trains on what, and where.
fn banner(
    cfg: &RunRequest,
    dataset: &PreferenceDataset,
    run: &std::path::Path,
    resuming: bool,
) -> Result<String> {
    let (train, validation, unit) = if cfg.train.objective == Objective::Classification {
        let rows = ddt_learn::classify::labelled_split(dataset)?;
        (rows.train.len(), rows.validation.len(), "labelled states")
    } else {
        (
            dataset.pair_indices(Split::Train).len(),
            dataset.pair_indices(Split::Validation).len(),
            "pairs",
        )
    };
    Ok(format!(
        "{} {} on {} ({train} train / {validation} validation {unit}) -> {}",
        if resuming { "resuming" } else { "training" },
        cfg.model.short_name(),
        cfg.dataset.display(),
        run.display()
    ))
}

/// What a build without burn cannot train, refused before anything is written.
#[cfg(not(feature = "burn"))]
fn check_without_burn(a: &TrainArgs, cfg: &RunRequest) -> Result<()> {
    anyhow::ensure!(
        a.device == DeviceArg::Cpu,
        "--device wgpu: this ddt-train was built without burn; rebuild with `--features wgpu`"
    );
    anyhow::ensure!(
        cfg.train.gradient == GradientEngine::Auto,
        "{}: --gradient autodiff trains on burn, and this ddt-train was built without the `burn` feature; rebuild with `cargo build --release -p ddt-train --features burn`",
        cfg.model.short_name()
    );
    Ok(())
}

/// What export would refuse at the end is refused before the run directory exists.
fn check_exportable(cfg: &RunRequest) -> Result<()> {
    if let ModelConfig::Ddt(c) = &cfg.model {
        c.check().with_context(|| {
            format!(
                "{}: refusing to train a tree that could not be exported",
                cfg.dataset.display()
            )
        })?;
    }
    Ok(())
}

/// Writes a finished run: its metrics, its best model (and figures), the `--out` copy.
fn save_run(
    run: &RunDir,
    cfg: &RunRequest,
    outcome: &TrainOutcome,
    dataset: &PreferenceDataset,
    metadata: serde_json::Map<String, serde_json::Value>,
    seconds: f64,
) -> Result<()> {
    write_metrics(run.path(), &outcome.history)?;
    let output = BestModelOutput {
        dir: run.path(),
        figures: &run.explain(),
        metadata,
        metrics: best_metrics(outcome, seconds),
    };
    let (saved, _) = write_best_model(outcome, dataset, output)?;
    if let Some(out) = &cfg.out {
        saved.write(out)?;
    }
    Ok(())
}

/// The line a finished run ends with: its best epoch and validation accuracy.
fn summary(outcome: &TrainOutcome, classify: bool, seconds: f64, run: &RunDir) -> String {
    let (best_epoch, epochs) = (outcome.best_epoch, outcome.history.len());
    let best = &outcome.history[best_epoch - 1];
    format!(
        "best epoch {} of {}: validation {}accuracy soft {:.2}%{}{}; {:.1} s; run {}",
        best_epoch,
        epochs,
        if classify { "classification " } else { "" },
        100.0 * best.accuracy_soft,
        best.accuracy_argmax
            .map_or(String::new(), |a| format!(", argmax {:.2}%", 100.0 * a)),
        best.tie_rate_argmax.map_or(String::new(), |t| format!(
            " (argmax ties {:.1}%)",
            100.0 * t
        )),
        seconds,
        run.path().display()
    )
}

/// Trains as `a` says; `teacher_rewards` (one per observation row of the dataset) switches to
/// the regression objective (`distill --objective regress`). Returns the run directory.
pub(crate) fn run_train(a: TrainArgs, teacher_rewards: Option<&[f32]>) -> Result<PathBuf> {
    let (mut cfg, run, resume, read) = run_request(&a)?;
    let targets = regression_targets_for(&mut cfg, teacher_rewards)?;
    check_device(&a, &cfg)?;
    let (dataset, record) = match read {
        Some(read) => read,
        None => chosen_labels(
            read_dataset_with_record(&cfg.dataset)?,
            &cfg.dataset,
            cfg.labels.as_ref(),
        )?,
    };
    #[cfg(feature = "burn")]
    let device = device(a.device)?;
    #[cfg(not(feature = "burn"))]
    check_without_burn(&a, &cfg)?;
    let resampler = resampler(&cfg, &dataset)?;
    check_exportable(&cfg)?;
    std::fs::create_dir_all(run.path())
        .with_context(|| format!("creating {}", run.path().display()))?;
    if resume.is_none() {
        cfg.write(&run)?;
    }
    let metadata = run_metadata(&cfg, &dataset, record)?;
    let mode = match a.progress {
        ProgressArg::Bar => ProgressMode::Bar,
        ProgressArg::Json => ProgressMode::Json,
        ProgressArg::None => ProgressMode::Silent,
    };
    if mode == ProgressMode::Bar {
        eprintln!("{}", banner(&cfg, &dataset, run.path(), resume.is_some())?);
    }
    let t0 = Instant::now();
    let mut request = TrainRequest::new(&dataset, &cfg.model, &cfg.train);
    request.metadata = metadata.clone();
    request.checkpoint = Some(run.checkpoint());
    request.resume = resume;
    request.state_targets = targets.as_deref();
    #[cfg(feature = "burn")]
    {
        request.device = device;
    }
    request.resample = resampler.as_deref();
    let name = cfg.model.short_name();
    let outcome = train(request, &mut Reporter::new(mode))
        .with_context(|| format!("training {name} (run directory {})", run.path().display()))?;
    let seconds = t0.elapsed().as_secs_f64();
    save_run(&run, &cfg, &outcome, &dataset, metadata, seconds)?;
    let classify = cfg.train.objective == Objective::Classification;
    println!("{}", summary(&outcome, classify, seconds, &run));
    Ok(run.path().to_path_buf())
}
