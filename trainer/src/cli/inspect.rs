//! `ddt-train eval`, `explain`, `export` and `inspect`: reading trained models.

use std::path::PathBuf;

use anyhow::{Context, Result};

use ddt_learn::pairs::{evaluate_rewards, StateRewards};
use ddt_train::prefs::dataset::Split;
use ddt_train::prefs::file::read_dataset;
use ddt_train::train::model_features;

use super::args::*;

/// A tree file, a baseline's model file, or a run directory holding either, as a scorer.
pub(crate) fn load_scorer(path: &std::path::Path) -> Result<Box<dyn StateRewards>> {
    Ok(ddt_learn::snapshot::load_scorer(path)?)
}

/// `eval`: preference accuracy of a tree or a baseline on a dataset split.
pub(crate) fn eval(tree: PathBuf, data: PathBuf, split: SplitArg) -> Result<()> {
    let model = load_scorer(&tree)?;
    let dataset = read_dataset(&data)?;
    let split = match split {
        SplitArg::Train => Split::Train,
        SplitArg::Validation => Split::Validation,
    };
    let e = evaluate_rewards(
        model.as_ref(),
        &dataset,
        &dataset.pair_indices(split),
        &model_features(&dataset),
    )?;
    let argmax = e.argmax.map_or(String::new(), |a| {
        format!(
            "; argmax reward accuracy {:.2}% (ties {:.1}%)",
            100.0 * a.accuracy,
            100.0 * a.tie_rate
        )
    });
    println!(
        "{} pairs: soft reward accuracy {:.2}% (ties {:.1}%, Bradley-Terry loss {:.4}){argmax}",
        e.soft.pairs,
        100.0 * e.soft.accuracy,
        100.0 * e.soft.tie_rate,
        e.soft.loss
    );
    if let Some((teacher, fid)) = super::distill::recorded_fidelity(&tree) {
        println!(
            "distilled from {teacher}; recorded {}",
            super::distill::fidelity_line(&fid)
        );
    }
    Ok(())
}

/// `explain`: a tree's figures and traces.
pub(crate) fn explain(path: PathBuf, data: Option<PathBuf>, out: Option<PathBuf>) -> Result<()> {
    let tree = ddt_core::io::read_tree_file(&path)?;
    let dataset = data.as_deref().map(read_dataset).transpose()?;
    let out = out.unwrap_or_else(|| {
        path.parent()
            .unwrap_or(std::path::Path::new("."))
            .join("explain")
    });
    let files =
        ddt_train::figures::explain(&tree, dataset.as_ref(), &out, &path.display().to_string())?;
    for f in files {
        println!("{}", f.display());
    }
    Ok(())
}

/// `export`: a run's tree to a standalone file.
pub(crate) fn export(from: PathBuf, out: PathBuf) -> Result<()> {
    let src = if from.is_dir() {
        from.join("tree.json")
    } else {
        from
    };
    let tree = ddt_core::io::read_tree_file(&src)?;
    ddt_core::io::write_tree_file(&out, &tree)?;
    println!(
        "{} -> {} (depth {}, {} leaves)",
        src.display(),
        out.display(),
        tree.depth(),
        tree.n_leaves()
    );
    Ok(())
}

/// `inspect`: a tree's structure, or its outputs on one state.
pub(crate) fn inspect(path: PathBuf, state: Option<PathBuf>) -> Result<()> {
    match state {
        Some(state) => {
            let tree = ddt_core::io::read_tree_file(&path)?;
            let len = std::fs::metadata(&state)
                .with_context(|| format!("reading {}", state.display()))?
                .len();
            anyhow::ensure!(
                len <= 64 << 20,
                "{}: expected a state file of at most 64 MiB, found {len} bytes",
                state.display()
            );
            let values: Vec<f32> = serde_json::from_str(
                &std::fs::read_to_string(&state)
                    .with_context(|| format!("reading {}", state.display()))?,
            )
            .with_context(|| format!("{}: expected a JSON array of numbers", state.display()))?;
            let mut buffers = tree.buffers();
            let out = tree
                .forward_state(&values, &mut buffers)
                .with_context(|| format!("{}: the state does not fit the tree", state.display()))?;
            println!(
                "{}",
                serde_json::json!({
                    "soft_reward": out.soft_reward,
                    "argmax_reward": out.argmax_reward,
                    "argmax_leaf": out.argmax_leaf,
                    "routing": buffers.routing(),
                })
            );
            Ok(())
        }
        None => {
            let tree = ddt_core::io::read_tree_file(&path)?;
            print!("{}", tree.render_text());
            println!(
                "metadata: {}",
                serde_json::to_string_pretty(&tree.spec().metadata)?
            );
            Ok(())
        }
    }
}
