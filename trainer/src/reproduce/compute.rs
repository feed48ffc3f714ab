//! What each cell computes: datasets, trained models (resuming their checkpoints), the MNIST
//! RL scores, the mirrored CartPole tree and PPO.

use std::path::{Path, PathBuf};
use std::time::Instant;

use ddt_core::RewardTree;
use ddt_learn::checkpoint::Checkpoint;
use ddt_learn::config::ModelConfig;
use ddt_learn::dataset::file::{read_dataset, write_dataset};
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::metrics::{Progress, Silent};
use ddt_learn::pairs::{evaluate_rewards, StateRewards};
use ddt_learn::parallel::threads;
use ddt_learn::presets::{default_model, default_train, preset_values};
use ddt_learn::run_dir::RunDir;
use ddt_learn::train_config::{model_features, TrainConfig};

use crate::env::cartpole::StartDistribution;
use crate::error::TrainerError;
use crate::recipes::{self, CartPoleDataConfig, GridworldDataConfig};
use crate::rl::gridworld_score::{gridworld_scores, GridworldRlConfig, GridworldScores};
use crate::rl::ppo::{run_seeds, PpoConfig, ReturnStats, RewardSource};
use crate::run::files::{best_metrics, write_best_model, write_metrics, BestModelOutput};
use crate::train::{train, TrainRequest};

use super::cells::{data_stem, io, Kind, PpoCell, PpoReward, Run, Task, TrainedCell};

impl Run<'_> {
    pub(super) fn dataset(&mut self, env: Task) -> Result<PreferenceDataset, TrainerError> {
        self.dataset_with_seed(env, 0)
    }

    /// `env`'s dataset drawn with data seed `seed` (0: the tables' dataset).
    pub(super) fn dataset_with_seed(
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
    pub(super) fn dataset_file(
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
    pub(super) fn data_file(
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

    pub(super) fn model_config(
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

    pub(super) fn trained(&mut self, env: Task, kind: Kind) -> Result<TrainedCell, TrainerError> {
        self.trained_with_seed(env, kind, 0)
    }

    /// A model trained with initialisation and batch-order seed `seed` (same data).
    pub(super) fn trained_with_seed(
        &mut self,
        env: Task,
        kind: Kind,
        seed: u64,
    ) -> Result<TrainedCell, TrainerError> {
        self.trained_on(env, 0, kind, seed)
    }

    /// A model trained on `env`'s dataset with data seed `data_seed`, with initialisation and
    /// batch-order seed `seed`.
    pub(super) fn trained_on(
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
    pub(super) fn train_model(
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

    pub(super) fn scorer(&self, cell: &TrainedCell) -> Result<Box<dyn StateRewards>, TrainerError> {
        // An absolute path (cells of older reports) is kept as it is by `join`.
        Ok(ddt_learn::snapshot::load_scorer(
            &self.out.join(&cell.model_file),
        )?)
    }

    pub(super) fn gridworld(
        &mut self,
        env: Task,
        kind: Kind,
    ) -> Result<GridworldScores, TrainerError> {
        let trained = self.trained(env, kind)?;
        self.cell(&format!("gridworld__{env}__{kind}"), |run| {
            run.gridworld_scores(env, run.scorer(&trained)?.as_ref())
        })
    }

    /// The paper's RL score of `model` on `env`'s grids (the same grids for every model).
    pub(super) fn gridworld_scores(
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
    pub(super) fn mirrored_tree(&mut self) -> Result<TrainedCell, TrainerError> {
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
    pub(super) fn ppo_config(&self) -> PpoConfig {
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

    pub(super) fn ppo(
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
