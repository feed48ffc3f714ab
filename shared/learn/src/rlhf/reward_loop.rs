//! [`RewardLoop`]: the round logic of learning a reward tree from a teacher's answers about an
//! agent's own behaviour, driven by a caller who owns the agent (the command line's PPO, Python's
//! Stable-Baselines3). A round: [`RewardLoop::propose`] cuts the agent's recent episodes into
//! clips, draws candidate pairs and chooses the queries; a teacher answers them
//! ([`RewardLoop::simulate`] for B-Pref's teachers, or a person's answers file);
//! [`RewardLoop::add`] appends the answers to the growing dataset; [`RewardLoop::retrain`]
//! trains the tree (and the ensemble, for disagreement queries) from their previous weights.
//!
//! Every random draw of a round comes from a generator forked from the seed by the round's
//! number, so a loop restored from its [`LoopState`] and its dataset continues exactly as an
//! uninterrupted one.

use serde::{Deserialize, Serialize};

use crate::config::ModelConfig;
use crate::dataset::PreferenceDataset;
use crate::error::LearnError;
use crate::learner::{Learner, NativeLearner};
use crate::pairs::StateRewards;
use crate::parallel::{map_on_threads, threads};
use crate::rlhf::clips::{ClipSet, Episode};
use crate::rlhf::labels::{append_answers, concatenated, empty_like};
use crate::rlhf::retrain::{bootstrap, can_train, train_from};
use crate::rlhf::select::{choose_queries, QueryRule};
use crate::rlhf::teacher::{return_scale, Answer, Teacher};
use crate::rng::Rng;
use crate::session::TrainSession;
use crate::snapshot::Snapshot;
use crate::train_config::{model_features, TrainConfig};

/// The version of [`LoopState`] files.
pub const LOOP_STATE_VERSION: u32 = 1;

/// How a loop asks and learns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopConfig {
    /// States per clip.
    pub clip_len: usize,
    /// Queries per round.
    pub per_round: usize,
    /// Candidate pairs drawn per query (B-Pref's `large_batch`, 10): the uncertain and
    /// disagreement rules choose among them.
    pub candidates_per_query: usize,
    /// How queries are chosen.
    pub query: QueryRule,
    /// Trees in the disagreement ensemble (B-Pref: 3).
    pub ensemble: usize,
    /// Retrain each tree from its previous weights (otherwise from a fresh initialisation).
    pub warm_start: bool,
    /// Training pairs a retraining passes over at most, after the first training (which runs
    /// the settings' epochs): its epochs are `ceil(retrain_pairs / training pairs)`, at least 1
    /// and at most the settings'; `None`: the settings' epochs every time. A warm start needs a
    /// few passes, not a fresh run's; early stopping still keeps the best epoch.
    #[serde(default)]
    pub retrain_pairs: Option<usize>,
    /// Seed of every draw.
    pub seed: u64,
}

impl LoopConfig {
    /// Checks the settings; the error names the wrong one.
    pub fn check(&self) -> Result<(), LearnError> {
        if self.clip_len == 0 {
            return Err(LearnError::config("clip length", ">= 1 state", 0));
        }
        if self.per_round == 0 {
            return Err(LearnError::config("labels per round", ">= 1", 0));
        }
        if self.candidates_per_query == 0 {
            return Err(LearnError::config("candidates per query", ">= 1", 0));
        }
        if self.query == QueryRule::Disagreement && self.ensemble < 2 {
            return Err(LearnError::config(
                "ensemble size",
                ">= 2 trees for disagreement queries",
                self.ensemble,
            ));
        }
        Ok(())
    }
}

/// Everything a loop keeps between rounds but its dataset (which is a dataset file of its own).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopState {
    /// [`LOOP_STATE_VERSION`].
    pub version: u32,
    /// The settings.
    pub config: LoopConfig,
    /// The tree's model.
    pub model: ModelConfig,
    /// Its training settings.
    pub train: TrainConfig,
    /// The tree the agent's reward comes from.
    pub tree: Snapshot,
    /// The ensemble (empty unless the queries are chosen by disagreement).
    pub ensemble: Vec<Snapshot>,
    /// Answers the loop added (the pool's pairs not counted).
    pub answered: usize,
    /// Calls of [`RewardLoop::retrain`] (the first, on the pool, included).
    pub trainings: usize,
    /// Of those, the ones that trained (a dataset without a validation pair yet does not).
    pub trained: usize,
}

/// A round's queries, as a label pool, with what a simulated teacher reads.
#[derive(Debug, Clone, PartialEq)]
pub struct Proposal {
    /// The chosen pairs and their clips (unanswered).
    pub pool: PreferenceDataset,
    /// Per snippet of the pool: its clip's per-step true rewards.
    pub step_rewards: Vec<Vec<f32>>,
    /// The return scale of the teachers' thresholds.
    pub margin: f64,
    /// Clips and candidate pairs the queries were chosen from.
    pub clips: usize,
    /// See above.
    pub candidates: usize,
}

/// How a retraining went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Retrained {
    /// Epochs run (the tree's), 0 when the dataset could not train yet.
    pub epochs: usize,
    /// The best epoch.
    pub best_epoch: usize,
    /// The best epoch's soft validation accuracy (none without a training).
    pub validation_accuracy: Option<f64>,
}

/// A loop in progress.
pub struct RewardLoop {
    state: LoopState,
    /// The labels the loop started from (may have no pairs).
    pool: PreferenceDataset,
    /// The loop's own answers, a dataset file of their own.
    labels: PreferenceDataset,
}

impl RewardLoop {
    /// A loop starting from `pool` (the initial labels, or an empty dataset of the agent's
    /// observation shape), its tree and ensemble freshly initialised.
    pub fn new(
        config: LoopConfig,
        model: ModelConfig,
        train: TrainConfig,
        pool: PreferenceDataset,
    ) -> Result<Self, LearnError> {
        config.check()?;
        train.check()?;
        let init = |seed: u64| -> Result<Snapshot, LearnError> {
            let c = TrainConfig {
                seed,
                ..train.clone()
            };
            let learner = NativeLearner::init(
                &model,
                c.gradient,
                &mut TrainSession::<NativeLearner>::init_rng(&c),
            )?
            .ok_or_else(|| {
                LearnError::config(
                    "gradient",
                    "a hand-derived one (the loop trains without burn)",
                    "autodiff",
                )
            })?;
            Ok(learner.snapshot())
        };
        let members = if config.query == QueryRule::Disagreement {
            config.ensemble
        } else {
            0
        };
        let state = LoopState {
            version: LOOP_STATE_VERSION,
            tree: init(train.seed)?,
            ensemble: (0..members)
                .map(|m| init(member_seed(train.seed, m, 0)))
                .collect::<Result<_, _>>()?,
            config,
            model,
            train,
            answered: 0,
            trainings: 0,
            trained: 0,
        };
        let mut labels = empty_like(pool.meta.clone(), pool.observations.row_len());
        labels.meta.source = "RLHF loop: answers about clips of the agent's episodes".into();
        Ok(Self {
            state,
            pool,
            labels,
        })
    }

    /// A loop restored from `state`, its `pool` and its `labels`; refuses another version,
    /// settings other than `expected`'s, or labels other than the state's count.
    pub fn restore(
        state: LoopState,
        pool: PreferenceDataset,
        labels: PreferenceDataset,
        expected: &LoopConfig,
    ) -> Result<Self, LearnError> {
        if state.version != LOOP_STATE_VERSION {
            return Err(LearnError::config(
                "loop state version",
                LOOP_STATE_VERSION.to_string(),
                state.version,
            ));
        }
        if &state.config != expected {
            return Err(LearnError::config(
                "resume: loop settings",
                format!("the run's ({:?})", state.config),
                format!("{expected:?}"),
            ));
        }
        if labels.pairs.len() != state.answered {
            return Err(LearnError::config(
                "resume: the loop's labels",
                format!("{} answers (the state's)", state.answered),
                labels.pairs.len(),
            ));
        }
        Ok(Self {
            state,
            pool,
            labels,
        })
    }

    /// What to save between rounds (with [`Self::labels`]).
    pub fn state(&self) -> &LoopState {
        &self.state
    }

    /// The loop's answers so far, a dataset of their own.
    pub fn labels(&self) -> &PreferenceDataset {
        &self.labels
    }

    /// What the trees train on: the pool, then the loop's answers.
    pub fn training_data(&self) -> Result<PreferenceDataset, LearnError> {
        if self.labels.pairs.is_empty() {
            return Ok(self.pool.clone());
        }
        if self.pool.pairs.is_empty() {
            return Ok(self.labels.clone());
        }
        concatenated(&self.pool, &self.labels)
    }

    /// The current tree as a reward model.
    pub fn reward(&self) -> Result<Box<dyn StateRewards>, LearnError> {
        self.state.tree.scorer()
    }

    /// The current tree exported with `metadata`.
    pub fn tree(
        &self,
        metadata: serde_json::Map<String, serde_json::Value>,
    ) -> Result<Option<ddt_core::RewardTree>, LearnError> {
        self.state.tree.tree(metadata)
    }

    fn round_rng(&self, stream: u64) -> Rng {
        Rng::new(self.state.config.seed)
            .fork(self.state.trainings as u64)
            .fork(stream)
    }

    /// This round's `count` queries about `episodes` (each `episode_len` steps long in the
    /// environment's terms, for the return scale); `count` is usually the settings'
    /// `per_round` (less to land on a budget).
    pub fn propose(
        &self,
        episodes: &[Episode],
        episode_len: usize,
        count: usize,
    ) -> Result<Proposal, LearnError> {
        if count == 0 {
            return Err(LearnError::config("labels this round", ">= 1", 0));
        }
        let c = &LoopConfig {
            per_round: count,
            ..self.state.config.clone()
        };
        let row_len = self.pool.observations.row_len();
        let clips = ClipSet::cut(episodes, row_len, c.clip_len)?;
        let mut rng = self.round_rng(1);
        let wanted = c.per_round.saturating_mul(c.candidates_per_query);
        let candidates = clips.candidate_pairs(wanted, c.per_round, &mut rng)?;
        let mut meta = self.pool.meta.clone();
        meta.labeler = "unanswered".into();
        meta.source = format!("RLHF loop, queries after training {}", self.state.trainings);
        let (pool, _) = clips.pool(&candidates, meta.clone())?;
        let features = model_features(&self.pool);
        let tree = self.state.tree.scorer()?;
        let members = self
            .state
            .ensemble
            .iter()
            .map(Snapshot::scorer)
            .collect::<Result<Vec<_>, _>>()?;
        let members: Vec<&dyn StateRewards> = members.iter().map(|m| m.as_ref()).collect();
        let chosen = choose_queries(
            c.query,
            &pool,
            c.per_round,
            Some(tree.as_ref()),
            &members,
            &features,
            &mut rng,
        )?;
        let picked: Vec<(usize, usize)> = chosen.iter().map(|&i| candidates[i]).collect();
        let (pool, clip_of) = clips.pool(&picked, meta)?;
        let returns: Vec<f64> = episodes
            .iter()
            .map(|e| e.rewards.iter().map(|&r| f64::from(r)).sum())
            .collect();
        Ok(Proposal {
            step_rewards: clip_of
                .iter()
                .map(|&k| clips.rewards_of(k).to_vec())
                .collect(),
            margin: return_scale(&returns, episode_len, c.clip_len),
            clips: clips.len(),
            candidates: candidates.len(),
            pool,
        })
    }

    /// `teacher`'s answers to `proposal` ((pool pair, label); skipped queries left out).
    pub fn simulate(
        &self,
        teacher: &Teacher,
        proposal: &Proposal,
    ) -> Result<Vec<(usize, f32)>, LearnError> {
        teacher.check()?;
        let mut rng = self.round_rng(2);
        let r = &proposal.step_rewards;
        Ok(proposal
            .pool
            .pairs
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                match teacher.answer(&r[p.a], &r[p.b], proposal.margin, &mut rng) {
                    Answer::Label(l) => Some((i, l)),
                    Answer::Skipped => None,
                }
            })
            .collect())
    }

    /// Appends `answers` about `proposal`'s pool (checked first: nothing is added when one is
    /// bad); `source` names them in errors.
    pub fn add(
        &mut self,
        proposal: &Proposal,
        answers: &[(usize, f32)],
        source: &str,
    ) -> Result<(), LearnError> {
        append_answers(
            &mut self.labels,
            &proposal.pool,
            answers,
            self.state.answered,
            source,
        )?;
        self.state.answered += answers.len();
        // Who answered: the labeler field names the latest teacher, the extra field each
        // round's (its answers in the order added).
        let meta = &mut self.labels.meta;
        meta.labeler = source.into();
        let log = meta
            .extra
            .entry("rlhf_loop")
            .or_insert_with(|| serde_json::json!({ "answers": [] }));
        if let Some(list) = log.get_mut("answers").and_then(|v| v.as_array_mut()) {
            list.push(serde_json::json!({ "source": source, "count": answers.len() }));
        }
        Ok(())
    }

    /// Retrains the tree (and the ensemble) on the labels so far, the trees on threads (each
    /// result depends only on its seed and data); a dataset without both a training and a
    /// validation pair yet keeps the trees as they are.
    pub fn retrain(&mut self) -> Result<Retrained, LearnError> {
        let round = self.state.trainings;
        let mut done = Retrained {
            epochs: 0,
            best_epoch: 0,
            validation_accuracy: None,
        };
        let data = self.training_data()?;
        if can_train(&data) {
            let s = &self.state;
            // The first training uses the settings' own seed and epochs, so on a pool it gives
            // `train`'s tree; later ones pass over at most `retrain_pairs` pairs.
            let train_pairs = data.pair_indices(crate::dataset::Split::Train).len().max(1);
            let epochs = match s.config.retrain_pairs {
                Some(cap) if s.trained > 0 => cap.div_ceil(train_pairs).clamp(1, s.train.epochs),
                _ => s.train.epochs,
            };
            let settings = |seed: u64| TrainConfig {
                seed,
                epochs,
                ..s.train.clone()
            };
            // Job 0 is the reward tree on all the data; job m + 1 ensemble member m on its
            // bootstrap resample.
            let mut jobs = vec![(
                None,
                settings(s.train.seed.wrapping_add(round as u64)),
                &s.tree,
            )];
            for (m, previous) in s.ensemble.iter().enumerate() {
                let resampled = bootstrap(&data, &mut self.round_rng(10 + m as u64));
                jobs.push((
                    Some(resampled),
                    settings(member_seed(s.train.seed, m, round)),
                    previous,
                ));
            }
            let warm = s.config.warm_start;
            let mut outs = map_on_threads(&jobs, threads(), |(resampled, config, previous)| {
                let start = warm.then_some(*previous);
                train_from(resampled.as_ref().unwrap_or(&data), &s.model, config, start)
            })?;
            let members = outs.split_off(1).into_iter().map(|o| o.best).collect();
            let out = outs
                .pop()
                .ok_or_else(|| LearnError::config("trees", "one", 0))?;
            done = Retrained {
                epochs: out.history.len(),
                best_epoch: out.best_epoch,
                validation_accuracy: Some(out.history[out.best_epoch - 1].accuracy_soft),
            };
            self.state.tree = out.best;
            self.state.ensemble = members;
            self.state.trained += 1;
        }
        self.state.trainings += 1;
        Ok(done)
    }
}

/// The training seed of ensemble member `m` at training `round`.
fn member_seed(seed: u64, m: usize, round: usize) -> u64 {
    seed.wrapping_add(1_000 * (m as u64 + 1))
        .wrapping_add(round as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::DatasetMeta;
    use crate::presets::{default_model, default_train, preset_values, ModelKind, Preset};
    use crate::rlhf::teacher::TeacherKind;

    /// Episodes of one feature uniform in [-1, 1], true reward 1 where it is positive.
    fn episodes(seed: u64, n: usize, t: usize) -> Vec<Episode> {
        let mut rng = Rng::new(seed);
        (0..n)
            .map(|_| {
                let obs: Vec<f32> = (0..t).map(|_| rng.range(-1.0, 1.0) as f32).collect();
                Episode {
                    rewards: obs.iter().map(|&v| f32::from(v > 0.0)).collect(),
                    observations: obs,
                }
            })
            .collect()
    }

    fn new_loop(query: QueryRule) -> RewardLoop {
        let mut meta = DatasetMeta::new("toy", "test", None, "none");
        meta.feature_names = vec!["x".into()];
        let d = empty_like(meta, 1);
        let p = preset_values("cartpole", Preset::Paper, ModelKind::Ddt);
        let model = default_model(
            &crate::rlhf::tests_support::one_pair(&d),
            ModelKind::Ddt,
            &p,
        )
        .unwrap();
        let config = LoopConfig {
            clip_len: 10,
            per_round: 20,
            candidates_per_query: 5,
            query,
            ensemble: 3,
            warm_start: true,
            retrain_pairs: Some(5000),
            seed: 4,
        };
        RewardLoop::new(
            config,
            model,
            TrainConfig {
                epochs: 30,
                ..default_train(&p)
            },
            d,
        )
        .unwrap()
    }

    fn round(l: &mut RewardLoop, seed: u64) {
        let eps = episodes(seed, 6, 50);
        let p = l.propose(&eps, 50, 20).unwrap();
        assert_eq!((p.clips, p.pool.pairs.len()), (30, 20));
        let answers = l
            .simulate(&Teacher::preset(TeacherKind::Oracle), &p)
            .unwrap();
        l.add(&p, &answers, "oracle").unwrap();
        l.retrain().unwrap();
    }

    #[test]
    fn rounds_grow_a_valid_dataset_and_a_restored_loop_continues_identically() {
        for query in [
            QueryRule::Random,
            QueryRule::Uncertain,
            QueryRule::Disagreement,
        ] {
            let mut a = new_loop(query);
            round(&mut a, 1);
            round(&mut a, 2);
            assert_eq!(a.labels().pairs.len(), 40);
            a.labels().validate(std::path::Path::new("loop")).unwrap();
            assert_eq!(
                a.state().ensemble.len(),
                if query == QueryRule::Disagreement {
                    3
                } else {
                    0
                }
            );
            let bytes =
                crate::dataset::file::dataset_bytes(std::path::Path::new("x"), a.labels()).unwrap();
            let reread =
                crate::dataset::file::parse_dataset(std::path::Path::new("x"), &bytes).unwrap();
            let saved = serde_json::to_string(a.state()).unwrap();
            let mut b = RewardLoop::restore(
                serde_json::from_str(&saved).unwrap(),
                a.pool.clone(),
                reread,
                &a.state().config,
            )
            .ok()
            .unwrap();
            round(&mut a, 3);
            round(&mut b, 3);
            assert_eq!(a.state(), b.state(), "{query:?}");
            assert_eq!(a.labels(), b.labels());
        }
    }

    #[test]
    fn the_oracle_loop_learns_the_sign_and_bad_settings_are_refused() {
        let mut l = new_loop(QueryRule::Uncertain);
        for s in 0..3 {
            round(&mut l, 10 + s);
        }
        let r = l.reward().unwrap();
        let states = ndarray::Array2::from_shape_vec((2, 1), vec![-0.8f32, 0.8]).unwrap();
        let (soft, _) = r.rewards(states.view()).unwrap();
        assert!(soft[1] > soft[0] + 0.5, "{soft:?}");
        let mut c = l.state().config.clone();
        c.per_round = 0;
        let refused =
            RewardLoop::restore(l.state().clone(), l.pool.clone(), l.labels().clone(), &c)
                .err()
                .unwrap();
        assert!(refused.to_string().contains("resume"), "{refused}");
        assert!(c
            .check()
            .unwrap_err()
            .to_string()
            .contains("labels per round"));
        let too_many = LoopConfig {
            per_round: 500,
            ..l.state().config.clone()
        };
        let big = RewardLoop::restore(
            LoopState {
                config: too_many.clone(),
                ..l.state().clone()
            },
            l.pool.clone(),
            l.labels().clone(),
            &too_many,
        )
        .ok()
        .unwrap();
        let err = big
            .propose(&episodes(0, 2, 50), 50, 500)
            .unwrap_err()
            .to_string();
        assert!(err.contains("at most the 45 distinct pairs"), "{err}");
    }
}
