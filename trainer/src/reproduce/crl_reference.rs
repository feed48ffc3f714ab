//! The MNIST CRL trees again, with the reference code's CRL settings instead of this project's:
//! how much of the gap between our CRL rows and the paper's those settings explain.

use std::time::Instant;

use ddt_learn::config::ModelConfig;
use ddt_learn::dataset::PreferenceDataset;
use ddt_learn::dataset::Split;
use ddt_learn::metrics::Silent;
use ddt_learn::pairs::evaluate_rewards;
use ddt_learn::train_config::{model_features, TrainConfig};
use minijinja::context;
use serde::{Deserialize, Serialize};

use crate::error::TrainerError;
use crate::recipes::MnistTask;
use crate::rl::gridworld_score::GridworldScores;
use crate::train::{train, TrainRequest};

use super::cells::{io, Kind, Run, Task, TrainedCell};
use super::paper;
use super::prose::passage;
use super::tables::pct;

/// The reference code's CRL training: 1,000 training and 100 validation pairs, batches of 50,
/// 100 epochs without early stopping.
const REFERENCE_PAIRS: (usize, usize) = (1_000, 100);
const REFERENCE_BATCH_PAIRS: usize = 50;
const REFERENCE_EPOCHS: usize = 100;

/// The reference code's CRL optimiser per task: Adam (learning rate, weight decay). It also
/// never zeroed the gradients between steps, a bug not copied here. It gives none for 0/1.
fn reference_optimiser(task: MnistTask) -> Option<(f64, f32)> {
    match task {
        MnistTask::ZeroThree => Some((0.5, 0.09)),
        MnistTask::ZeroNine => Some((1e-3, 1e-3)),
        MnistTask::ZeroOne => None,
    }
}

/// The paper's CRL numbers ([`paper`]'s first two columns): validation accuracy soft / argmax
/// (%), RL soft / argmax (% of optimal); `None` where the paper reports none.
fn paper_crl(task: MnistTask) -> Option<([f64; 2], [f64; 2])> {
    let acc = paper::MNIST_ACCURACY.iter().find(|(t, _)| *t == task)?.1;
    let rl = paper::MNIST_RL.iter().find(|(t, _)| *t == task)?.1;
    Some(([acc[0]?, acc[1]?], [rl[0]?, rl[1]?]))
}

/// One tree trained with the reference's settings; fractions in [0, 1].
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SeedResult {
    seed: u64,
    best_epoch: usize,
    /// Soft / argmax accuracy on the reference-sized dataset's own validation pairs.
    own_validation: [f64; 2],
    /// Soft / argmax accuracy on the main dataset's validation pairs (the tables' pairs).
    validation: [f64; 2],
    /// Soft / argmax RL score on the tables' grids.
    rl: [f64; 2],
}

/// Every seed of one task.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct CrlReferenceCell {
    train_pairs: usize,
    validation_pairs: usize,
    seeds: Vec<SeedResult>,
    seconds: f64,
}

/// "mean (min-max)" of `values` in percent.
fn spread(values: impl Iterator<Item = f64>) -> String {
    let v: Vec<f64> = values.map(|x| 100.0 * x).collect();
    if v.is_empty() {
        return "—".into();
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    if v.len() == 1 {
        return format!("{mean:.2}");
    }
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    format!("{mean:.2} ({lo:.2}-{hi:.2})")
}

/// The reference's training settings: (train, validation) pairs, epochs, and per task Adam's
/// (learning rate, weight decay).
struct ReferenceSettings {
    pairs: (usize, usize),
    epochs: usize,
    optimiser: (f64, f32),
}

/// Trains `run.sizes.reference_seeds` CRL trees per task with the reference code's settings and
/// writes the section comparing them with this project's CRL trees and the paper's.
pub(super) fn crl_reference_study(run: &mut Run<'_>, md: &mut String) -> Result<(), TrainerError> {
    let n = run.sizes.reference_seeds;
    let pairs = run.sizes.pairs.unwrap_or(REFERENCE_PAIRS);
    let epochs = run.sizes.epochs.unwrap_or(REFERENCE_EPOCHS);
    md.push_str(&passage(
        "crl_reference_intro",
        context! {
            train_pairs => pairs.0.to_string(),
            validation_pairs => pairs.1.to_string(),
            batch_pairs => format!("{REFERENCE_BATCH_PAIRS}"),
            epochs => epochs.to_string(),
            last_seed => n.saturating_sub(1).to_string(),
        },
    )?);
    let mut findings = Vec::new();
    for task in [MnistTask::ZeroThree, MnistTask::ZeroNine] {
        let (Some(optimiser), Some(paper)) = (reference_optimiser(task), paper_crl(task)) else {
            continue;
        };
        let env = Task::Mnist(task);
        let ours_trained = run.trained(env, Kind::Crl)?;
        let ours_rl = run.gridworld(env, Kind::Crl)?;
        let settings = ReferenceSettings {
            pairs,
            epochs,
            optimiser,
        };
        let cell: CrlReferenceCell = run
            .cell(&format!("crl-reference__{env}__{n}seeds"), |run| {
                reference_seeds(run, env, &settings)
            })?;
        write_rows(md, env, &ours_trained, &ours_rl, &cell, paper);
        findings.extend(finding(env, &ours_rl, &cell, paper));
    }
    if !findings.is_empty() {
        md.push_str(&format!(
            "\nThe reference's settings account for {}; the rest is not explained here.\n",
            findings.join("; ")
        ));
    }
    md.push('\n');
    Ok(())
}

/// The reference-sized dataset of `env` and the CRL tree and settings `settings` train on it.
fn reference_setup(
    run: &mut Run<'_>,
    env: Task,
    settings: &ReferenceSettings,
) -> Result<(PreferenceDataset, ModelConfig, TrainConfig), TrainerError> {
    let small = run.dataset_file(
        env,
        &format!("{env}-reference"),
        false,
        Some(settings.pairs),
        0,
    )?;
    let (model, mut config) = run.model_config(&small, Kind::Crl)?;
    (config.epochs, config.patience) = (settings.epochs, settings.epochs);
    config.batch_pairs = REFERENCE_BATCH_PAIRS;
    (config.learning_rate, config.weight_decay) = settings.optimiser;
    Ok((small, model, config))
}

/// MNIST 0-3's CRL tree with the reference code's settings, seed 0, as a training cell with
/// its figures (the appendix draws it); the same tree as seed 0 of [`crl_reference_study`].
pub(super) fn reference_tree_cell(run: &mut Run<'_>) -> Result<TrainedCell, TrainerError> {
    let task = MnistTask::ZeroThree;
    let env = Task::Mnist(task);
    let settings = ReferenceSettings {
        pairs: run.sizes.pairs.unwrap_or(REFERENCE_PAIRS),
        epochs: run.sizes.epochs.unwrap_or(REFERENCE_EPOCHS),
        optimiser: reference_optimiser(task).unwrap_or((0.5, 0.09)),
    };
    let name = format!("train__{env}-reference__crl");
    run.cell(&name.clone(), |run| {
        let (small, model, mut config) = reference_setup(run, env, &settings)?;
        config.seed = 0;
        run.train_model(&name, env, &small, &model, &config, None)
    })
}

/// Trains one tree per seed on a reference-sized dataset of `env` and scores each.
fn reference_seeds(
    run: &mut Run<'_>,
    env: Task,
    settings: &ReferenceSettings,
) -> Result<CrlReferenceCell, TrainerError> {
    let t0 = Instant::now();
    let pairs = settings.pairs;
    let (small, model, mut config) = reference_setup(run, env, settings)?;
    let main = run.dataset(env)?;
    let features = model_features(&main);
    let main_validation = main.pair_indices(Split::Validation);
    let dir = run.out.join("runs").join(format!("crl-reference__{env}"));
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let mut seeds = Vec::new();
    for seed in 0..run.sizes.reference_seeds {
        config.seed = seed;
        let out = train(
            TrainRequest::new(&small, &model, &config),
            &mut Silent as &mut dyn ddt_learn::metrics::Progress,
        )?;
        let tree = out.best_tree.ok_or_else(|| {
            TrainerError::input("CRL reference model", "a tree", "no tree exported")
        })?;
        let path = dir.join(format!("tree-seed{seed}.json"));
        ddt_core::io::write_tree_file(&path, &tree)?;
        // A tree always has an argmax reward.
        let argmax = |v: Option<f64>| {
            v.ok_or_else(|| TrainerError::input("CRL reference tree", "an argmax reward", "none"))
        };
        let best = &out.history[out.best_epoch - 1];
        let scores = evaluate_rewards(&tree, &main, &main_validation, &features)?;
        let rl = run.gridworld_scores(env, &tree)?;
        seeds.push(SeedResult {
            seed,
            best_epoch: out.best_epoch,
            own_validation: [best.accuracy_soft, argmax(best.accuracy_argmax)?],
            validation: [
                scores.soft.accuracy,
                argmax(scores.argmax.map(|a| a.accuracy))?,
            ],
            rl: [rl.soft, argmax(rl.argmax)?],
        });
    }
    Ok(CrlReferenceCell {
        train_pairs: pairs.0,
        validation_pairs: pairs.1,
        seeds,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The task's three rows: this project's settings, the reference's, the paper's.
fn write_rows(
    md: &mut String,
    env: Task,
    ours_trained: &TrainedCell,
    ours_rl: &GridworldScores,
    cell: &CrlReferenceCell,
    (paper_acc, paper_rl): ([f64; 2], [f64; 2]),
) {
    let s = &cell.seeds;
    let both = |f: &dyn Fn(&SeedResult) -> [f64; 2]| {
        format!(
            "{} / {}",
            spread(s.iter().map(|r| f(r)[0])),
            spread(s.iter().map(|r| f(r)[1]))
        )
    };
    md.push_str(&format!(
        "| {env} | this project's settings (tables above) | 1 | — | {} / {} | {} / {} |\n",
        pct(Some(ours_trained.accuracy_soft)),
        pct(ours_trained.accuracy_argmax),
        pct(Some(ours_rl.soft)),
        pct(ours_rl.argmax)
    ));
    md.push_str(&format!(
        "| {env} | the reference code's settings | {} | {} | {} | {} |\n",
        s.len(),
        both(&|r| r.own_validation),
        both(&|r| r.validation),
        both(&|r| r.rl)
    ));
    md.push_str(&format!(
        "| {env} | the paper (its 25,000 held-out pairs) | — | — | {} / {} | {} / {} |\n",
        paper_acc[0], paper_acc[1], paper_rl[0], paper_rl[1]
    ));
}

/// How far the reference's settings move our soft RL score towards the paper's (when our gap to
/// the paper is at least a point).
fn finding(
    env: Task,
    ours_rl: &GridworldScores,
    cell: &CrlReferenceCell,
    (_, paper_rl): ([f64; 2], [f64; 2]),
) -> Option<String> {
    let s = &cell.seeds;
    let mean_rl = s.iter().map(|r| r.rl[0]).sum::<f64>() / s.len().max(1) as f64;
    let gap = 100.0 * ours_rl.soft - paper_rl[0];
    (gap.abs() >= 1.0).then(|| {
        format!(
            "{env}: {:.0}% of the soft RL gap ({:.2} -> {:.2}, paper {})",
            100.0 * (100.0 * ours_rl.soft - 100.0 * mean_rl) / gap,
            100.0 * ours_rl.soft,
            100.0 * mean_rl,
            paper_rl[0]
        )
    })
}

#[cfg(test)]
mod tests {
    use super::spread;

    #[test]
    fn spread_is_the_mean_and_range_in_percent() {
        assert_eq!(spread([0.5, 0.7, 0.6].into_iter()), "60.00 (50.00-70.00)");
        assert_eq!(spread([0.25].into_iter()), "25.00");
        assert_eq!(spread(std::iter::empty()), "—");
    }
}
