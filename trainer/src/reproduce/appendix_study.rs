//! The paper's appendix comparisons on MNIST 0-3 (its Appendix C, figures only in the paper):
//! a classification tree trained on the digit labels beside the reward tree learned from
//! preferences; IL beside CRL leaves (with this project's and the reference code's CRL
//! settings); simple beside sophisticated nodes; CRL with the routing penalty over two temporal
//! windows beside unpenalised CRL. Each comparison is a table of node heatmaps side by side
//! with the numbers [`tree_look`](super::tree_look) reads off each tree, the paper's finding
//! and ours.

use ddt_core::RewardTree;
use ddt_learn::classify::{evaluate_classifier, labelled_split, ClassScores};
use ddt_learn::config::ModelConfig;
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::pairs::evaluate_rewards;
use ddt_learn::train_config::Objective;
use ddt_learn::train_config::{model_features, TrainConfig};
use minijinja::context;
use serde::{Deserialize, Serialize};

use crate::error::TrainerError;
use crate::recipes::{self, GridworldDataConfig, MnistTask};

use super::cells::{Kind, Run, Task, TrainedCell};
use super::prose::passage;
use super::tables::pct;
use super::tree_look::{look, TreeLook};

/// The routing penalty's strengths for the window comparison: the paper gives lambda only for
/// its Atari trees (0.05); 1 is a strong one (the penalty then weighs about as much as the
/// Bradley-Terry loss).
const WINDOW_PENALTIES: [f32; 2] = [0.05, 1.0];
/// The temporal windows: pairs of single states, and pairs of 50-state demonstrations.
const WINDOWS: [usize; 2] = [1, 50];
/// At most this many (train, validation) pairs of 50-state snippets (600,000 training states,
/// twice the tables' dataset).
const LONG_WINDOW_PAIRS: (usize, usize) = (6_000, 1_000);
/// The sophisticated nodes of the comparison: one 3x3 filter, stride 1, LeakyReLU, linear.
const CONV: (usize, usize, usize) = (1, 3, 1);

const ENV: Task = Task::Mnist(MnistTask::ZeroThree);

/// The classification tree's cell: its training and its held-out scores.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ClassifierCell {
    trained: TrainedCell,
    held_out: ClassScores,
    /// Its epoch limit and training images.
    epochs: usize,
    train_rows: usize,
    seconds: f64,
}

/// A tree of the comparisons: a table row's label, its figures directory and what it shows.
#[derive(Clone)]
struct Shown {
    label: String,
    figures: String,
    look: TreeLook,
    accuracy: String,
    seconds: f64,
}

/// Writes the appendix section (MNIST 0-3; its cells are trained here unless done).
pub(super) fn appendix_study(run: &mut Run<'_>, md: &mut String) -> Result<(), TrainerError> {
    let dataset = run.dataset(ENV)?;
    md.push_str(&passage("appendix_intro", context! {})?);
    let reward_tree = shown_trained(
        run,
        &dataset,
        Kind::Il,
        "train__mnist-0-3__il",
        "reward tree (IL, preferences)",
    )?;
    classification_vs_reward(run, md, &dataset, &reward_tree)?;
    il_vs_crl(run, md, &dataset, &reward_tree)?;
    simple_vs_sophisticated(run, md, &dataset, &reward_tree)?;
    penalty_windows(run, md, &dataset)?;
    Ok(())
}

fn read_tree(run: &Run<'_>, cell: &TrainedCell) -> Result<RewardTree, TrainerError> {
    Ok(ddt_core::io::read_tree_file(
        &run.out.join(&cell.model_file),
    )?)
}

/// The tables' `kind` tree (cell `name`) as a row.
fn shown_trained(
    run: &mut Run<'_>,
    dataset: &PreferenceDataset,
    kind: Kind,
    name: &str,
    label: &str,
) -> Result<Shown, TrainerError> {
    let cell = run.trained(ENV, kind)?;
    shown(run, dataset, &cell, name, label)
}

/// A trained cell as a row, its accuracy the validation preference accuracy.
fn shown(
    run: &Run<'_>,
    dataset: &PreferenceDataset,
    cell: &TrainedCell,
    name: &str,
    label: &str,
) -> Result<Shown, TrainerError> {
    Ok(Shown {
        label: label.into(),
        figures: format!("figures/{name}"),
        look: look(&read_tree(run, cell)?, dataset)?,
        accuracy: format!(
            "pref. {} / {}",
            pct(Some(cell.accuracy_soft)),
            pct(cell.accuracy_argmax)
        ),
        seconds: cell.seconds,
    })
}

/// An extra column of a comparison table: its heading and each row's cell.
type Column<'a> = (&'a str, &'a dyn Fn(&Shown) -> String);

/// "pref. soft / argmax" of `cell`'s tree on `dataset`'s (the tables') validation pairs.
fn accuracy_on_tables_pairs(
    run: &Run<'_>,
    cell: &TrainedCell,
    dataset: &PreferenceDataset,
) -> Result<String, TrainerError> {
    let pairs = dataset.pair_indices(Split::Validation);
    let s = evaluate_rewards(
        &read_tree(run, cell)?,
        dataset,
        &pairs,
        &model_features(dataset),
    )?;
    Ok(format!(
        "pref. {} / {}",
        pct(Some(s.soft.accuracy)),
        pct(s.argmax.map(|a| a.accuracy))
    ))
}

/// The side-by-side table of `rows`, with `extra` columns per row.
fn table(md: &mut String, rows: &[Shown], extra: &[Column<'_>]) {
    let n = rows.first().map_or(0, |r| r.look.smoothness.len());
    let nodes: Vec<String> = (0..n).map(|i| format!("node {i}")).collect();
    let heads: Vec<&str> = extra.iter().map(|(h, _)| *h).collect();
    md.push_str(&format!(
        "| tree | {} | accuracy soft / argmax (%): pref(erence), class(ification) | leaf values | digit → leaf | smooth | {}train s |\n|{}\n",
        nodes.join(" | "),
        heads.iter().map(|h| format!("{h} | ")).collect::<String>(),
        "---|".repeat(n + 6 + extra.len())
    ));
    for r in rows {
        let images: Vec<String> = (0..n)
            .map(|i| format!("![{} node {i}]({}/node-{i}.png)", r.label, r.figures))
            .collect();
        let cells: Vec<String> = extra.iter().map(|(_, f)| f(r)).collect();
        md.push_str(&format!(
            "| {} ([figures]({})) | {} | {} | {} | {} | {:.2} | {}{:.1} |\n",
            r.label,
            r.figures,
            images.join(" | "),
            r.accuracy,
            r.look.leaf_value_list(),
            r.look.digit_routes(),
            r.look.mean_smoothness(),
            cells.iter().map(|c| format!("{c} | ")).collect::<String>(),
            r.seconds
        ));
    }
    md.push('\n');
}

/// Each row's synthetic traces side by side (held-out states that reach each node, sorted by
/// p(left)).
fn traces_table(md: &mut String, rows: &[Shown]) {
    let n = rows.first().map_or(0, |r| r.look.smoothness.len());
    let nodes: Vec<String> = (0..n).map(|i| format!("node {i} trace")).collect();
    md.push_str(&format!(
        "| tree | {} |\n|{}\n",
        nodes.join(" | "),
        "---|".repeat(n + 1)
    ));
    for r in rows {
        let images: Vec<String> = (0..n)
            .map(|i| format!("![{} trace {i}]({}/trace-node-{i}.png)", r.label, r.figures))
            .collect();
        md.push_str(&format!("| {} | {} |\n", r.label, images.join(" | ")));
    }
    md.push('\n');
}

/// A tree of the tables' MNIST 0-3 settings trained as `tweak` changes them, cell `name`.
fn variant(
    run: &mut Run<'_>,
    name: &str,
    dataset: &PreferenceDataset,
    kind: Kind,
    tweak: impl FnOnce(&mut ModelConfig, &mut TrainConfig),
) -> Result<TrainedCell, TrainerError> {
    run.cell(name, |run| {
        let (mut model, mut config) = run.model_config(dataset, kind)?;
        tweak(&mut model, &mut config);
        run.train_model(name, ENV, dataset, &model, &config, None)
    })
}

fn classification_vs_reward(
    run: &mut Run<'_>,
    md: &mut String,
    dataset: &PreferenceDataset,
    reward_tree: &Shown,
) -> Result<(), TrainerError> {
    let name = "classify__mnist-0-3__crl";
    let cell: ClassifierCell = run.cell(name, |run| {
        let (model, mut config) = run.model_config(dataset, Kind::Crl)?;
        config.objective = Objective::Classification;
        let rows = labelled_split(dataset)?;
        same_steps(
            &mut config,
            dataset.pair_indices(Split::Train).len(),
            rows.train.len(),
        );
        let trained = run.train_model(name, ENV, dataset, &model, &config, None)?;
        let tree = read_tree(run, &trained)?;
        let held_out =
            evaluate_classifier(&tree, dataset, &rows.validation, &model_features(dataset))?;
        Ok(ClassifierCell {
            epochs: config.epochs,
            train_rows: rows.train.len(),
            seconds: trained.seconds,
            trained,
            held_out,
        })
    })?;
    let s = &cell.held_out;
    let classifier = Shown {
        label: "classification tree (digit labels)".into(),
        figures: format!("figures/{name}"),
        look: look(&read_tree(run, &cell.trained)?, dataset)?,
        accuracy: format!(
            "class. {:.2} / {:.2}",
            100.0 * s.accuracy_soft,
            100.0 * s.accuracy_argmax
        ),
        seconds: cell.seconds,
    };
    md.push_str(&passage(
        "appendix_classifier_intro",
        context! {
            epochs => cell.epochs.to_string(),
            train_images => cell.train_rows.to_string(),
        },
    )?);
    let agreement = reward_tree.look.heatmap_agreement(&classifier.look);
    let rows = [reward_tree.clone(), classifier];
    table(md, &rows, &[]);
    traces_table(md, &rows);
    let classifier = &rows[1];
    md.push_str(&passage(
        "appendix_classifier_verdict",
        context! {
            accuracy_soft => format!("{:.2}", 100.0 * s.accuracy_soft),
            images => s.rows.to_string(),
            accuracy_argmax => format!("{:.2}", 100.0 * s.accuracy_argmax),
            digit_leaves_classifier => classifier.look.digit_leaves().to_string(),
            digit_leaves_reward => rows[0].look.digit_leaves().to_string(),
            agreement => agreement.iter().map(|a| format!("{a:.2}")).collect::<Vec<_>>().join(", "),
            smoothness_reward => format!("{:.2}", rows[0].look.mean_smoothness()),
            smoothness_classifier => format!("{:.2}", classifier.look.mean_smoothness()),
        },
    )?);
    Ok(())
}

/// Scales `config`'s epochs and patience so that training on `rows` labelled states takes as
/// many Adam steps as training on `pairs` pairs does (batches of `batch_pairs` either way).
fn same_steps(config: &mut TrainConfig, pairs: usize, rows: usize) {
    let steps = |n: usize| n.div_ceil(config.batch_pairs.max(1)).max(1) as f64;
    let scale = steps(pairs) / steps(rows);
    let scaled = |n: usize| ((n as f64 * scale).round() as usize).max(1);
    (config.epochs, config.patience) = (scaled(config.epochs), scaled(config.patience));
}

fn il_vs_crl(
    run: &mut Run<'_>,
    md: &mut String,
    dataset: &PreferenceDataset,
    reward_tree: &Shown,
) -> Result<(), TrainerError> {
    let crl = shown_trained(
        run,
        dataset,
        Kind::Crl,
        "train__mnist-0-3__crl",
        "CRL, this project's settings",
    )?;
    let cell = super::crl_reference::reference_tree_cell(run)?;
    let mut reference = shown(
        run,
        dataset,
        &cell,
        "train__mnist-0-3-reference__crl",
        "CRL, the reference code's settings (seed 0)",
    )?;
    // Scored on the tables' validation pairs (its own are the reference's 100).
    reference.accuracy = accuracy_on_tables_pairs(run, &cell, dataset)?;
    md.push_str(&passage("appendix_leaves_intro", context! {})?);
    let rows = [reward_tree.clone(), crl, reference];
    let similarity = |r: &Shown| format!("{:.2}", r.look.node_similarity());
    let distributions = |r: &Shown| leaf_distributions(&r.look);
    table(
        md,
        &rows,
        &[
            ("node similarity", &similarity),
            ("leaf distributions", &distributions),
        ],
    );
    let specialised = |r: &Shown| {
        format!(
            "{} (leaf values {}: {} distinct; node similarity {:.2})",
            r.look.digit_leaves(),
            r.look.leaf_value_list(),
            r.look.distinct_leaf_values(),
            r.look.node_similarity()
        )
    };
    md.push_str(&passage(
        "appendix_leaves_verdict",
        context! {
            il => specialised(&rows[0]).to_string(),
            crl => specialised(&rows[1]).to_string(),
            crl_reference => specialised(&rows[2]).to_string(),
        },
    )?);
    Ok(())
}

/// Each leaf's distribution, "(0.01 0.02 0.10 0.87); ...".
fn leaf_distributions(look: &TreeLook) -> String {
    look.leaf_distributions
        .iter()
        .map(|q| {
            let v: Vec<String> = q.iter().map(|x| format!("{x:.2}")).collect();
            format!("({})", v.join(" "))
        })
        .collect::<Vec<_>>()
        .join("; ")
}

fn simple_vs_sophisticated(
    run: &mut Run<'_>,
    md: &mut String,
    dataset: &PreferenceDataset,
    reward_tree: &Shown,
) -> Result<(), TrainerError> {
    let name = "train__mnist-0-3__il-conv3";
    let cell = variant(run, name, dataset, Kind::Il, |model, _| {
        if let ModelConfig::Ddt(tree) = model {
            tree.node = ddt_learn::presets::sophisticated_node(CONV.0, CONV.1, CONV.2);
        }
    })?;
    let conv = shown(
        run,
        dataset,
        &cell,
        name,
        "IL, sophisticated nodes (3x3 conv)",
    )?;
    md.push_str(&passage("appendix_nodes_intro", context! {})?);
    let rows = [reward_tree.clone(), conv];
    table(md, &rows, &[]);
    md.push_str(&passage(
        "appendix_nodes_verdict",
        context! {
            accuracy_simple => rows[0].accuracy.to_string(),
            accuracy_sophisticated => rows[1].accuracy.to_string(),
            digit_leaves_simple => rows[0].look.digit_leaves().to_string(),
            digit_leaves_sophisticated => rows[1].look.digit_leaves().to_string(),
            smoothness_simple => format!("{:.2}", rows[0].look.mean_smoothness()),
            smoothness_sophisticated => format!("{:.2}", rows[1].look.mean_smoothness()),
        },
    )?);
    Ok(())
}

/// MNIST 0-3's dataset with snippets of `window` states (pairs at this scale; at most
/// [`LONG_WINDOW_PAIRS`] for long snippets).
fn window_dataset(run: &mut Run<'_>, window: usize) -> Result<PreferenceDataset, TrainerError> {
    let task = MnistTask::ZeroThree;
    let mut c = if run.sizes.data_fast {
        GridworldDataConfig::fast(task)
    } else {
        GridworldDataConfig::paper(task)
    };
    c.trajectory_len = window;
    // One state from one cell would make every pair a tie.
    c.independent_starts = window == 1;
    if window > task.grid_size() {
        c.train_pairs = c.train_pairs.min(LONG_WINDOW_PAIRS.0);
        c.validation_pairs = c.validation_pairs.min(LONG_WINDOW_PAIRS.1);
    }
    if let Some((t, v)) = run.sizes.pairs {
        (c.train_pairs, c.validation_pairs) = (t, v);
    }
    let images = run.images;
    run.data_file(&format!("{ENV}-window{window}"), || {
        recipes::gridworld(&c, images, 0)
    })
}

fn penalty_windows(
    run: &mut Run<'_>,
    md: &mut String,
    dataset: &PreferenceDataset,
) -> Result<(), TrainerError> {
    let mut rows = vec![shown_trained(
        run,
        dataset,
        Kind::Crl,
        "train__mnist-0-3__crl",
        "CRL, window 5 (the tables'), no penalty",
    )?];
    for window in WINDOWS {
        let data = window_dataset(run, window)?;
        for lambda in [0.0, WINDOW_PENALTIES[0], WINDOW_PENALTIES[1]] {
            let suffix = match lambda {
                0.0 => "crl".to_string(),
                l if l == WINDOW_PENALTIES[0] => "crl-penalty".to_string(),
                l => format!("crl-penalty{l}"),
            };
            let name = format!("train__{ENV}-window{window}__{suffix}");
            let cell = variant(run, &name, &data, Kind::Crl, |_, config| {
                config.penalty_lambda = lambda;
            })?;
            let mut row = shown(
                run,
                dataset,
                &cell,
                &name,
                &format!("CRL, window {window}, λ = {lambda}"),
            )?;
            // Accuracy on the tables' validation pairs, comparable across windows.
            row.accuracy = accuracy_on_tables_pairs(run, &cell, dataset)?;
            rows.push(row);
        }
    }
    md.push_str(&passage(
        "appendix_windows_intro",
        context! {
            penalty_low => WINDOW_PENALTIES[0].to_string(),
            penalty_high => WINDOW_PENALTIES[1].to_string(),
            train_pairs => LONG_WINDOW_PAIRS.0.to_string(),
            validation_pairs => LONG_WINDOW_PAIRS.1.to_string(),
        },
    )?);
    let shares = |r: &Shown| {
        let v: Vec<String> = r
            .look
            .leaf_shares()
            .iter()
            .map(|s| format!("{:.0}%", 100.0 * s))
            .collect();
        v.join(" / ")
    };
    table(md, &rows, &[("leaf shares", &shares)]);
    let smooth = |i: usize| rows[i].look.mean_smoothness();
    let values = |i: usize| rows[i].look.distinct_leaf_values();
    let per_window = |k: usize| {
        let i = 1 + 3 * k;
        let three = |f: &dyn Fn(usize) -> String| format!("{} / {} / {}", f(i), f(i + 1), f(i + 2));
        format!(
            "window {}: heatmap smoothness {}, distinct leaf argmax values {}",
            WINDOWS[k],
            three(&|i| format!("{:.2}", smooth(i))),
            three(&|i| values(i).to_string())
        )
    };
    md.push_str(&passage(
        "appendix_windows_verdict",
        context! {
            penalty_low => WINDOW_PENALTIES[0].to_string(),
            penalty_high => WINDOW_PENALTIES[1].to_string(),
            windows_low => per_window(0).to_string(),
            windows_high => per_window(1).to_string(),
            smoothness_unpenalised => format!("{:.2}", smooth(0)),
        },
    )?);
    Ok(())
}
