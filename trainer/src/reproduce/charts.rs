//! The figures section (training and PPO curves, links to every tree's explanation) and how
//! charts and text files are written.

use std::path::Path;

use ddt_learn::metrics::EpochMetrics;

use crate::error::TrainerError;
use crate::plot::{line_chart, line_chart_png, Series};

use super::cells::{io, Kind, Run, Task};
use super::scale::Experiments;

/// A named learning curve: (environment steps, return) points.
pub(super) type NamedCurve = (String, Vec<(f64, f64)>);

/// Validation accuracy per epoch, soft and (for trees) argmax, in percent.
pub(super) fn accuracy_series(history: &[EpochMetrics]) -> [Series<'static>; 2] {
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

/// The figures section: training and PPO curves, links to every tree's explanation.
pub(super) fn figures_section(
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

/// A chart as `<stem>.svg` and `<stem>.png` under `out`.
pub(super) fn write_chart(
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

pub(super) fn write_text(path: &Path, text: &str) -> Result<(), TrainerError> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(io(d))?;
    }
    ddt_core::io::write_atomic(path, text.as_bytes()).map_err(io(path))
}
