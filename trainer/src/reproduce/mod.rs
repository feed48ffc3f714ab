//! `ddt-train reproduce`: the paper's experiments at a chosen scale, written to a report
//! directory: `report.md` with each of the paper's tables (the paper's number beside ours), the
//! explain figures of every tree, and training curves (PNG and SVG).
//!
//! Every cell (a dataset, a trained model, an RL evaluation) stores its result under `cells/`
//! when it finishes; a rerun loads finished cells instead of recomputing them, and training
//! resumes from its per-epoch checkpoint, so an interrupted reproduction continues where it
//! stopped. `scale.json` records the directory's scale, and a run at another one is refused
//! (`scale_marker.rs`).
//!
//! Beyond the paper's tables: CartPole out of distribution across datasets
//! (`datasets_study.rs`), the preferred pole angle at the track's edge across initialisation
//! seeds and a mirrored tree (`edge_study.rs`), the MNIST CRL trees with the reference code's
//! settings (`crl_reference.rs`), the neural baselines distilled into trees
//! (`distill_study.rs`), and the paper's appendix comparisons on MNIST 0-3 (`appendix_study.rs`).

mod appendix_study;
mod crl_reference;
mod datasets_study;
mod distill_study;
mod edge_study;
mod paper;
mod scale_marker;
mod tree_look;
mod unseen_pairs;

use std::path::{Path, PathBuf};
use std::time::Instant;

use ddt_core::RewardTree;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::env::cartpole::StartDistribution;
use crate::error::TrainerError;
use crate::escape::code_span;
use crate::plot::{line_chart, line_chart_png, Series};
use crate::recipes::{self, CartPoleDataConfig, GridworldDataConfig, MnistTask};
use crate::rl::gridworld_score::{gridworld_scores, GridworldRlConfig, GridworldScores};
use crate::rl::ppo::{run_seeds, PpoConfig, ReturnStats, RewardSource};
use crate::run::files::{best_metrics, write_best_model, write_metrics, BestModelOutput};
use crate::sources::mnist::DigitImages;
use crate::train::{train, TrainRequest};
use appendix_study::appendix_study;
use crl_reference::crl_reference_study;
use datasets_study::datasets_study;
use ddt_learn::checkpoint::Checkpoint;
use ddt_learn::config::ModelConfig;
use ddt_learn::dataset::file::{read_dataset, write_dataset};
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::metrics::{EpochMetrics, Progress, Silent};
use ddt_learn::pairs::{evaluate_rewards, StateRewards};
use ddt_learn::parallel::threads;
use ddt_learn::presets::{default_model, default_train, preset_values, ModelKind, Preset};
use ddt_learn::run_dir::RunDir;
use ddt_learn::train_config::{model_features, TrainConfig};
use distill_study::{cartpole_distill_study, mnist_distill_study};
use edge_study::edge_study;
pub use scale_marker::ensure_scale;
use unseen_pairs::unseen_pairs_table;

/// The scale of a reproduction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// Toy sizes for the test command (a minute in a debug build).
    Smoke,
    /// Minutes: the `fast` data and training presets, PPO 100k steps x 2 seeds.
    Fast,
    /// The paper: its datasets and settings, PPO 500k steps x 10 seeds x 100 episodes.
    Paper,
}

/// Which of the paper's experiments a reproduction runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiments {
    /// CartPole and MNIST.
    All,
    /// CartPole: the trees' and the MLP's training, PPO in and out of distribution.
    Cartpole,
    /// MNIST gridworlds: training, value-iteration RL scores, validation accuracy.
    Mnist,
}

impl Experiments {
    fn cartpole(self) -> bool {
        self != Self::Mnist
    }

    fn mnist(self) -> bool {
        self != Self::Cartpole
    }
}

struct Sizes {
    data_fast: bool,
    train_preset: Preset,
    epochs: Option<usize>,
    pairs: Option<(usize, usize)>,
    ppo_steps: usize,
    ppo_seeds: u64,
    episodes: usize,
    grids: usize,
    /// CartPole trees (seeds 0..n) whose out-of-distribution RL is compared with what the tree
    /// asks of the pole at the track's edge (one PPO seed each).
    tree_seeds: u64,
    /// MNIST CRL trees (seeds 0..n) trained with the reference code's CRL settings.
    reference_seeds: u64,
    /// CartPole datasets (data seeds 0..n) whose trees' and MLPs' out-of-distribution RL is
    /// compared (one PPO seed each).
    data_seeds: u64,
    /// Random-policy episodes per start behind the fresh pairs of the CartPole distillation.
    fresh_episodes: usize,
}

fn sizes(scale: Scale) -> Sizes {
    match scale {
        Scale::Smoke => Sizes {
            data_fast: true,
            train_preset: Preset::Fast,
            epochs: Some(1),
            pairs: Some((120, 60)),
            ppo_steps: 4096,
            ppo_seeds: 1,
            episodes: 10,
            grids: 5,
            tree_seeds: 2,
            reference_seeds: 1,
            data_seeds: 2,
            fresh_episodes: 3,
        },
        Scale::Fast => Sizes {
            data_fast: true,
            train_preset: Preset::Fast,
            epochs: None,
            pairs: None,
            ppo_steps: 100_000,
            ppo_seeds: 2,
            episodes: 100,
            grids: 100,
            tree_seeds: 3,
            reference_seeds: 3,
            data_seeds: 3,
            fresh_episodes: 20,
        },
        Scale::Paper => Sizes {
            data_fast: false,
            train_preset: Preset::Paper,
            epochs: None,
            pairs: None,
            ppo_steps: 500_000,
            ppo_seeds: 10,
            episodes: 100,
            grids: 100,
            tree_seeds: 10,
            reference_seeds: 5,
            data_seeds: 10,
            fresh_episodes: 50,
        },
    }
}

/// A finished training cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TrainedCell {
    accuracy_soft: f64,
    accuracy_argmax: Option<f64>,
    history: Vec<EpochMetrics>,
    /// Relative to the report directory (so the directory can move).
    model_file: PathBuf,
    seconds: f64,
}

/// A finished PPO cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PpoCell {
    stats: ReturnStats,
    curves: Vec<Vec<(usize, f64)>>,
    seconds: f64,
}

struct Run<'a> {
    out: PathBuf,
    /// Cells already reported in this invocation (loaded again silently).
    seen: std::collections::HashSet<String>,
    images: &'a DigitImages,
    sizes: Sizes,
    log: &'a mut dyn FnMut(&str),
    /// Per cell, in order of first use: its compute time when it ran (loaded cells: the time
    /// they store).
    timings: Vec<(String, f64)>,
}

/// An environment of the report; its name is part of cell names, files and tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Task {
    /// CartPole (cart position and pole angle).
    CartPole,
    /// An MNIST gridworld.
    Mnist(MnistTask),
}

impl Task {
    /// The three MNIST gridworlds, in the paper's order.
    pub(crate) const MNIST: [Task; 3] = [
        Task::Mnist(MnistTask::ZeroOne),
        Task::Mnist(MnistTask::ZeroThree),
        Task::Mnist(MnistTask::ZeroNine),
    ];
    /// Every environment, in the report's order.
    pub(crate) const ALL: [Task; 4] = [
        Task::CartPole,
        Self::MNIST[0],
        Self::MNIST[1],
        Self::MNIST[2],
    ];

    /// The name datasets and run directories use.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::CartPole => "cartpole",
            Self::Mnist(t) => t.name(),
        }
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The file stem (and cell-name part) of `env`'s dataset with data seed `seed`: `env` itself for
/// seed 0, so the tables' cells keep their names.
fn data_stem(env: Task, seed: u64) -> String {
    if seed == 0 {
        env.to_string()
    } else {
        format!("{env}-data{seed}")
    }
}

/// A model the report trains; its name is part of cell names, files and tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    /// A tree with class (CRL) leaves.
    Crl,
    /// A tree with interpolation (IL) leaves.
    Il,
    /// The MLP baseline.
    Mlp,
    /// The MNIST CNN baseline.
    Cnn,
}

impl Kind {
    fn model_kind(self) -> ModelKind {
        match self {
            Self::Crl | Self::Il => ModelKind::Ddt,
            Self::Mlp => ModelKind::Mlp,
            Self::Cnn => ModelKind::Cnn,
        }
    }
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Crl => "crl",
            Self::Il => "il",
            Self::Mlp => "mlp",
            Self::Cnn => "cnn",
        })
    }
}

/// The reward a PPO cell optimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PpoReward {
    /// CartPole's own reward.
    Truth,
    /// A trained model's soft reward (or a tree's argmax reward).
    Learned {
        /// Which model.
        kind: Kind,
        /// The argmax reward instead of the soft one.
        argmax: bool,
    },
    /// The CartPole tree mirrored in x (the edge study's control).
    Mirrored,
}

impl PpoReward {
    /// (model, reward) as cell names write them.
    fn names(self) -> (String, &'static str) {
        match self {
            Self::Truth => ("none".into(), "true"),
            Self::Learned { kind, argmax } => {
                (kind.to_string(), if argmax { "argmax" } else { "soft" })
            }
            Self::Mirrored => ("crl-mirrored".into(), "soft"),
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainerError + '_ {
    move |source| TrainerError::from(crate::error::LearnError::io(path)(source))
}

impl Run<'_> {
    fn cell<T: Serialize + DeserializeOwned>(
        &mut self,
        name: &str,
        compute: impl FnOnce(&mut Self) -> Result<T, TrainerError>,
    ) -> Result<T, TrainerError> {
        let path = self.out.join("cells").join(format!("{name}.json"));
        if let Ok(text) = std::fs::read_to_string(&path) {
            let value: Option<serde_json::Value> = serde_json::from_str(&text).ok();
            if let Some((value, v)) =
                value.and_then(|j| Some((j.clone(), serde_json::from_value::<T>(j).ok()?)))
            {
                if self.seen.insert(name.to_string()) {
                    (self.log)(&format!("{name}: done earlier (cells/{name}.json)"));
                    if let Some(seconds) = value.get("seconds").and_then(|s| s.as_f64()) {
                        self.timings.push((name.to_string(), seconds));
                    }
                }
                return Ok(v);
            }
        }
        self.seen.insert(name.to_string());
        let t0 = Instant::now();
        (self.log)(&format!("{name}: running"));
        let v = compute(self)?;
        std::fs::create_dir_all(self.out.join("cells")).map_err(io(&self.out))?;
        let json = serde_json::to_value(&v)
            .map_err(|e| TrainerError::invalid(&path, "report cell", "serialisable values", e))?;
        let text = serde_json::to_vec_pretty(&json)
            .map_err(|e| TrainerError::invalid(&path, "report cell", "serialisable values", e))?;
        ddt_core::io::write_atomic(&path, &text).map_err(io(&path))?;
        // A cell's own `seconds` (a resumed training's includes its earlier invocations) is
        // what the timing table shows, as when the cell is loaded later.
        let seconds = json
            .get("seconds")
            .and_then(|s| s.as_f64())
            .unwrap_or_else(|| t0.elapsed().as_secs_f64());
        (self.log)(&format!(
            "{name}: finished in {:.1} s",
            t0.elapsed().as_secs_f64()
        ));
        self.timings.push((name.to_string(), seconds));
        Ok(v)
    }

    fn dataset(&mut self, env: Task) -> Result<PreferenceDataset, TrainerError> {
        self.dataset_with_seed(env, 0)
    }

    /// `env`'s dataset drawn with data seed `seed` (0: the tables' dataset).
    fn dataset_with_seed(
        &mut self,
        env: Task,
        seed: u64,
    ) -> Result<PreferenceDataset, TrainerError> {
        let (fast, pairs) = (self.sizes.data_fast, self.sizes.pairs);
        let stem = data_stem(env, seed);
        self.dataset_file(env, &stem, fast, pairs, seed)
    }

    /// `data/<stem>.safetensors`, created from `env`'s recipe with data seed `seed` (its fast
    /// or paper sizes, with `pairs` = (train, validation) instead if given) unless it exists.
    fn dataset_file(
        &mut self,
        env: Task,
        stem: &str,
        fast: bool,
        pairs: Option<(usize, usize)>,
        seed: u64,
    ) -> Result<PreferenceDataset, TrainerError> {
        let images = self.images;
        self.data_file(stem, || {
            if let Task::Mnist(task) = env {
                let mut c = if fast {
                    GridworldDataConfig::fast(task)
                } else {
                    GridworldDataConfig::paper(task)
                };
                if let Some((t, v)) = pairs {
                    (c.train_pairs, c.validation_pairs) = (t, v);
                }
                recipes::gridworld(&c, images, seed)
            } else {
                let mut c = if fast {
                    CartPoleDataConfig::fast()
                } else {
                    CartPoleDataConfig::paper()
                };
                if let Some((t, v)) = pairs {
                    (c.train_pairs, c.validation_pairs) = (t, v);
                }
                recipes::cartpole(&c, seed)
            }
        })
    }

    /// `data/<stem>.safetensors`, written by `make` unless it exists. An MNIST file from
    /// before datasets carried each image's digit is made again (the recipes are seeded, so
    /// only the classes are new).
    fn data_file(
        &self,
        stem: &str,
        make: impl FnOnce() -> Result<PreferenceDataset, TrainerError>,
    ) -> Result<PreferenceDataset, TrainerError> {
        let path = self.out.join("data").join(format!("{stem}.safetensors"));
        if path.exists() {
            let d = read_dataset(&path)?;
            if d.observation_classes.is_some() || !d.meta.environment.starts_with("mnist") {
                return Ok(d);
            }
        }
        std::fs::create_dir_all(self.out.join("data")).map_err(io(&self.out))?;
        write_dataset(&path, &make()?)?;
        Ok(read_dataset(&path)?)
    }

    fn model_config(
        &self,
        dataset: &PreferenceDataset,
        kind: Kind,
    ) -> Result<(ModelConfig, TrainConfig), TrainerError> {
        let env = dataset.meta.environment.as_str();
        let p = preset_values(env, self.sizes.train_preset, kind.model_kind());
        let mut model = default_model(dataset, kind.model_kind(), &p)?;
        if let ModelConfig::Ddt(tree) = &mut model {
            tree.leaves = match kind {
                Kind::Crl => p.leaves.as_classes(),
                _ => p.leaves.as_interpolation(),
            };
        }
        let mut train = default_train(&p);
        train.epochs = self.sizes.epochs.unwrap_or(p.epochs);
        Ok((model, train))
    }

    fn trained(&mut self, env: Task, kind: Kind) -> Result<TrainedCell, TrainerError> {
        self.trained_with_seed(env, kind, 0)
    }

    /// A model trained with initialisation and batch-order seed `seed` (same data).
    fn trained_with_seed(
        &mut self,
        env: Task,
        kind: Kind,
        seed: u64,
    ) -> Result<TrainedCell, TrainerError> {
        self.trained_on(env, 0, kind, seed)
    }

    /// A model trained on `env`'s dataset with data seed `data_seed`, with initialisation and
    /// batch-order seed `seed`.
    fn trained_on(
        &mut self,
        env: Task,
        data_seed: u64,
        kind: Kind,
        seed: u64,
    ) -> Result<TrainedCell, TrainerError> {
        let stem = data_stem(env, data_seed);
        let name = if seed == 0 {
            format!("train__{stem}__{kind}")
        } else {
            format!("train__{stem}__{kind}__seed{seed}")
        };
        self.cell(&name.clone(), |run| {
            let dataset = run.dataset_with_seed(env, data_seed)?;
            let (model, mut config) = run.model_config(&dataset, kind)?;
            config.seed = seed;
            run.train_model(&name, env, &dataset, &model, &config, None)
        })
    }

    /// Trains `model` on `dataset` into `runs/<name>` (resuming its checkpoint), with its
    /// figures in `figures/<name>`; a distilled model names its teacher in its metadata and
    /// may regress per-state targets (`distilled`: (teacher, targets)).
    fn train_model(
        &self,
        name: &str,
        env: Task,
        dataset: &PreferenceDataset,
        model: &ModelConfig,
        config: &TrainConfig,
        distilled: Option<(&str, Option<&[f32]>)>,
    ) -> Result<TrainedCell, TrainerError> {
        let mut metadata = serde_json::Map::new();
        let run = RunDir::new(self.out.join("runs").join(name));
        let dir = run.path();
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let checkpoint = run.checkpoint();
        let mut request = TrainRequest::new(dataset, model, config);
        request.checkpoint = Some(checkpoint.clone());
        request.resume = Checkpoint::read(&checkpoint).ok();
        if let Some((teacher, targets)) = distilled {
            metadata.insert("distilled_from".into(), teacher.into());
            request.state_targets = targets;
        }
        metadata.insert("environment".into(), env.name().into());
        metadata.insert("reproduce".into(), name.into());
        request.metadata = metadata.clone();
        // A resumed run's cell counts the epochs of earlier invocations too.
        let earlier: f64 = request
            .resume
            .as_ref()
            .map_or(0.0, |c| c.history.iter().map(|m| m.seconds).sum());
        let t0 = Instant::now();
        let out = train(request, &mut Silent as &mut dyn Progress)?;
        write_metrics(dir, &out.history)?;
        let output = BestModelOutput {
            dir,
            figures: &self.out.join("figures").join(name),
            metadata,
            metrics: best_metrics(&out, t0.elapsed().as_secs_f64()),
        };
        let (_, model_file) = write_best_model(&out, dataset, output)?;
        let best = &out.history[out.best_epoch - 1];
        Ok(TrainedCell {
            accuracy_soft: best.accuracy_soft,
            accuracy_argmax: best.accuracy_argmax,
            history: out.history.clone(),
            model_file: model_file
                .strip_prefix(&self.out)
                .map_or(model_file.clone(), Path::to_path_buf),
            seconds: earlier + t0.elapsed().as_secs_f64(),
        })
    }

    fn scorer(&self, cell: &TrainedCell) -> Result<Box<dyn StateRewards>, TrainerError> {
        // An absolute path (cells of older reports) is kept as it is by `join`.
        Ok(ddt_learn::snapshot::load_scorer(
            &self.out.join(&cell.model_file),
        )?)
    }

    fn gridworld(&mut self, env: Task, kind: Kind) -> Result<GridworldScores, TrainerError> {
        let trained = self.trained(env, kind)?;
        self.cell(&format!("gridworld__{env}__{kind}"), |run| {
            run.gridworld_scores(env, run.scorer(&trained)?.as_ref())
        })
    }

    /// The paper's RL score of `model` on `env`'s grids (the same grids for every model).
    fn gridworld_scores(
        &self,
        env: Task,
        model: &dyn StateRewards,
    ) -> Result<GridworldScores, TrainerError> {
        let Task::Mnist(task) = env else {
            return Err(TrainerError::parameter(
                "gridworld",
                "an MNIST gridworld",
                env,
            ));
        };
        let config = GridworldRlConfig {
            size: task.grid_size(),
            digits: task.digits(),
            grids: self.sizes.grids,
            seed: 1,
        };
        gridworld_scores(
            model,
            self.images,
            &self.images.split(0).validation,
            &config,
        )
    }

    /// The seed-0 CartPole tree with every cart-position weight negated: the mirror image of
    /// its tilt, with the same validation accuracy to within the data's asymmetry.
    fn mirrored_tree(&mut self) -> Result<TrainedCell, TrainerError> {
        let base = self.trained(Task::CartPole, Kind::Crl)?;
        self.cell("train__cartpole__crl-mirrored", |run| {
            let t0 = Instant::now();
            let source = run.out.join(&base.model_file);
            let tree = ddt_core::io::read_tree_file(&source)?;
            let mut spec: serde_json::Value = serde_json::from_str(&tree.to_json())
                .map_err(|e| TrainerError::input("tree JSON", "valid JSON", e))?;
            for node in spec["nodes"].as_array_mut().into_iter().flatten() {
                let w = &mut node["weights"][0];
                *w = serde_json::json!(-w.as_f64().unwrap_or(0.0));
            }
            let mirrored = RewardTree::from_json(&spec.to_string())
                .map_err(|e| TrainerError::input("mirrored tree", "a valid tree", e))?;
            let relative = PathBuf::from("runs/train__cartpole__crl/tree-mirrored.json");
            let path = run.out.join(&relative);
            ddt_core::io::write_tree_file(&path, &mirrored)?;
            let dataset = run.dataset(Task::CartPole)?;
            let scores = evaluate_rewards(
                &mirrored,
                &dataset,
                &dataset.pair_indices(Split::Validation),
                &model_features(&dataset),
            )?;
            Ok(TrainedCell {
                accuracy_soft: scores.soft.accuracy,
                accuracy_argmax: scores.argmax.map(|a| a.accuracy),
                history: Vec::new(),
                model_file: relative,
                seconds: t0.elapsed().as_secs_f64(),
            })
        })
    }

    /// PPO's settings at this scale (the paper's, with smaller rollouts below one rollout).
    fn ppo_config(&self) -> PpoConfig {
        let mut config = PpoConfig {
            total_steps: self.sizes.ppo_steps,
            ..PpoConfig::default()
        };
        if self.sizes.ppo_steps < config.n_envs * config.n_steps {
            (
                config.n_envs,
                config.n_steps,
                config.batch_size,
                config.epochs,
            ) = (4, 512, 512, 4);
        }
        config
    }

    fn ppo(
        &mut self,
        reward: PpoReward,
        start: StartDistribution,
    ) -> Result<PpoCell, TrainerError> {
        let trained = match reward {
            PpoReward::Truth => None,
            PpoReward::Mirrored => Some(self.mirrored_tree()?),
            PpoReward::Learned { kind, .. } => Some(self.trained(Task::CartPole, kind)?),
        };
        let (kind, reward_name) = reward.names();
        let argmax = matches!(reward, PpoReward::Learned { argmax: true, .. });
        let s = if start == StartDistribution::InDistribution {
            "in"
        } else {
            "out"
        };
        self.cell(&format!("ppo__{kind}__{reward_name}__{s}"), |run| {
            let scorer = trained.as_ref().map(|t| run.scorer(t)).transpose()?;
            let source = match &scorer {
                None => RewardSource::GroundTruth,
                Some(m) => RewardSource::Learned {
                    model: m.as_ref(),
                    argmax,
                },
            };
            let t0 = Instant::now();
            let seeds: Vec<u64> = (0..run.sizes.ppo_seeds).collect();
            let done = run_seeds(
                &run.ppo_config(),
                &seeds,
                start,
                &source,
                run.sizes.episodes,
                threads(),
                &|_| {},
            )?;
            let all: Vec<f64> = done
                .iter()
                .flat_map(|r| r.returns.iter().copied())
                .collect();
            let curves = done.into_iter().map(|r| r.policy.curve).collect();
            Ok(PpoCell {
                stats: ReturnStats::of(&all),
                curves,
                seconds: t0.elapsed().as_secs_f64(),
            })
        })
    }
}

/// Validation accuracy per epoch, soft and (for trees) argmax, in percent.
fn accuracy_series(history: &[EpochMetrics]) -> [Series<'static>; 2] {
    [
        Series {
            name: "soft",
            points: history
                .iter()
                .map(|m| (m.epoch as f64, 100.0 * m.accuracy_soft))
                .collect(),
        },
        Series {
            name: "argmax",
            points: history
                .iter()
                .filter_map(|m| m.accuracy_argmax.map(|a| (m.epoch as f64, 100.0 * a)))
                .collect(),
        },
    ]
}

fn pct(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{:.2}", 100.0 * v))
}

/// Runs every cell of the reproduction at `scale` into `out` and writes `out/report.md`;
/// `log` gets one line per cell. Returns the report's path.
pub fn reproduce(
    scale: Scale,
    experiments: Experiments,
    out: &Path,
    images: &DigitImages,
    log: &mut dyn FnMut(&str),
) -> Result<PathBuf, TrainerError> {
    ensure_scale(out, scale)?;
    let t0 = Instant::now();
    let mut run = Run {
        out: out.to_path_buf(),
        seen: Default::default(),
        images,
        sizes: sizes(scale),
        log,
        timings: Vec::new(),
    };
    let mut md = format!("# Reproduction of Kalra & Brown (RLC 2024), scale `{scale:?}`\n\nWritten by `ddt-train reproduce`. Each number is ours beside the paper's (in parentheses). Cells are in `cells/`, trained models in `runs/`, figures in `figures/`, curves in `curves/` (PNG and SVG).\n\n");

    let mut ppo_curves = Vec::new();
    if experiments.cartpole() {
        ppo_curves = cartpole_table(&mut run, &mut md)?;
        datasets_study(&mut run, &mut md)?;
        edge_study(&mut run, &mut md)?;
        cartpole_distill_study(&mut run, &mut md)?;
    }
    let mut curve_files = Vec::new();
    if experiments.mnist() {
        let (acc_rows, files) = mnist_rl_table(&mut run, &mut md, out)?;
        curve_files = files;
        crl_reference_study(&mut run, &mut md)?;
        mnist_accuracy_table(&acc_rows, &mut md);
        unseen_pairs_table(&mut run, &mut md)?;
        mnist_distill_study(&mut run, &mut md)?;
        appendix_study(&mut run, &mut md)?;
    }
    figures_section(
        &mut run,
        &mut md,
        out,
        experiments,
        &ppo_curves,
        &curve_files,
    )?;
    timings_section(&run, &mut md);
    md.push_str(&format!("\nTotal wall time of this invocation: {:.1} s (cells done earlier are loaded, not rerun).\n", t0.elapsed().as_secs_f64()));
    let report = out.join("report.md");
    write_text(&report, &md)?;
    Ok(report)
}

/// A named learning curve: (environment steps, return) points.
type NamedCurve = (String, Vec<(f64, f64)>);

/// The CartPole RL table (the paper's Table 1); returns each column's PPO curve (seed 0).
fn cartpole_table(run: &mut Run<'_>, md: &mut String) -> Result<Vec<NamedCurve>, TrainerError> {
    let mut ppo_curves = Vec::new();
    let starts = [
        (
            StartDistribution::InDistribution,
            "In-distribution",
            paper::CARTPOLE_IN_DISTRIBUTION,
        ),
        (
            StartDistribution::OutOfDistribution,
            "Out-of-distribution",
            paper::CARTPOLE_OUT_OF_DISTRIBUTION,
        ),
    ];
    md.push_str(&format!("## CartPole: RL return under the true reward (max 200; PPO {} steps, {} seeds x {} episodes)\n\n| start | | CRL soft | CRL argmax | Neural network | Ground truth |\n|---|---|---|---|---|---|\n", run.sizes.ppo_steps, run.sizes.ppo_seeds, run.sizes.episodes));
    for (start, label, paper) in starts {
        let cells = [
            run.ppo(
                PpoReward::Learned {
                    kind: Kind::Crl,
                    argmax: false,
                },
                start,
            )?,
            run.ppo(
                PpoReward::Learned {
                    kind: Kind::Crl,
                    argmax: true,
                },
                start,
            )?,
            run.ppo(
                PpoReward::Learned {
                    kind: Kind::Mlp,
                    argmax: false,
                },
                start,
            )?,
            run.ppo(PpoReward::Truth, start)?,
        ];
        let mean: Vec<String> = cells
            .iter()
            .zip(paper)
            .map(|(c, p)| format!("{:.1} ({})", c.stats.mean, p.0))
            .collect();
        let std_iqm: Vec<String> = cells
            .iter()
            .zip(paper)
            .map(|(c, p)| {
                format!(
                    "{:.1} / {:.1} ({} / {})",
                    c.stats.std, c.stats.iqm, p.1, p.2
                )
            })
            .collect();
        md.push_str(&format!(
            "| {label} | mean (paper) | {} |\n| | std / IQM (paper) | {} |\n",
            mean.join(" | "),
            std_iqm.join(" | ")
        ));
        for (c, name) in cells
            .iter()
            .zip(["CRL soft", "CRL argmax", "NN", "ground truth"])
        {
            if let Some(curve) = c.curves.first() {
                ppo_curves.push((
                    format!(
                        "{name} ({})",
                        if start == StartDistribution::InDistribution {
                            "in"
                        } else {
                            "out"
                        }
                    ),
                    curve
                        .iter()
                        .map(|&(s, r)| (s as f64, r))
                        .collect::<Vec<_>>(),
                ));
            }
        }
    }
    md.push_str("\nThe CartPole tree's explanation (routing decided by pole angle, no boundary on cart position): [figures/train__cartpole__crl/tree.svg](figures/train__cartpole__crl/tree.svg), numerically in [routing-variation.txt](figures/train__cartpole__crl/routing-variation.txt).\n\n");
    Ok(ppo_curves)
}

/// Validation accuracy of a task's models: CRL soft and argmax, IL soft and argmax, CNN.
type AccuracyRow = (Task, [Option<f64>; 5]);

/// The MNIST gridworld RL table; returns each task's validation accuracies (for the accuracy
/// table) and the accuracy curves it wrote.
fn mnist_rl_table(
    run: &mut Run<'_>,
    md: &mut String,
    out: &Path,
) -> Result<(Vec<AccuracyRow>, Vec<String>), TrainerError> {
    let mut curve_files = Vec::new();
    md.push_str(&format!("## MNIST gridworlds: RL return as % of optimal ({} random grids of held-out digits)\n\n| task | CRL soft | CRL argmax | IL soft | IL argmax | CNN | random |\n|---|---|---|---|---|---|---|\n", run.sizes.grids));
    let mut acc_rows = Vec::new();
    let mut cnn_epochs = Vec::new();
    for (task, paper) in paper::MNIST_RL {
        let env = Task::Mnist(task);
        let (crl, il, cnn) = (
            run.gridworld(env, Kind::Crl)?,
            run.gridworld(env, Kind::Il)?,
            run.gridworld(env, Kind::Cnn)?,
        );
        let ours = [
            Some(crl.soft),
            crl.argmax,
            Some(il.soft),
            il.argmax,
            Some(cnn.soft),
            Some(il.random),
        ];
        let cells: Vec<String> = ours
            .iter()
            .zip(paper)
            .map(|(o, p)| beside_paper(*o, p))
            .collect();
        md.push_str(&format!("| {env} | {} |\n", cells.join(" | ")));
        let (t_crl, t_il, t_cnn) = (
            run.trained(env, Kind::Crl)?,
            run.trained(env, Kind::Il)?,
            run.trained(env, Kind::Cnn)?,
        );
        cnn_epochs.push(format!("{env} {}", t_cnn.history.len()));
        acc_rows.push((
            env,
            [
                Some(t_crl.accuracy_soft),
                t_crl.accuracy_argmax,
                Some(t_il.accuracy_soft),
                t_il.accuracy_argmax,
                Some(t_cnn.accuracy_soft),
            ],
        ));
        for (kind, t) in [(Kind::Crl, &t_crl), (Kind::Il, &t_il), (Kind::Cnn, &t_cnn)] {
            let series = accuracy_series(&t.history);
            let file = format!("curves/{env}__{kind}");
            write_chart(
                out,
                &file,
                &format!("{env} {kind}: validation preference accuracy"),
                "epoch",
                "accuracy (%)",
                &series,
            )?;
            curve_files.push(format!("{file}.png"));
        }
    }
    md.push_str("\nThe random policy's score is computed the same way (mean_s V^rand / mean_s V*), and under that definition it cannot be near the paper's 7.38-7.9%: moving at random, each direction is taken with probability (0.8 + 0.1 + 0.1) / 4 = 1/4, so the transition matrix is symmetric and mean_s V^rand = mean(r) / (1 - gamma) exactly, while V* <= max(r) / (1 - gamma). The score is therefore at least mean(r) / max(r), 50% in expectation for digits drawn uniformly (`trainer/src/rl/value_iteration.rs` tests both). The paper's random baseline must be defined otherwise.\n\nThe CRL trees are trained exactly as the IL trees (same pairs and settings, R = the task's digits); only the leaves differ. The reference trained its CRL trees on 1,000 pairs with Adam lr 0.5 and weight decay 0.09 (0-3) and never zeroed their gradients, a bug this project does not copy; the section after this table trains them with those settings. At depth 1 (0/1) CRL with R = (0, 1) and IL on (0, 1) have the same soft reward (the argmax reward only rounds each leaf to 0 or 1), so those two columns agree.\n\nThe CNN baselines train as the reference trained them, for up to 100 epochs at Adam lr 1e-4 and weight decay 1e-3 (on the hand-derived CNN gradient, `shared/learn/src/baselines/cnn.rs`), stopping early when the validation loss has not improved for the task's patience (5 epochs), on the fixed training pairs; the reference's epochs each drew 150,000 fresh pairs, many times the distinct pairs ours see (see their curves).");
    md.push_str(&format!(" Epochs the CNN cells of this report ran: {} (a cell finished under an earlier preset is kept until its cell file is deleted; the rerun resumes from the run's checkpoint).\n\n", cnn_epochs.join(", ")));
    Ok((acc_rows, curve_files))
}

/// "ours (paper's)" for a table cell: our fraction as a percentage, the paper's percentage or
/// "—" where it reports none.
fn beside_paper(ours: Option<f64>, paper: Option<f64>) -> String {
    format!(
        "{} ({})",
        pct(ours),
        paper.map_or("—".into(), |p| format!("{p}"))
    )
}

/// The MNIST validation accuracy table.
fn mnist_accuracy_table(acc_rows: &[AccuracyRow], md: &mut String) {
    md.push_str("## MNIST: validation preference accuracy (%)\n\nOn each task's validation pairs, which also picked each model's best epoch (the paper's protocol); the paper's numbers are on its 25,000 held-out pairs. The next table scores the same models on pairs nothing chose.\n\n| task | CRL soft | CRL argmax | IL soft | IL argmax | CNN |\n|---|---|---|---|---|---|\n");
    for ((env, ours), (_, paper)) in acc_rows.iter().zip(paper::MNIST_ACCURACY) {
        let cells: Vec<String> = ours
            .iter()
            .zip(paper)
            .map(|(o, p)| beside_paper(*o, p))
            .collect();
        md.push_str(&format!("| {env} | {} |\n", cells.join(" | ")));
    }
}

/// The figures section: training and PPO curves, links to every tree's explanation.
fn figures_section(
    run: &mut Run<'_>,
    md: &mut String,
    out: &Path,
    experiments: Experiments,
    ppo_curves: &[NamedCurve],
    curve_files: &[String],
) -> Result<(), TrainerError> {
    md.push_str(
        "\n## Figures\n\nEvery curve is written as PNG (shown here) and SVG beside it.\n\n",
    );
    if experiments.cartpole() {
        let cartpole = run.trained(Task::CartPole, Kind::Crl)?;
        write_chart(
            out,
            "curves/cartpole__crl",
            "cartpole crl: validation preference accuracy",
            "epoch",
            "accuracy (%)",
            &accuracy_series(&cartpole.history),
        )?;
        let series: Vec<Series<'_>> = ppo_curves
            .iter()
            .map(|(n, p)| Series {
                name: n,
                points: p.clone(),
            })
            .collect();
        write_chart(
            out,
            "curves/ppo",
            "PPO on CartPole (seed 0): true return per rollout",
            "environment steps",
            "return",
            &series,
        )?;
        md.push_str(
            "![PPO curves](curves/ppo.png)\n\n![CartPole tree curve](curves/cartpole__crl.png)\n\n",
        );
    }
    for f in curve_files {
        md.push_str(&format!("![{f}]({f})\n"));
    }
    md.push_str("\nTree explanations (SVG with every node's heatmap or routing map, PNG heatmaps, traces, leaf usage):\n\n");
    for env in Task::ALL {
        for kind in [Kind::Crl, Kind::Il] {
            let dir = format!("figures/train__{env}__{kind}");
            if out.join(&dir).join("tree.svg").exists() {
                md.push_str(&format!(
                    "- {env} {kind}: [{dir}/tree.svg]({dir}/tree.svg)\n"
                ));
            }
        }
    }
    Ok(())
}

/// The compute time of every cell.
fn timings_section(run: &Run<'_>, md: &mut String) {
    md.push_str("\n## Compute time per cell\n\nAs measured when each cell ran (a cell loaded from an earlier run keeps the time it took then; a training resumed from its checkpoint counts the epochs of every invocation), on the machine that ran it. Cells under 1 s are left out.\n\n| cell | seconds |\n|---|---|\n");
    let mut total = 0.0;
    for (name, seconds) in &run.timings {
        total += seconds;
        if *seconds >= 1.0 {
            md.push_str(&format!("| {} | {seconds:.1} |\n", code_span(name)));
        }
    }
    md.push_str(&format!(
        "| all cells | {total:.1} ({:.1} min) |\n",
        total / 60.0
    ));
}

/// A chart as `<stem>.svg` and `<stem>.png` under `out`.
fn write_chart(
    out: &Path,
    stem: &str,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<(), TrainerError> {
    write_text(
        &out.join(format!("{stem}.svg")),
        &line_chart(title, x_label, y_label, series)?,
    )?;
    let png = out.join(format!("{stem}.png"));
    ddt_core::io::write_atomic(&png, &line_chart_png(title, x_label, y_label, series)?)
        .map_err(TrainerError::io(&png))
}

fn write_text(path: &Path, text: &str) -> Result<(), TrainerError> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(io(d))?;
    }
    ddt_core::io::write_atomic(path, text.as_bytes()).map_err(io(path))
}
