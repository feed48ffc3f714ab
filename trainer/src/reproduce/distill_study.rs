//! What do the neural baselines reward? Each is distilled into a reward tree (`ddt-train
//! distill`'s recipe: the teacher's preference probability relabels the pairs, the tree trains
//! on them as any tree does) and the tree is read: on CartPole, the pole angle it prefers at the
//! track's edge beside the MLP's own and the MLP's out-of-distribution return; on MNIST, its
//! node heatmaps and traces beside those of the tree trained on the true labels.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::cells::{data_stem, Kind, Run, Task, TrainedCell};
use super::datasets_study::{out_of_distribution_cell, trees_and_mlps};
use super::tables::pct;
use crate::distill::{taught_dataset, Teacher};
use crate::env::cartpole::X_THRESHOLD;
use crate::error::TrainerError;
use crate::fresh_pairs::FreshPairs;
use crate::recipes::MnistTask;
use crate::rl::ppo::ReturnStats;
use crate::rl::reward_probe::{preferred_pole_angle, rewards_by_pole_angle};
use ddt_learn::config::ModelConfig;
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::distill::{fidelity, regression_targets, spearman, Fidelity};
use ddt_learn::train_config::model_features;
use ddt_learn::train_config::Objective;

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
    md.push_str(&format!("## What the MLP rewards reward: CartPole MLPs distilled into trees

Each of the {n} datasets' MLP reward (the section before last) teaches a CRL tree of the tables' settings (`ddt-train distill`). *Pairs*: the MLP's preference probability sigmoid(R_b - R_a) of each pair's summed rewards replaces the pair's label and the tree trains on those labels as any tree does, on the dataset's training pairs. *+ fresh*: as many pairs again of snippets from fresh random-policy episodes ({} per start, half started as usual and half at the track's edge), labelled by the MLP, so the tree also sees what the MLP rewards where the dataset has no states. *Regress*: the same states, but each state's reward is fit to the MLP's (mapped affinely onto the leaves' range [0, 1]) by squared error (`--objective regress`). Each cell: agreement (% of the dataset's validation pairs the tree orders as the MLP does) / Spearman correlation of per-state rewards on them / the tree's theta* (the pole angle it prefers at x = 2.4) / edge rho (Spearman correlation of the tree's and the MLP's rewards over the pole angles at x = 2.4). The tree figures are linked.

| data seed | MLP val. acc. (%) | MLP theta* | MLP OOD return | pairs | + fresh | + fresh, regress |
|---|---|---|---|---|---|---|
", run.sizes.fresh_episodes));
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
    md.push_str(&tally.reading(n));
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
    fn reading(&self, n: u64) -> String {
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
            format!("Regression agrees with the MLP on fewer pairs than training on the MLP's pair labels does (mean {:.2}% against {:.2}%, both with fresh pairs): the affine map puts the extreme rewards of the edge states at the ends of the leaves' range and squeezes the rest, and squared error spends the tree's few leaves on those states, so `distill` trains on pairs unless told otherwise.", agreement(2), agreement(1))
        } else {
            format!("Regression agrees with the MLP on as many pairs as training on its pair labels, or more (mean {:.2}% against {:.2}%, both with fresh pairs).", agreement(2), agreement(1))
        };
        format!(
            "\nThe tree's theta* leans as the MLP's does on {} of {n} datasets from the dataset's pairs (Spearman {}, mean edge rho {:.3}), on {} of {n} with fresh pairs from both starts (Spearman {}, mean edge rho {:.3}), and on {} of {n} regressing the same states (Spearman {}, mean edge rho {:.3}). The dataset's states come from the usual start only, so what an MLP rewards at the edge is an extrapolation that a tree fit to those states need not share; fresh snippets from the edge put those states into the teacher's labels. The best MLP return from the edge is {best:.1}: the {n_in} MLPs whose theta* leans inwards average {mean_in:.1}, the {n_out} leaning outwards {mean_out:.1}, so for the MLPs the lean does not separate the outcomes as it does for the trees trained on the labels. {objective}\n\n",
            self.same[0],
            range(0),
            mean_rho(0),
            self.same[1],
            range(1),
            mean_rho(1),
            self.same[2],
            range(2),
            mean_rho(2),
        )
    }
}

/// MNIST 0-3 and 0-9: the CNN baseline distilled into an IL tree of the task's settings,
/// beside the IL tree trained on the true labels.
pub(super) fn mnist_distill_study(run: &mut Run<'_>, md: &mut String) -> Result<(), TrainerError> {
    md.push_str("## What the CNN rewards reward: MNIST CNNs distilled into trees\n\nThe CNN baseline of each task teaches an IL tree of the task's settings on the dataset's pairs (as above, the CNN's preference probability is the label). Fidelity on the validation pairs: agreement with the CNN, Spearman rank correlation of per-state rewards, and the tree's accuracy on the dataset's own (true-reward) labels, beside the CNN's and the true-label IL tree's.\n\n| task | CNN: epochs, val. acc. (%) | distilled tree: agreement (%) | Spearman | accuracy on true labels (%) | IL tree on true labels: val. acc. (%) |\n|---|---|---|---|---|---|\n");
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
    md.push_str("\nNode heatmaps and traces, the tree trained on the true labels beside the tree distilled from the CNN (the first three nodes; every node in the linked tree figures). A node's left and right may be swapped between two trees: a heatmap's sign, not its position, says which digits it sends left.\n\n");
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
