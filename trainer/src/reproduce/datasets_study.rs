//! CartPole out of distribution across datasets: the same recipe on different random-play
//! samples. The pole angle a tree's reward prefers at the track's edge, and so whether PPO on it
//! leaves the track from there, is set by the sample the tree was trained on.

use std::time::Instant;

use ddt_learn::dataset::PreferenceDataset;
use ddt_learn::pairs::StateRewards;
use ddt_learn::parallel::{map_on_threads, threads};
use minijinja::context;
use serde::{Deserialize, Serialize};

use crate::env::cartpole::{StartDistribution, X_THRESHOLD};
use crate::error::TrainerError;
use crate::rl::ppo::{evaluate_policy, train_ppo, PpoConfig, ReturnStats, RewardSource};
use crate::rl::reward_probe::{angle_by_position, preferred_pole_angle};

use super::cells::{Kind, PpoReward, Run, Task, TrainedCell};
use super::prose::passage;
use super::tables::pct;

/// The rewards trained per dataset, in the order their PPO runs are stored.
const SOURCES: [(Kind, bool); 3] = [(Kind::Crl, false), (Kind::Crl, true), (Kind::Mlp, false)];

/// Out-of-distribution returns (one PPO seed) of each dataset's rewards.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct DatasetsCell {
    /// Per dataset, per [`SOURCES`] entry: every evaluation episode's true return.
    pub(super) returns: Vec<[Vec<f64>; 3]>,
    seconds: f64,
}

/// In-distribution returns (one PPO seed) of each dataset's tree, soft reward.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct InDistributionCell {
    /// Per dataset: every evaluation episode's true return.
    returns: Vec<Vec<f64>>,
    seconds: f64,
}

/// Mean pole angle (radians) of `dataset`'s in-bounds states with the cart in (+0.1, +0.5].
fn right_of_centre_angle(dataset: &PreferenceDataset) -> Option<f64> {
    let store = &dataset.observations;
    let mut states = ndarray::Array2::<f32>::zeros((store.len(), store.row_len()));
    for (i, mut row) in states.rows_mut().into_iter().enumerate() {
        if let Some(row) = row.as_slice_mut() {
            store.row_into(i, row);
        }
    }
    let band = angle_by_position(states.view(), &[0.1, 0.5])
        .into_iter()
        .next()?;
    (band.states > 0).then_some(band.mean_angle)
}

/// The CRL tree and the MLP of each of `run.sizes.data_seeds` datasets.
pub(super) fn trees_and_mlps(
    run: &mut Run<'_>,
) -> Result<(Vec<TrainedCell>, Vec<TrainedCell>), TrainerError> {
    let n = run.sizes.data_seeds;
    let trees = (0..n)
        .map(|d| run.trained_on(Task::CartPole, d, Kind::Crl, 0))
        .collect::<Result<_, _>>()?;
    let mlps = (0..n)
        .map(|d| run.trained_on(Task::CartPole, d, Kind::Mlp, 0))
        .collect::<Result<_, _>>()?;
    Ok((trees, mlps))
}

/// Trains the CRL tree and the MLP on each of `run.sizes.data_seeds` datasets, runs PPO from
/// the out-of-distribution start on each reward, and writes the section.
pub(super) fn datasets_study(run: &mut Run<'_>, md: &mut String) -> Result<(), TrainerError> {
    let n = run.sizes.data_seeds;
    let (trees, mlps) = trees_and_mlps(run)?;
    let truth = run.ppo(PpoReward::Truth, StartDistribution::OutOfDistribution)?;
    let cell = out_of_distribution_cell(run, &trees, &mlps)?;
    let in_cell = in_distribution_cell(run, &trees)?;
    md.push_str(&passage("datasets_intro", run.seed_study_values(n))?);
    let tally = table_rows(run, md, &trees, &mlps, &cell, &in_cell)?;
    let Tally {
        outwards,
        inwards,
        agree,
        all,
        all_in,
        in_means,
    } = tally;
    let total = all.each_ref().map(|r| ReturnStats::of(r));
    md.push_str(&format!(
        "| all {n} datasets: mean (std), IQM | | | | {} | {} | {} | {} | |\n\n",
        summary(&ReturnStats::of(&all_in)),
        summary(&total[0]),
        summary(&total[1]),
        summary(&total[2])
    ));
    let mean = |v: &[f64]| {
        if v.is_empty() {
            "—".to_string()
        } else {
            format!("{:.1}", v.iter().sum::<f64>() / v.len() as f64)
        }
    };
    let agreeing = context! { agree => agree.to_string(), n => n.to_string() };
    let mean_angle = if 2 * agree > n as usize {
        passage("datasets_angle_agrees", agreeing)?
    } else {
        passage("datasets_angle_disagrees", agreeing)?
    };
    md.push_str(&passage(
        "datasets_verdict",
        context! {
            truth_mean => format!("{:.1}", truth.stats.mean),
            truth_iqm => format!("{:.1}", truth.stats.iqm),
            in_distribution => in_distribution_sentence(&in_means),
            outward_count => outwards.len().to_string(),
            n => n.to_string(),
            outward_mean => mean(&outwards),
            inward_count => inwards.len().to_string(),
            inward_mean => mean(&inwards),
            verdict => verdict(&outwards, &inwards),
            mean_angle => mean_angle,
        },
    )?);
    if let Some(first) = trees.first() {
        let (edge, _) = preferred_pole_angle(run.scorer(first)?.as_ref(), X_THRESHOLD)?;
        if edge <= 0.0 && !outwards.is_empty() {
            md.push_str(&passage(
                "datasets_seed0_inward",
                context! {
                    inward_count => inwards.len().to_string(),
                    outward_count => outwards.len().to_string(),
                    n => n.to_string(),
                },
            )?);
        }
    }
    Ok(())
}

/// What the table's rows add up to, for the totals row and the closing sentences.
#[derive(Default)]
struct Tally {
    /// OOD CRL soft mean returns of the trees preferring an outward lean at the edge.
    outwards: Vec<f64>,
    /// The same for the trees leaning inwards.
    inwards: Vec<f64>,
    /// Datasets whose mean pole angle right of centre has the sign of the tree's theta*.
    agree: usize,
    /// Every OOD episode return, per [`SOURCES`] entry.
    all: [Vec<f64>; 3],
    /// Every in-distribution episode return.
    all_in: Vec<f64>,
    /// Per dataset: the tree's in-distribution mean return.
    in_means: Vec<f64>,
}

/// One PPO run per dataset and [`SOURCES`] entry from the out-of-distribution start, in one
/// cell so they share the cores.
pub(super) fn out_of_distribution_cell(
    run: &mut Run<'_>,
    trees: &[TrainedCell],
    mlps: &[TrainedCell],
) -> Result<DatasetsCell, TrainerError> {
    let n = run.sizes.data_seeds;
    let out = StartDistribution::OutOfDistribution;
    run.cell(&format!("datasets__out__{n}datasets"), |run| {
        let t0 = Instant::now();
        let mut jobs: Vec<(Box<dyn StateRewards>, bool)> = Vec::new();
        for (tree, mlp) in trees.iter().zip(mlps) {
            for (kind, argmax) in SOURCES {
                let model = if kind == Kind::Crl { tree } else { mlp };
                jobs.push((run.scorer(model)?, argmax));
            }
        }
        let config = PpoConfig {
            seed: 0,
            ..run.ppo_config()
        };
        let episodes = run.sizes.episodes;
        let returns = map_on_threads(&jobs, threads(), |(model, argmax)| {
            let source = RewardSource::Learned {
                model: model.as_ref(),
                argmax: *argmax,
            };
            let policy = train_ppo(&config, out, &source)?;
            Ok::<_, TrainerError>(evaluate_policy(&policy, out, episodes, 1_000))
        })?;
        let mut per_dataset = Vec::new();
        let mut it = returns.into_iter();
        while let (Some(a), Some(b), Some(c)) = (it.next(), it.next(), it.next()) {
            per_dataset.push([a, b, c]);
        }
        Ok(DatasetsCell {
            returns: per_dataset,
            seconds: t0.elapsed().as_secs_f64(),
        })
    })
}

/// One PPO run per dataset's tree (soft reward) from the usual start.
fn in_distribution_cell(
    run: &mut Run<'_>,
    trees: &[TrainedCell],
) -> Result<InDistributionCell, TrainerError> {
    let n = run.sizes.data_seeds;
    let inside = StartDistribution::InDistribution;
    run.cell(&format!("datasets__in__{n}datasets"), |run| {
        let t0 = Instant::now();
        let scorers: Vec<Box<dyn StateRewards>> = trees
            .iter()
            .map(|t| run.scorer(t))
            .collect::<Result<_, _>>()?;
        let config = PpoConfig {
            seed: 0,
            ..run.ppo_config()
        };
        let episodes = run.sizes.episodes;
        let returns = map_on_threads(&scorers, threads(), |model| {
            let source = RewardSource::Learned {
                model: model.as_ref(),
                argmax: false,
            };
            let policy = train_ppo(&config, inside, &source)?;
            Ok::<_, TrainerError>(evaluate_policy(&policy, inside, episodes, 1_000))
        })?;
        Ok(InDistributionCell {
            returns,
            seconds: t0.elapsed().as_secs_f64(),
        })
    })
}

/// Writes one table row per dataset; returns what they add up to.
fn table_rows(
    run: &mut Run<'_>,
    md: &mut String,
    trees: &[TrainedCell],
    mlps: &[TrainedCell],
    cell: &DatasetsCell,
    in_cell: &InDistributionCell,
) -> Result<Tally, TrainerError> {
    let mut tally = Tally::default();
    let deg = |rad: f64| rad.to_degrees();
    for (d, (((tree, mlp), returns), in_returns)) in trees
        .iter()
        .zip(mlps)
        .zip(&cell.returns)
        .zip(&in_cell.returns)
        .enumerate()
    {
        let in_stats = ReturnStats::of(in_returns);
        tally.all_in.extend_from_slice(in_returns);
        tally.in_means.push(in_stats.mean);
        let (tree_edge, _) = preferred_pole_angle(run.scorer(tree)?.as_ref(), X_THRESHOLD)?;
        let (mlp_edge, _) = preferred_pole_angle(run.scorer(mlp)?.as_ref(), X_THRESHOLD)?;
        let stats = returns.each_ref().map(|r| ReturnStats::of(r));
        for (a, r) in tally.all.iter_mut().zip(returns) {
            a.extend_from_slice(r);
        }
        if tree_edge > 0.0 {
            tally.outwards.push(stats[0].mean);
        } else {
            tally.inwards.push(stats[0].mean);
        }
        let data_angle = right_of_centre_angle(&run.dataset_with_seed(Task::CartPole, d as u64)?);
        if data_angle.is_some_and(|a| (a > 0.0) == (tree_edge > 0.0)) {
            tally.agree += 1;
        }
        md.push_str(&format!(
            "| [{d}]({}) | {} / {} | {:+.2} deg | {:+.2} deg | {:.1} | {:.1} | {:.1} | {:.1} | {} |\n",
            tree_figure(&tree.model_file),
            pct(Some(tree.accuracy_soft)),
            pct(tree.accuracy_argmax),
            deg(tree_edge),
            deg(mlp_edge),
            in_stats.mean,
            stats[0].mean,
            stats[1].mean,
            stats[2].mean,
            data_angle.map_or("—".into(), |a| format!("{:+.2} deg", deg(a)))
        ));
    }
    Ok(tally)
}

/// The explanation SVG of the tree in `runs/<cell>/tree.json`: `figures/<cell>/tree.svg`.
fn tree_figure(model_file: &std::path::Path) -> String {
    let cell = model_file
        .parent()
        .and_then(|p| p.file_name())
        .map_or_else(String::new, |c| c.to_string_lossy().into_owned());
    format!("figures/{cell}/tree.svg")
}

/// The range of the trees' in-distribution returns (per dataset), and whether the lean is silent
/// there (every tree at 190 or more, the bar).
fn in_distribution_sentence(means: &[f64]) -> String {
    let (lo, hi) = means
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &m| {
            (lo.min(m), hi.max(m))
        });
    if means.is_empty() {
        String::new()
    } else if lo >= 190.0 {
        format!("From the usual start every tree's soft reward gives PPO {lo:.1}-{hi:.1}: in distribution the lean is silent.")
    } else {
        format!("From the usual start the trees' soft rewards give PPO {lo:.1}-{hi:.1}.")
    }
}

/// Whether the lean read off the trees separates their out-of-distribution returns (by more
/// than a quarter of the 200-step maximum, both groups non-empty).
fn verdict(outwards: &[f64], inwards: &[f64]) -> &'static str {
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    if outwards.is_empty() || inwards.is_empty() {
        "All trees lean the same way here, so the lean cannot be compared with the outcome."
    } else if mean(outwards) + 50.0 < mean(inwards) {
        "The lean, read off each tree before any RL, separates the trees whose policies leave the track from those that stay: it is set by the random-play sample the tree was trained on."
    } else {
        "The lean does not separate the outcomes at this scale."
    }
}

fn summary(s: &ReturnStats) -> String {
    format!("{:.1} ({:.1}), {:.1}", s.mean, s.std, s.iqm)
}

#[cfg(test)]
mod tests {
    use super::{tree_figure, verdict};

    #[test]
    fn the_verdict_needs_both_leans_and_a_quarter_of_the_maximum_between_them() {
        assert!(verdict(&[20.0, 30.0], &[180.0]).starts_with("The lean, read off"));
        assert!(verdict(&[140.0], &[180.0]).starts_with("The lean does not"));
        assert!(verdict(&[], &[180.0]).starts_with("All trees lean"));
    }

    #[test]
    fn the_lean_is_called_silent_only_when_every_tree_reaches_190_in_distribution() {
        use super::in_distribution_sentence;
        assert!(in_distribution_sentence(&[200.0, 190.0])
            .ends_with("190.0-200.0: in distribution the lean is silent."));
        assert!(in_distribution_sentence(&[200.0, 189.9]).ends_with("189.9-200.0."));
        assert_eq!(in_distribution_sentence(&[]), "");
    }

    #[test]
    fn a_trees_figure_sits_under_its_cells_name() {
        let file = std::path::Path::new("runs/train__cartpole-data3__crl/tree.json");
        assert_eq!(
            tree_figure(file),
            "figures/train__cartpole-data3__crl/tree.svg"
        );
    }
}
