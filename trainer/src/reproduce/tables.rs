//! The paper's tables: CartPole RL, MNIST RL and validation accuracy (ours beside the
//! paper's), and the compute time of every cell.

use std::path::Path;

use crate::env::cartpole::StartDistribution;
use crate::error::TrainerError;
use crate::escape::code_span;

use super::cells::{Kind, PpoReward, Run, Task};
use super::charts::{accuracy_series, write_chart, NamedCurve};
use super::paper;

pub(super) fn pct(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{:.2}", 100.0 * v))
}

/// The CartPole RL table (the paper's Table 1); returns each column's PPO curve (seed 0).
pub(super) fn cartpole_table(
    run: &mut Run<'_>,
    md: &mut String,
) -> Result<Vec<NamedCurve>, TrainerError> {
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
pub(super) type AccuracyRow = (Task, [Option<f64>; 5]);

/// The MNIST gridworld RL table; returns each task's validation accuracies (for the accuracy
/// table) and the accuracy curves it wrote.
pub(super) fn mnist_rl_table(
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
pub(super) fn beside_paper(ours: Option<f64>, paper: Option<f64>) -> String {
    format!(
        "{} ({})",
        pct(ours),
        paper.map_or("—".into(), |p| format!("{p}"))
    )
}

/// The MNIST validation accuracy table.
pub(super) fn mnist_accuracy_table(acc_rows: &[AccuracyRow], md: &mut String) {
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

/// The compute time of every cell.
pub(super) fn timings_section(run: &Run<'_>, md: &mut String) {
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
