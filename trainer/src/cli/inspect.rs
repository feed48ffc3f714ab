//! `ddt-train eval`, `explain`, `export` and `inspect`: reading trained models.

use std::path::PathBuf;

use anyhow::{Context, Result};
use ddt_learn::run_dir::RunDir;

use ddt_learn::dataset::file::read_dataset;
use ddt_learn::dataset::Split;
use ddt_learn::pairs::{evaluate_rewards, StateRewards};
use ddt_learn::train_config::model_features;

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
            .join(RunDir::EXPLAIN)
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
        RunDir::new(&from).tree()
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

/// `inspect`: a tree's structure, or a model's outputs on the states of a file.
pub(crate) fn inspect(path: PathBuf, state: Option<PathBuf>) -> Result<()> {
    match state {
        Some(state) => inspect_states(&path, &state),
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

/// The states of a `--state` file: one JSON array of numbers, or an array of such arrays.
/// Returns the states and whether the file held a single one.
fn read_states(state: &std::path::Path) -> Result<(Vec<Vec<f32>>, bool)> {
    let len = std::fs::metadata(state)
        .with_context(|| format!("reading {}", state.display()))?
        .len();
    anyhow::ensure!(
        len <= 64 << 20,
        "{}: expected a state file of at most 64 MiB, found {len} bytes",
        state.display()
    );
    let text =
        std::fs::read_to_string(state).with_context(|| format!("reading {}", state.display()))?;
    if let Ok(one) = serde_json::from_str::<Vec<f32>>(&text) {
        return Ok((vec![one], true));
    }
    let many: Vec<Vec<f32>> = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: expected a JSON array of numbers (one state) or an array of such arrays",
            state.display()
        )
    })?;
    Ok((many, false))
}

/// `inspect --state`: per state, a tree's soft and argmax reward, argmax leaf, p(left) per node
/// and path probability per leaf, or a baseline's reward; one JSON object, or an array of them
/// for a file of several states.
fn inspect_states(path: &std::path::Path, state: &std::path::Path) -> Result<()> {
    let (states, single) = read_states(state)?;
    let fit = |i: usize| {
        format!(
            "{} (state {i}): the state does not fit the model",
            state.display()
        )
    };
    let outputs: Vec<serde_json::Value> = if ddt_learn::snapshot::is_model_file(path)? {
        let scorer = load_scorer(path)?;
        let mut out = Vec::with_capacity(states.len());
        for (i, s) in states.iter().enumerate() {
            let row = ndarray::ArrayView2::from_shape((1, s.len()), s).with_context(|| fit(i))?;
            let (soft, _) = scorer.rewards(row).with_context(|| fit(i))?;
            out.push(serde_json::json!({ "reward": soft[0] }));
        }
        out
    } else {
        let tree = ddt_core::io::read_tree_file(path)?;
        let mut buffers = tree.buffers();
        let mut out = Vec::with_capacity(states.len());
        for (i, s) in states.iter().enumerate() {
            let o = tree
                .forward_state(s, &mut buffers)
                .with_context(|| fit(i))?;
            out.push(serde_json::json!({
                "soft_reward": o.soft_reward,
                "argmax_reward": o.argmax_reward,
                "argmax_leaf": o.argmax_leaf,
                "routing": buffers.routing(),
                "path": buffers.path(),
            }));
        }
        out
    };
    let json = if single {
        outputs.into_iter().next().unwrap_or_default()
    } else {
        serde_json::Value::Array(outputs)
    };
    println!("{json}");
    Ok(())
}
