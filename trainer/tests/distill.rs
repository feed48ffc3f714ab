//! `ddt-train distill` end to end at toy sizes: a CartPole tree taught by another tree and by a
//! file of per-state rewards; bad teachers are named errors that leave nothing behind.
#![allow(missing_docs, clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use ddt_learn::dataset::file::read_dataset;
use ddt_learn::distill::teacher_rewards_bytes;

mod common;

use common::{ok, refused};

fn fresh(name: &str) -> PathBuf {
    common::fresh("distill", name)
}

fn fidelity_of(runs: &Path) -> serde_json::Value {
    let run = std::fs::read_dir(runs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir())
        .unwrap();
    serde_json::from_str(&std::fs::read_to_string(run.join("fidelity.json")).unwrap()).unwrap()
}

const FAST: [&str; 4] = ["--preset", "fast", "--progress", "none"];

/// `cp.safetensors` (fast CartPole data) and `teacher.json`, a tree trained on it, in `dir`.
fn teacher_and_data(dir: &Path) {
    common::cartpole_data(dir, "cp.safetensors");
    let mut args = vec!["train", "--data", "cp.safetensors", "--out", "teacher.json"];
    args.extend(FAST);
    ok(&args, dir);
}

/// `distill --teacher teacher.json --data cp.safetensors` with `extra` and the fast preset.
fn distill_args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "distill",
        "--teacher",
        "teacher.json",
        "--data",
        "cp.safetensors",
    ];
    args.extend(extra);
    args.extend(FAST);
    args
}

#[test]
fn a_tree_learns_from_a_teacher_tree_and_records_its_fidelity() {
    let dir = fresh("tree");
    common::cartpole_data(&dir, "cp.safetensors");
    let mut args = vec![
        "train",
        "--data",
        "cp.safetensors",
        "--out",
        "teacher.json",
        "--runs",
        "t",
    ];
    args.extend(FAST);
    ok(&args, &dir);
    let args = distill_args(&["--out", "student.json"]);
    let out = ok(&args, &dir);
    assert!(
        out.contains("fidelity to the teacher on 100 held-out pairs"),
        "{out}"
    );
    let fid = fidelity_of(&dir.join("runs"));
    assert_eq!(fid["teacher"], "teacher.json");
    let agreement = fid["fidelity"]["pair_agreement"].as_f64().unwrap();
    assert!(agreement > 0.7, "{fid}");
    assert!(dir
        .join("runs/cp__taught-by__teacher.safetensors")
        .is_file());
    let student = std::fs::read_to_string(dir.join("student.json")).unwrap();
    let student: serde_json::Value = serde_json::from_str(&student).unwrap();
    assert_eq!(
        student["metadata"]["distilled_from"]["fidelity"],
        fid["fidelity"]
    );
    let eval = ok(&["eval", "student.json", "--data", "cp.safetensors"], &dir);
    assert!(
        eval.contains("distilled from teacher.json; recorded fidelity"),
        "{eval}"
    );
}

#[test]
fn per_state_rewards_from_a_file_teach_and_bad_files_are_named() {
    let dir = fresh("file");
    common::cartpole_data(&dir, "cp.safetensors");
    let data = read_dataset(&dir.join("cp.safetensors")).unwrap();
    // A user's reward: prefer an upright pole (the observation's third value).
    let rewards: Vec<f32> = (0..data.observations.len())
        .map(|r| -data.observations.row(r)[2].abs())
        .collect();
    std::fs::write(
        dir.join("r.safetensors"),
        teacher_rewards_bytes(&rewards).unwrap(),
    )
    .unwrap();
    let mut args = vec![
        "distill",
        "--teacher-rewards",
        "r.safetensors",
        "--data",
        "cp.safetensors",
    ];
    args.extend(FAST);
    ok(&args, &dir);
    let fid = fidelity_of(&dir.join("runs"));
    assert!(fid["fidelity"]["spearman"].as_f64().unwrap() > 0.0, "{fid}");

    let bad = fresh("bad");
    std::fs::copy(dir.join("cp.safetensors"), bad.join("cp.safetensors")).unwrap();
    let short = teacher_rewards_bytes(&rewards[1..]).unwrap();
    std::fs::write(bad.join("short.safetensors"), short).unwrap();
    let mut nan = rewards.clone();
    nan[7] = f32::NAN;
    std::fs::write(
        bad.join("nan.safetensors"),
        teacher_rewards_bytes(&nan).unwrap(),
    )
    .unwrap();
    std::fs::write(
        bad.join("image.json"),
        include_str!("../../shared/tests/fixtures/image_depth1_il_normalized.json"),
    )
    .unwrap();
    let n = rewards.len();
    for (teacher, file, found) in [
        (
            "--teacher-rewards",
            "short.safetensors",
            format!("shape [{n}]"),
        ),
        (
            "--teacher-rewards",
            "nan.safetensors",
            "reward of observation 7".to_string(),
        ),
        (
            "--teacher",
            "image.json",
            "states matching the tree's input".to_string(),
        ),
    ] {
        let mut args = vec!["distill", teacher, file, "--data", "cp.safetensors"];
        args.extend(FAST);
        let err = refused(&args, &bad);
        assert!(err.contains(file) && err.contains(&found), "{err}");
        assert!(!bad.join("runs").exists(), "nothing written after {file}");
    }
}

#[test]
fn fresh_pairs_from_both_starts_join_the_teacher_labelled_training_pairs() {
    let dir = fresh("fresh");
    teacher_and_data(&dir);
    let args = distill_args(&[
        "--fresh-pairs",
        "150",
        "--fresh-episodes",
        "3",
        "--runs",
        "d",
    ]);
    ok(&args, &dir);
    let data = read_dataset(&dir.join("cp.safetensors")).unwrap();
    let taught = read_dataset(&dir.join("d/cp__taught-by__teacher__fresh150.safetensors")).unwrap();
    // 3 episodes of 200 states from each start, 150 more training pairs.
    assert_eq!(
        taught.observations.len(),
        data.observations.len() + 2 * 3 * 200
    );
    assert_eq!(taught.pairs.len(), data.pairs.len() + 150);
    let added = &taught.pairs[data.pairs.len()..];
    assert!(added
        .iter()
        .all(|p| p.split == ddt_learn::dataset::Split::Train));
    // The edge start's episodes begin at x in [2.35, 2.45]; the usual ones near 0.
    let first_of_episode = |e: usize| taught.observations.row(data.observations.len() + 200 * e)[0];
    for e in 0..3 {
        assert!(first_of_episode(e).abs() <= 0.05, "{}", first_of_episode(e));
        assert!((2.35..=2.45).contains(&first_of_episode(3 + e)));
    }
    // Labelled by the teacher (its preference probability), not left at 0.5 or by the truth.
    assert!(added.iter().any(|p| (p.label - 0.5).abs() > 0.01));
    let fid = fidelity_of(&dir.join("d"));
    assert_eq!(fid["fresh_pairs"]["pairs"], 150);
    assert_eq!(fid["fresh_pairs"]["episodes_per_start"], 3);

    // Fresh pairs need the CartPole simulator and a teacher that can score new states.
    let mut other = data.clone();
    other.meta.environment = "my-env".into();
    ddt_learn::dataset::file::write_dataset(&dir.join("other.safetensors"), &other).unwrap();
    let mut args = vec![
        "distill",
        "--teacher",
        "teacher.json",
        "--data",
        "other.safetensors",
        "--fresh-pairs",
        "10",
        "--runs",
        "never",
    ];
    args.extend(FAST);
    let err = refused(&args, &dir);
    assert!(
        err.contains("CartPole dataset") && err.contains("my-env"),
        "{err}"
    );
    assert!(!dir.join("never").exists());
    // Sizes are bounded before anything is allocated.
    let args = distill_args(&["--fresh-pairs", "1000000000000", "--runs", "never"]);
    let err = refused(&args, &dir);
    assert!(
        err.contains("1 to 1000000") && err.contains("1000000000000"),
        "{err}"
    );
    assert!(!dir.join("never").exists());
    let mut args = vec![
        "distill",
        "--teacher-rewards",
        "r.safetensors",
        "--data",
        "cp.safetensors",
        "--fresh-pairs",
        "10",
    ];
    args.extend(FAST);
    let err = refused(&args, &dir);
    assert!(
        err.contains("--fresh-pairs") && err.contains("--teacher-rewards"),
        "{err}"
    );
}

#[test]
fn regressing_the_teachers_rewards_trains_a_faithful_tree() {
    let dir = fresh("regress");
    teacher_and_data(&dir);
    let args = distill_args(&["--objective", "regress", "--runs", "r"]);
    ok(&args, &dir);
    let fid = fidelity_of(&dir.join("r"));
    assert_eq!(fid["objective"], "regress");
    let spearman = fid["fidelity"]["spearman"].as_f64().unwrap();
    assert!(spearman > 0.5, "{fid}");
    let run = std::fs::read_dir(dir.join("r"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir())
        .unwrap();
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["train"]["objective"], "regression");
    // The targets are not stored with the run: resuming it says how to start again.
    let err = refused(&["train", "--resume", run.to_str().unwrap()], &dir);
    assert!(err.contains("distill --objective regress"), "{err}");
    // Only trees have a leaf range to map the teacher's rewards onto.
    let args = distill_args(&[
        "--objective",
        "regress",
        "--model",
        "mlp",
        "--runs",
        "never",
    ]);
    let err = refused(&args, &dir);
    assert!(err.contains("trains a tree"), "{err}");
    assert!(!dir.join("never").exists());
}
