//! What do the neural baselines reward? Each is distilled into a reward tree (`ddt-train
//! distill`'s recipe: the teacher's preference probability relabels the pairs, the tree trains
//! on them as any tree does) and the tree is read: on CartPole, the pole angle it prefers at the
//! track's edge beside the MLP's own and the MLP's out-of-distribution return; on MNIST, its
//! node heatmaps and traces beside those of the tree trained on the true labels.

use std::time::Instant;

use ddt_learn::config::ModelConfig;
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::distill::{fidelity, regression_targets, spearman, Fidelity};
use ddt_learn::train_config::model_features;
use ddt_learn::train_config::Objective;
use minijinja::context;
use serde::{Deserialize, Serialize};

use crate::distill::{taught_dataset, Teacher};
use crate::env::cartpole::X_THRESHOLD;
use crate::error::TrainerError;
use crate::fresh_pairs::FreshPairs;
use crate::recipes::MnistTask;
use crate::rl::ppo::ReturnStats;
use crate::rl::reward_probe::{preferred_pole_angle, rewards_by_pole_angle};

use super::cells::{data_stem, Kind, Run, Task, TrainedCell};
use super::datasets_study::{out_of_distribution_cell, trees_and_mlps};
use super::prose::passage;
use super::tables::pct;

/// A tree distilled from a teacher, and its fidelity on the dataset's validation pairs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct DistilledCell {
    student: TrainedCell,
    fidelity: Fidelity,
    /// Training pairs the student saw (the dataset's, plus any fresh ones).
    train_pairs: usize,
    seconds: f64,
}

impl Run<'_> {
    /// A `kind` tree distilled from `teacher` on `dataset` (plus `fresh` pairs) by `objective`,
    /// as cell `name`.
    fn distilled(
        &mut self,
        name: &str,
        env: Task,
        dataset: &PreferenceDataset,
        teacher: &TrainedCell,
        (kind, objective): (Kind, Objective),
        fresh: Option<FreshPairs>,
    ) -> Result<DistilledCell, TrainerError> {
        self.cell(name, |run| {
            let t0 = Instant::now();
            let scorer = run.scorer(teacher)?;
            let features = model_features(dataset);
            let teacher_name = teacher.model_file.display().to_string();
            let taught = taught_dataset(
                dataset,
                Teacher::Model(scorer.as_ref()),
                fresh,
                &features,
                &teacher_name,
            )?;
            let (model, mut config) = run.model_config(&taught.dataset, kind)?;
            config.objective = objective;
            let targets = match (&model, objective) {
                (ModelConfig::Ddt(tree), Objective::Regression) => {
                    let (lo, hi) = tree.leaves.reward_range();
                    Some(regression_targets(&taught.rewards, lo, hi))
                }
                _ => None,
            };
            let distilled = Some((teacher_name.as_str(), targets.as_deref()));
            let student =
                run.train_model(name, env, &taught.dataset, &model, &config, distilled)?;
            let fid = fidelity(
                run.scorer(&student)?.as_ref(),
                taught.original_rewards(),
                dataset,
                &features,
            )?;
            Ok(DistilledCell {
                student,
                fidelity: fid,
                train_pairs: taught.dataset.pair_indices(Split::Train).len(),
                seconds: t0.elapsed().as_secs_f64(),
            })
        })
    }
}

/// The CartPole study's students: (cell suffix, fresh pairs, objective), in table order.
fn variants(fresh: FreshPairs) -> [(&'static str, Option<FreshPairs>, Objective); 3] {
    [
        ("", None, Objective::Preference),
        ("__fresh", Some(fresh), Objective::Preference),
        ("__fresh__regress", Some(fresh), Objective::Regression),
    ]
}

/// The pole angle (degrees) a model prefers at the track's edge, and its soft reward over the
/// probe's angles there.
fn edge(run: &Run<'_>, cell: &TrainedCell) -> Result<(f64, Vec<f32>), TrainerError> {
    let model = run.scorer(cell)?;
    let (angle, _) = preferred_pole_angle(model.as_ref(), X_THRESHOLD)?;
    let (_, rewards) = rewards_by_pole_angle(model.as_ref(), X_THRESHOLD)?;
    Ok((angle.to_degrees(), rewards))
}

/// Whether a student's preferred edge angle leans the same way as its teacher's.
fn same_lean(student: f64, teacher: f64) -> bool {
    student.signum() == teacher.signum()
}

/// CartPole: each dataset's MLP distilled into a CRL tree of the tables' settings, from the
/// dataset's pairs alone, with as many fresh pairs from both starts, and by regression.
pub(super) fn cartpole_distill_study(
    run: &mut Run<'_>,
    md: &mut String,
) -> Result<(), TrainerError> {
    let n = run.sizes.data_seeds;
    let (trees, mlps) = trees_and_mlps(run)?;
    let ood = out_of_distribution_cell(run, &trees, &mlps)?;
    md.push_str(&passage(
        "cartpole_distill_intro",
        context! { n => n.to_string(), fresh_episodes => run.sizes.fresh_episodes.to_string() },
    )?);
    let mut tally = LeanTally::default();
    for (d, mlp) in (0..n).zip(&mlps) {
        let stem = data_stem(Task::CartPole, d);
        let dataset = run.dataset_with_seed(Task::CartPole, d)?;
        let fresh = FreshPairs {
            pairs: dataset.pair_indices(Split::Train).len(),
            episodes_per_start: run.sizes.fresh_episodes,
            seed: d,
        };
        let (teacher_angle, teacher_edge) = edge(run, mlp)?;
        let mlp_return = ood
            .returns
            .get(d as usize)
            .map_or(f64::NAN, |r| ReturnStats::of(&r[2]).mean);
        tally.mlps.push((teacher_angle, mlp_return));
        let mut row = format!(
            "| {d} | {} | {teacher_angle:+.2} deg | {mlp_return:.1} |",
            pct(Some(mlp.accuracy_soft)),
        );
        for (k, (suffix, fresh, objective)) in variants(fresh).into_iter().enumerate() {
            let name = format!("distill__{stem}__mlp{suffix}");
            let student = (Kind::Crl, objective);
            let cell = run.distilled(&name, Task::CartPole, &dataset, mlp, student, fresh)?;
            let (angle, rewards) = edge(run, &cell.student)?;
            let rho = spearman(&rewards, &teacher_edge);
            tally.same[k] += usize::from(same_lean(angle, teacher_angle));
            tally.rho_sums[k] += if rho.is_nan() { 0.0 } else { rho };
            tally.spearman[k].push(cell.fidelity.spearman);
            tally.agreement[k].push(cell.fidelity.pair_agreement);
            row.push_str(&format!(
                " [{:.2}](figures/{name}/tree.svg) / {:.3} / {angle:+.2} deg / {rho:.3} |",
                100.0 * cell.fidelity.pair_agreement,
                cell.fidelity.spearman
            ));
        }
        md.push_str(&row);
        md.push('\n');
    }
    md.push_str(&tally.reading(n)?);
    Ok(())
}

/// What the CartPole study's rows add up to, per student variant ([`variants`]).
#[derive(Default)]
struct LeanTally {
    /// Datasets whose tree leans at the edge as the MLP does.
    same: [usize; 3],
    /// Sums of edge rho.
    rho_sums: [f64; 3],
    /// Spearman correlations on the validation pairs' states.
    spearman: [Vec<f64>; 3],
    /// Agreements on the validation pairs.
    agreement: [Vec<f64>; 3],
    /// Per dataset: (MLP theta* in degrees, MLP out-of-distribution mean return).
    mlps: Vec<(f64, f64)>,
}

impl LeanTally {
    /// The closing sentences.
    fn reading(&self, n: u64) -> Result<String, TrainerError> {
        let best = self.mlps.iter().map(|m| m.1).fold(f64::NAN, f64::max);
        let mean_rho = |k: usize| self.rho_sums[k] / n.max(1) as f64;
        let range = |k: usize| {
            let v = &self.spearman[k];
            let lo = v.iter().copied().fold(f64::NAN, f64::min);
            let hi = v.iter().copied().fold(f64::NAN, f64::max);
            format!("{lo:.2}-{hi:.2}")
        };
        let by_lean = |inwards: bool| {
            let r: Vec<f64> = self
                .mlps
                .iter()
                .filter(|m| (m.0 < 0.0) == inwards)
                .map(|m| m.1)
                .collect();
            let mean = r.iter().sum::<f64>() / r.len().max(1) as f64;
            (r.len(), if r.is_empty() { f64::NAN } else { mean })
        };
        let ((n_in, mean_in), (n_out, mean_out)) = (by_lean(true), by_lean(false));
        let agreement = |k: usize| {
            let v = &self.agreement[k];
            100.0 * v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let objective = if agreement(2) < agreement(1) {
            passage(
                "cartpole_distill_regress_fewer",
                context! {
                    regress => format!("{:.2}", agreement(2)),
                    labels => format!("{:.2}", agreement(1)),
                },
            )?
        } else {
            passage(
                "cartpole_distill_regress_as_many",
                context! {
                    regress => format!("{:.2}", agreement(2)),
                    labels => format!("{:.2}", agreement(1)),
                },
            )?
        };
        passage(
            "cartpole_distill_leans",
            context! {
                same_pairs => self.same[0].to_string(),
                n => n.to_string(),
                spearman_pairs => range(0).to_string(),
                rho_pairs => format!("{:.3}", mean_rho(0)),
                same_fresh => self.same[1].to_string(),
                spearman_fresh => range(1).to_string(),
                rho_fresh => format!("{:.3}", mean_rho(1)),
                same_regress => self.same[2].to_string(),
                spearman_regress => range(2).to_string(),
                rho_regress => format!("{:.3}", mean_rho(2)),
                best => format!("{best:.1}"),
                n_in => n_in.to_string(),
                mean_in => format!("{mean_in:.1}"),
                n_out => n_out.to_string(),
                mean_out => format!("{mean_out:.1}"),
                objective => objective.to_string(),
            },
        )
    }
}

/// MNIST 0-3 and 0-9: the CNN baseline distilled into an IL tree of the task's settings,
/// beside the IL tree trained on the true labels.
pub(super) fn mnist_distill_study(run: &mut Run<'_>, md: &mut String) -> Result<(), TrainerError> {
    md.push_str(&passage("mnist_distill_intro", context! {})?);
    let mut figures = String::new();
    for task in [MnistTask::ZeroThree, MnistTask::ZeroNine] {
        let env = Task::Mnist(task);
        let teacher = run.trained(env, Kind::Cnn)?;
        let truth = run.trained(env, Kind::Il)?;
        let dataset = run.dataset(env)?;
        let epochs = teacher.history.len();
        let name = format!("distill__{env}__cnn{epochs}ep__il");
        let student = (Kind::Il, Objective::Preference);
        let cell = run.distilled(&name, env, &dataset, &teacher, student, None)?;
        md.push_str(&format!(
            "| {env} | {epochs}, {} | {:.2} | {:.3} | {} | {} |\n",
            pct(Some(teacher.accuracy_soft)),
            100.0 * cell.fidelity.pair_agreement,
            cell.fidelity.spearman,
            pct(Some(cell.fidelity.own_label_accuracy)),
            pct(Some(truth.accuracy_soft)),
        ));
        figures.push_str(&side_by_side(env, &format!("train__{env}__il"), &name));
    }
    md.push_str(&passage("mnist_distill_figures_intro", context! {})?);
    md.push_str(&figures);
    Ok(())
}

/// A table of the first nodes' heatmaps and traces of two trees' figure directories.
fn side_by_side(env: Task, truth: &str, distilled: &str) -> String {
    let mut s = format!("### {env}\n\n| node | IL tree on true labels ([tree](figures/{truth}/tree.svg)) | distilled from the CNN ([tree](figures/{distilled}/tree.svg)) |\n|---|---|---|\n");
    for k in 0..3 {
        s.push_str(&format!("| {k} | ![](figures/{truth}/node-{k}.png) ![](figures/{truth}/trace-node-{k}.png) | ![](figures/{distilled}/node-{k}.png) ![](figures/{distilled}/trace-node-{k}.png) |\n"));
    }
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::same_lean;

    #[test]
    fn leans_agree_by_sign() {
        assert!(same_lean(3.0, 12.0));
        assert!(same_lean(-0.5, -9.0));
        assert!(!same_lean(-0.5, 2.0));
        assert!(same_lean(0.0, 0.0));
    }
}
