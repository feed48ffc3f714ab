//! `ddt-train distill`: a reward tree taught by another reward model. The teacher's reward of
//! every observation relabels the dataset's pairs (`ddt_learn::distill`); the relabelled
//! dataset is written beside the runs (so `train --resume` finds it) and trained on as `train`
//! would; the tree's fidelity to the teacher on the original dataset's validation pairs goes
//! into `fidelity.json` and the tree's metadata.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use ddt_learn::run_dir::RunDir;

use ddt_learn::dataset::file::{read_dataset_with_record, write_dataset};
use ddt_learn::distill::{fidelity, read_teacher_rewards, Fidelity};
use ddt_learn::snapshot::load_scorer;
use ddt_learn::train_config::model_features;
use ddt_train::distill::{taught_dataset, Teacher};
use ddt_train::fresh_pairs::FreshPairs;

use super::args::{DistillArgs, ModelArg, ObjectiveArg};
use super::train::run_train;

/// The file stem of `path` (for names of derived files).
fn stem(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "input".into(), |s| s.to_string_lossy().into_owned())
}

pub(crate) fn run_distill(a: DistillArgs) -> Result<()> {
    let mut train = a.train;
    anyhow::ensure!(
        train.resume.is_none(),
        "distill starts a new run; continue one with `ddt-train train --resume RUN`"
    );
    anyhow::ensure!(
        !train.classify,
        "distill teaches a reward tree; --classify trains a classification tree from the \
         dataset's labels: use `ddt-train train --classify`"
    );
    let regress = a.objective == ObjectiveArg::Regress;
    anyhow::ensure!(
        !regress || !matches!(train.settings.model, Some(ModelArg::Mlp | ModelArg::Cnn)),
        "--objective regress trains a tree (its leaves' reward range receives the teacher's \
         rewards): leave out --model or give --model ddt"
    );
    let data = train.data.clone().context("--data is required")?;
    let (dataset, record) = read_dataset_with_record(&data)?;
    let features = model_features(&dataset);
    let rows = dataset.observations.len();
    let scorer;
    let (teacher, teacher_path) = match (&a.teacher, &a.teacher_rewards) {
        (Some(model), _) => {
            scorer = load_scorer(model)?;
            (Teacher::Model(scorer.as_ref()), model.clone())
        }
        (None, Some(file)) => (
            Teacher::Rewards(read_teacher_rewards(file, rows)?),
            file.clone(),
        ),
        (None, None) => {
            anyhow::bail!("give the teacher: --teacher MODEL or --teacher-rewards FILE")
        }
    };
    let fresh = a.fresh_pairs.map(|pairs| FreshPairs {
        pairs,
        episodes_per_start: a.fresh_episodes,
        seed: train.settings.seed.unwrap_or(0),
    });
    let name = teacher_path.display().to_string();
    let taught = taught_dataset(&dataset, teacher, fresh, &features, &name)
        .with_context(|| format!("teacher {name} on {}", data.display()))?;
    std::fs::create_dir_all(&train.runs)
        .with_context(|| format!("creating {}", train.runs.display()))?;
    let fresh_tag = a
        .fresh_pairs
        .map_or(String::new(), |n| format!("__fresh{n}"));
    let taught_path = train.runs.join(format!(
        "{}__taught-by__{}{fresh_tag}.safetensors",
        stem(&data),
        stem(&teacher_path)
    ));
    write_dataset(&taught_path, &taught.dataset)?;
    eprintln!(
        "{} pairs relabelled by {name} -> {} (soft labels: the training summary's accuracy \
         counts only labels of exactly 0 or 1; the fidelity below is the measure)",
        taught.dataset.pairs.len(),
        taught_path.display()
    );
    train.data = Some(taught_path);
    let out = train.out.take();
    let run = run_train(train, regress.then_some(taught.rewards.as_slice()))?;
    let student = load_scorer(&run)?;
    let fid = fidelity(
        student.as_ref(),
        taught.original_rewards(),
        &dataset,
        &features,
    )?;
    let teacher = serde_json::json!({
        "teacher": name,
        "dataset": record,
        "objective": if regress { "regress" } else { "pairs" },
        "fresh_pairs": fresh,
        "fidelity": &fid,
    });
    write_fidelity(&run, &teacher, out.as_deref())?;
    println!("{}", fidelity_line(&fid));
    Ok(())
}

/// One line of fidelity numbers (also what `eval` prints for a distilled tree).
pub(crate) fn fidelity_line(f: &Fidelity) -> String {
    format!(
        "fidelity to the teacher on {} held-out pairs: agreement {:.2}%, Spearman {:.3} over {} states; accuracy on the dataset's own labels {:.2}%",
        f.pairs,
        100.0 * f.pair_agreement,
        f.spearman,
        f.states,
        100.0 * f.own_label_accuracy
    )
}

/// `fidelity.json` in the run, and the teacher and fidelity in the metadata of the run's tree
/// (or model.json) and of its `--out` copy.
fn write_fidelity(run: &Path, teacher: &serde_json::Value, out: Option<&Path>) -> Result<()> {
    let run = RunDir::new(run);
    let path = run.fidelity();
    ddt_core::io::write_atomic(&path, serde_json::to_string_pretty(teacher)?.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    let tree_path = run.tree();
    let copies: Vec<PathBuf> = std::iter::once(tree_path.clone())
        .chain(out.map(Path::to_path_buf))
        .collect();
    if tree_path.is_file() {
        let mut tree = ddt_core::io::read_tree_file(&tree_path)?;
        tree.metadata_mut()
            .insert("distilled_from".into(), teacher.clone());
        for p in copies {
            ddt_core::io::write_tree_file(&p, &tree)?;
        }
    } else if let Some(out) = out {
        std::fs::copy(run.model(), out)
            .with_context(|| format!("copying the model to {}", out.display()))?;
    }
    Ok(())
}

/// The fidelity a distilled model records: `fidelity.json` of a run directory, or the
/// `distilled_from` metadata of a tree file; `None` for models that were not distilled.
pub(crate) fn recorded_fidelity(path: &Path) -> Option<(String, Fidelity)> {
    let record: serde_json::Value = if path.is_dir() {
        serde_json::from_slice(&std::fs::read(RunDir::new(path).fidelity()).ok()?).ok()?
    } else {
        let tree = ddt_core::io::read_tree_file(path).ok()?;
        tree.spec().metadata.get("distilled_from")?.clone()
    };
    let teacher = record.get("teacher")?.as_str()?.to_string();
    let fid = serde_json::from_value(record.get("fidelity")?.clone()).ok()?;
    Some((teacher, fid))
}
