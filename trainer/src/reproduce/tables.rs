//! The paper's tables: CartPole RL, MNIST RL and validation accuracy (ours beside the
//! paper's), and the compute time of every cell.

use std::path::Path;

use minijinja::context;

use crate::env::cartpole::StartDistribution;
use crate::error::TrainerError;
use crate::escape::code_span;

use super::cells::{Kind, PpoReward, Run, Task};
use super::charts::{accuracy_series, write_chart, NamedCurve};
use super::paper;
use super::prose::passage;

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
    md.push_str(&passage(
        "cartpole_rl_intro",
        context! {
            steps => run.sizes.ppo_steps.to_string(),
            seeds => run.sizes.ppo_seeds.to_string(),
            episodes => run.sizes.episodes.to_string(),
        },
    )?);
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
    md.push_str(&passage("cartpole_tree_note", context! {})?);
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
    md.push_str(&passage(
        "mnist_rl_intro",
        context! { grids => run.sizes.grids.to_string() },
    )?);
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
        md.push_str(&paper_row(env, &ours, &paper));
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
    md.push_str(&passage("mnist_rl_notes", context! {})?);
    md.push_str(&passage(
        "mnist_cnn_epochs",
        context! { epochs => format!("{}", cnn_epochs.join(", ")) },
    )?);
    Ok((acc_rows, curve_files))
}

/// "ours (paper's)" for a table cell: our fraction as a percentage, the paper's percentage or
/// "—" where it reports none.
pub(super) fn beside_paper(ours: Option<f64>, paper: Option<f64>) -> String {
    format!(
        "{} ({})",
        pct(ours),
        paper.map_or("—".into(), |p| p.to_string())
    )
}

/// A table row: the task, then each of our numbers beside the paper's.
fn paper_row(env: Task, ours: &[Option<f64>], paper: &[Option<f64>]) -> String {
    let cells: Vec<String> = ours
        .iter()
        .zip(paper)
        .map(|(o, p)| beside_paper(*o, *p))
        .collect();
    format!("| {env} | {} |\n", cells.join(" | "))
}

/// The MNIST validation accuracy table.
pub(super) fn mnist_accuracy_table(
    acc_rows: &[AccuracyRow],
    md: &mut String,
) -> Result<(), TrainerError> {
    md.push_str(&passage("mnist_accuracy_intro", context! {})?);
    for ((env, ours), (_, paper)) in acc_rows.iter().zip(paper::MNIST_ACCURACY) {
        md.push_str(&paper_row(*env, ours, &paper));
    }
    Ok(())
}

/// The compute time of every cell.
pub(super) fn timings_section(run: &Run<'_>, md: &mut String) -> Result<(), TrainerError> {
    md.push_str(&passage("timings_intro", context! {})?);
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
    Ok(())
}
