//! A CartPole loop run, round by round, with a checkpoint after each: PPO trains on the current
//! tree's soft reward, the agent is evaluated on both starts, clips of its episodes are shown to
//! the teacher, the tree retrains, and `rounds/NNN/` gets the round's tree, labels and record.
//!
//! Round 0 is the tree of the initial pool and the untrained agent; round r >= 1 trains the
//! agent `steps_per_round` on round r-1's tree, then asks (while fewer labels than the last
//! budget were given) and retrains. The run ends with the first round that asks nothing. Every
//! draw comes from the run's seed (the agent's streams are in its checkpoint, the loop's are
//! forked by round), so a run killed at any point and resumed ends with the same trees and
//! numbers as one that was never stopped.

use std::path::Path;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::answers::{wait_for_answers, write_queries};
use super::config::{LoopRunConfig, PoolChoice, TeacherChoice};
use super::record::{LoopDir, RoundRecord, RoundSeconds};
use super::service_teacher::ask_service;
use crate::env::cartpole::{StartDistribution, HORIZON, REWARD_FEATURES, STATE_NAMES, X_THRESHOLD};
use crate::error::TrainerError;
use crate::recipes::{cartpole, CartPoleDataConfig};
use crate::rl::ppo::{evaluate_policy, PpoAgent, RewardSource};
use crate::rl::reward_probe::preferred_pole_angle;
use ddt_learn::dataset::file::{
    dataset_bytes, fingerprint, read_dataset, read_dataset_with_record,
};
use ddt_learn::dataset::{DatasetMeta, PreferenceDataset};
use ddt_learn::presets::{default_model, default_train, preset_values, ModelKind, Preset};
use ddt_learn::rlhf::labels::empty_like;
use ddt_learn::rlhf::reward_loop::{LoopConfig, LoopState, Retrained, RewardLoop};
use ddt_learn::rlhf::teacher::Teacher;
use ddt_learn::snapshot::{parse_json, read_bounded};

/// The `format` of `state.json`.
pub const CHECKPOINT_FORMAT: &str = "ddt-loop-checkpoint";
/// Its version.
pub const CHECKPOINT_VERSION: u32 = 1;

/// What `state.json` holds: everything after the last finished round.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct LoopCheckpoint {
    format: String,
    version: u32,
    agent: PpoAgent,
    state: LoopState,
    records: Vec<RoundRecord>,
    /// The loop's labels at this point (a round's `labels.safetensors`, relative to the run),
    /// and that file's fingerprint.
    labels: Option<(String, String)>,
}

/// The ddt-learn settings of `c`.
pub fn loop_settings(c: &LoopRunConfig) -> LoopConfig {
    LoopConfig {
        clip_len: c.clip_len,
        per_round: c.per_round,
        candidates_per_query: c.candidates_per_query,
        query: c.query,
        ensemble: c.ensemble,
        warm_start: c.warm_start,
        retrain_pairs: Some(c.retrain_pairs),
        seed: c.ppo.seed,
    }
}

/// The initial labels: checked to be CartPole states the tree reads as (x, theta).
pub fn load_pool(pool: &PoolChoice) -> Result<PreferenceDataset, TrainerError> {
    let d = match pool {
        PoolChoice::Paper { seed } => cartpole(&CartPoleDataConfig::paper(), *seed)?,
        PoolChoice::Fast { seed } => cartpole(&CartPoleDataConfig::fast(), *seed)?,
        PoolChoice::File(path) => {
            let d = read_dataset(path)?;
            if d.meta.environment != "cartpole" || d.observations.shape != [4] {
                return Err(TrainerError::invalid(
                    path,
                    "metadata.environment and observation_shape",
                    "a CartPole pool (\"cartpole\", [4])",
                    format!("{:?}, {:?}", d.meta.environment, d.observations.shape),
                ));
            }
            if d.meta.reward_features.as_deref() != Some(&REWARD_FEATURES[..]) {
                return Err(TrainerError::invalid(
                    path,
                    "metadata.reward_features",
                    format!("{REWARD_FEATURES:?} (x, theta)"),
                    format!("{:?}", d.meta.reward_features),
                ));
            }
            d
        }
        PoolChoice::None => {
            let mut meta = DatasetMeta::new("cartpole", "RLHF loop, no initial pool", None, "none");
            meta.feature_names = STATE_NAMES.iter().map(|s| (*s).to_string()).collect();
            meta.reward_features = Some(REWARD_FEATURES.to_vec());
            empty_like(meta, 4)
        }
    };
    Ok(d)
}

/// The reward loop of `c` on `pool`, at the CartPole preset (the paper's tree and settings).
fn new_loop(c: &LoopRunConfig, pool: PreferenceDataset) -> Result<RewardLoop, TrainerError> {
    let p = preset_values("cartpole", Preset::Paper, ModelKind::Ddt);
    let model = default_model(&pool, ModelKind::Ddt, &p)?;
    Ok(RewardLoop::new(
        loop_settings(c),
        model,
        default_train(&p),
        pool,
    )?)
}

/// Reads `dir`'s checkpoint, or `None` when the run never finished a round.
fn read_checkpoint(
    dir: &LoopDir,
    c: &LoopRunConfig,
) -> Result<Option<(LoopCheckpoint, RewardLoop)>, TrainerError> {
    let path = dir.file(LoopDir::STATE);
    if !path.exists() {
        return Ok(None);
    }
    let cp: LoopCheckpoint = parse_json(
        &path,
        &read_bounded(&path, CHECKPOINT_FORMAT)?,
        CHECKPOINT_FORMAT,
    )?;
    let pool = load_pool(&c.pool)?;
    let labels = match &cp.labels {
        None => empty_like(pool.meta.clone(), 4),
        Some((file, print)) => {
            let p = dir.root.join(file);
            let (labels, record) = read_dataset_with_record(&p)?;
            let found = record["fingerprint"]
                .as_str()
                .unwrap_or_default()
                .to_string();
            if &found != print {
                return Err(TrainerError::invalid(
                    &p,
                    "fingerprint",
                    format!("{print} (the checkpoint's)"),
                    found,
                ));
            }
            labels
        }
    };
    let lp = RewardLoop::restore(cp.state.clone(), pool, labels, &loop_settings(c))?;
    Ok(Some((cp, lp)))
}

/// Refuses to resume `dir` with settings other than those it started with, naming them.
fn check_same_config(dir: &LoopDir, c: &LoopRunConfig) -> Result<(), TrainerError> {
    let path = dir.file(LoopDir::CONFIG);
    let saved: LoopRunConfig = serde_json::from_slice(&read_bounded(&path, "loop config")?)
        .map_err(|e| TrainerError::invalid(&path, "JSON", "a loop run's config", e))?;
    // Both through the same types, so f32 settings compare as the values they are.
    let as_value = |c: &LoopRunConfig| {
        serde_json::to_value(c).map_err(|e| TrainerError::input("config", "JSON", e))
    };
    let (saved, now) = (as_value(&saved)?, as_value(c)?);
    let (Some(a), Some(b)) = (saved.as_object(), now.as_object()) else {
        return Err(TrainerError::invalid(
            &path,
            "config",
            "a JSON object",
            "something else",
        ));
    };
    let changed: Vec<String> = b
        .iter()
        .filter(|(k, v)| a.get(*k) != Some(*v))
        .map(|(k, v)| {
            format!(
                "{k}: was {}, now {v}",
                a.get(k).map_or("absent".into(), ToString::to_string)
            )
        })
        .collect();
    if !changed.is_empty() {
        return Err(TrainerError::invalid(
            &path,
            "resume",
            "the settings the run started with",
            changed.join("; "),
        ));
    }
    Ok(())
}

/// What a round's evaluation measured.
struct Evaluation {
    return_in: f64,
    return_out: f64,
    theta_star_degrees: f64,
}

fn evaluate(
    agent: &PpoAgent,
    lp: &RewardLoop,
    c: &LoopRunConfig,
) -> Result<Evaluation, TrainerError> {
    let policy = agent.policy();
    let mean = |start| {
        let r = evaluate_policy(&policy, start, c.eval_episodes, 1_000 + c.ppo.seed);
        r.iter().sum::<f64>() / r.len() as f64
    };
    let (angle, _) = preferred_pole_angle(lp.reward()?.as_ref(), X_THRESHOLD)?;
    Ok(Evaluation {
        return_in: mean(StartDistribution::InDistribution),
        return_out: mean(StartDistribution::OutOfDistribution),
        theta_star_degrees: angle.to_degrees(),
    })
}

/// A run in progress.
struct Run<'a> {
    dir: LoopDir,
    config: &'a LoopRunConfig,
    agent: PpoAgent,
    lp: RewardLoop,
    records: Vec<RoundRecord>,
    labels: Option<(String, String)>,
    note: &'a (dyn Fn(&str) + Sync),
}

impl Run<'_> {
    /// Every run has the same rounds, so the same agent steps: the pool's, one per `per_round`
    /// labels up to the last budget, and one whose agent trains on the last tree (a teacher
    /// that skips queries ends with fewer labels, as in B-Pref, rather than with more steps).
    fn finished(&self) -> bool {
        self.records.len() >= self.config.planned_rounds()
    }

    /// Queries to ask this round: `per_round`, fewer to land on the last budget; none once it is
    /// reached or in the last round.
    fn to_ask(&self) -> usize {
        let given = self.lp.state().answered;
        let last_round = self.records.len() + 1 >= self.config.planned_rounds();
        if self.config.teacher == TeacherChoice::None || last_round {
            return 0;
        }
        self.config
            .last_budget()
            .saturating_sub(given)
            .min(self.config.per_round)
    }

    /// One round after the first: PPO, evaluation, queries, answers, retraining.
    fn round(&mut self, r: usize) -> Result<RoundRecord, TrainerError> {
        let mut seconds = RoundSeconds::default();
        let t = Instant::now();
        let reward = self.lp.reward()?;
        let source = RewardSource::Learned {
            model: reward.as_ref(),
            argmax: false,
        };
        let episodes = self
            .agent
            .train(self.config.steps_per_round, &source, true)?;
        seconds.ppo = t.elapsed().as_secs_f64();
        let labels_before = self.lp.state().answered;
        let (mut asked, mut skipped, mut margin, mut clips, mut candidates) = (0, 0, 0.0, 0, 0);
        let mut retrained = Retrained {
            epochs: 0,
            best_epoch: 0,
            validation_accuracy: None,
        };
        let count = self.to_ask();
        if count > 0 {
            let t = Instant::now();
            let proposal = self.lp.propose(&episodes, HORIZON, count)?;
            seconds.queries = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let (answers, source) = self.answers(r, &proposal)?;
            seconds.teacher = t.elapsed().as_secs_f64();
            self.lp.add(&proposal, &answers, &source)?;
            (asked, skipped) = (
                proposal.pool.pairs.len(),
                proposal.pool.pairs.len() - answers.len(),
            );
            (margin, clips, candidates) = (proposal.margin, proposal.clips, proposal.candidates);
            let t = Instant::now();
            retrained = self.lp.retrain()?;
            seconds.training = t.elapsed().as_secs_f64();
        }
        let t = Instant::now();
        let e = evaluate(&self.agent, &self.lp, self.config)?;
        seconds.evaluation = t.elapsed().as_secs_f64();
        Ok(RoundRecord {
            round: r,
            agent_steps: self.agent.steps(),
            labels_before,
            labels_after: self.lp.state().answered,
            asked,
            skipped,
            return_in: e.return_in,
            return_out: e.return_out,
            theta_star_degrees: e.theta_star_degrees,
            retrained,
            margin,
            clips,
            candidates,
            seconds,
        })
    }

    /// The teacher's answers to this round's proposal, and where they came from.
    fn answers(
        &self,
        r: usize,
        proposal: &ddt_learn::rlhf::reward_loop::Proposal,
    ) -> Result<(Vec<(usize, f32)>, String), TrainerError> {
        match &self.config.teacher {
            TeacherChoice::Simulated(kind) => Ok((
                self.lp.simulate(&Teacher::preset(*kind), proposal)?,
                format!("the {} teacher", kind.name()),
            )),
            TeacherChoice::File {
                dir,
                timeout_seconds,
            } => {
                let queries = self.dir.round(r).join(LoopDir::QUERIES);
                let print = write_queries(&queries, &proposal.pool)?;
                (self.note)(&format!(
                    "round {r}: {} queries in {}; waiting for answers in {}",
                    proposal.pool.pairs.len(),
                    queries.display(),
                    dir.display()
                ));
                let (file, answers) = wait_for_answers(
                    dir,
                    &proposal.pool,
                    &print,
                    timeout_seconds.map(Duration::from_secs),
                    self.note,
                )?;
                // `RewardLoop::add` checks them all before it adds any.
                Ok((answers, file.display().to_string()))
            }
            TeacherChoice::Service(spec) => {
                let round_dir = self.dir.round(r);
                let queries = round_dir.join(LoopDir::QUERIES);
                write_queries(&queries, &proposal.pool)?;
                let bytes = std::fs::read(&queries).map_err(TrainerError::io(&queries))?;
                let note = |text: &str| (self.note)(&format!("round {r}: {text}"));
                ask_service(spec, &round_dir, &bytes, &note)
            }
            TeacherChoice::None => Ok((Vec::new(), "nobody".into())),
        }
    }

    /// Writes round `rec`'s files, then the checkpoint that makes it final.
    fn save(&mut self, mut rec: RoundRecord) -> Result<RoundRecord, TrainerError> {
        let t = Instant::now();
        let round_dir = self.dir.round(rec.round);
        std::fs::create_dir_all(&round_dir).map_err(TrainerError::io(&round_dir))?;
        let mut meta = serde_json::Map::new();
        meta.insert(
            "rlhf_loop".into(),
            serde_json::json!({
                "round": rec.round,
                "labels": rec.labels_after,
                "teacher": self.config.teacher.name(),
                "query": self.config.query.name(),
                "seed": self.config.ppo.seed,
            }),
        );
        if let Some(tree) = self.lp.tree(meta)? {
            let path = round_dir.join(LoopDir::TREE);
            ddt_core::io::write_atomic(&path, tree.to_json().as_bytes())
                .map_err(TrainerError::io(&path))?;
        }
        if rec.labels_after > rec.labels_before {
            let name = format!("rounds/{:03}/{}", rec.round, LoopDir::LABELS);
            let path = self.dir.root.join(&name);
            let bytes = dataset_bytes(&path, self.lp.labels())?;
            ddt_core::io::write_atomic(&path, &bytes).map_err(TrainerError::io(&path))?;
            self.labels = Some((name, fingerprint(&bytes)));
        }
        rec.seconds.writing = t.elapsed().as_secs_f64();
        let write_json = |name: &Path, value: &serde_json::Value| -> Result<(), TrainerError> {
            let text = serde_json::to_string_pretty(value)
                .map_err(|e| TrainerError::input("record", "JSON", e))?;
            ddt_core::io::write_atomic(name, text.as_bytes()).map_err(TrainerError::io(name))
        };
        write_json(
            &round_dir.join(LoopDir::ROUND),
            &serde_json::to_value(&rec).map_err(|e| TrainerError::input("record", "JSON", e))?,
        )?;
        self.records.push(rec.clone());
        write_json(
            &self.dir.file(LoopDir::SUMMARY),
            &serde_json::to_value(&self.records)
                .map_err(|e| TrainerError::input("records", "JSON", e))?,
        )?;
        let cp = LoopCheckpoint {
            format: CHECKPOINT_FORMAT.into(),
            version: CHECKPOINT_VERSION,
            agent: self.agent.clone(),
            state: self.lp.state().clone(),
            records: self.records.clone(),
            labels: self.labels.clone(),
        };
        write_json(
            &self.dir.file(LoopDir::STATE),
            &serde_json::to_value(&cp).map_err(|e| TrainerError::input("checkpoint", "JSON", e))?,
        )?;
        Ok(rec)
    }
}

/// The first round: the initial pool's tree, and the untrained agent.
fn first_round(run: &mut Run<'_>) -> Result<RoundRecord, TrainerError> {
    let t = Instant::now();
    let retrained = run.lp.retrain()?;
    let training = t.elapsed().as_secs_f64();
    let e = evaluate(&run.agent, &run.lp, run.config)?;
    Ok(RoundRecord {
        round: 0,
        agent_steps: 0,
        labels_before: 0,
        labels_after: 0,
        asked: 0,
        skipped: 0,
        return_in: e.return_in,
        return_out: e.return_out,
        theta_star_degrees: e.theta_star_degrees,
        retrained,
        margin: 0.0,
        clips: 0,
        candidates: 0,
        seconds: RoundSeconds {
            training,
            ..Default::default()
        },
    })
}

/// Runs (or with `resume`, continues) the loop of `config` in `out`; `on_round` hears each
/// round as it is saved, `note` what a person should know (waiting for answers). Returns every
/// round's record.
pub fn run_loop(
    out: &Path,
    config: &LoopRunConfig,
    resume: bool,
    on_round: &(dyn Fn(&RoundRecord) + Sync),
    note: &(dyn Fn(&str) + Sync),
) -> Result<Vec<RoundRecord>, TrainerError> {
    config.check()?;
    let dir = LoopDir::new(out);
    let config_path = dir.file(LoopDir::CONFIG);
    let restored = if resume && config_path.exists() {
        check_same_config(&dir, config)?;
        read_checkpoint(&dir, config)?
    } else if dir.file(LoopDir::STATE).exists() || config_path.exists() {
        return Err(TrainerError::parameter(
            "--out",
            format!(
                "a directory without a loop run ({} has one: --resume continues it)",
                out.display()
            ),
            out.display(),
        ));
    } else {
        None
    };
    if restored.is_none() {
        std::fs::create_dir_all(out).map_err(TrainerError::io(out))?;
        let text = serde_json::to_string_pretty(config)
            .map_err(|e| TrainerError::input("config", "JSON", e))?;
        ddt_core::io::write_atomic(&config_path, text.as_bytes())
            .map_err(TrainerError::io(&config_path))?;
    }
    let mut run = match restored {
        Some((cp, lp)) => Run {
            dir,
            config,
            agent: cp.agent,
            lp,
            records: cp.records,
            labels: cp.labels,
            note,
        },
        None => Run {
            dir,
            config,
            agent: PpoAgent::new(&config.ppo, config.start)?,
            lp: new_loop(config, load_pool(&config.pool)?)?,
            records: Vec::new(),
            labels: None,
            note,
        },
    };
    if run.records.is_empty() {
        let rec = first_round(&mut run)?;
        on_round(&run.save(rec)?);
    }
    while !run.finished() {
        let r = run.records.len();
        let rec = run.round(r)?;
        on_round(&run.save(rec)?);
    }
    Ok(run.records)
}
