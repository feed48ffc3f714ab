//! `ddt-train loop cartpole` end to end at toy sizes: rounds written and readable, the labels a
//! valid dataset file after every round, a run killed with SIGKILL and resumed equal to one
//! never stopped, people as the teacher through an answers file, and bad settings refused.
#![allow(missing_docs, clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

mod common;

use common::{ok as ddt_train, refused};

/// A short loop: rounds 0 (the pool), 1 and 2 (10 labels each), 3 (asks nothing); a flag of
/// `extra` replaces the default's value.
fn args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut base = vec![
        "loop",
        "cartpole",
        "--preset",
        "fast",
        "--labels",
        "10,20",
        "--per-round",
        "10",
        "--steps-per-round",
        "512",
        "--eval-episodes",
        "3",
        "--query",
        "disagreement",
        "--progress",
        "silent",
    ];
    let mut rest = Vec::new();
    let mut i = 0;
    while i < extra.len() {
        match base.iter().position(|a| *a == extra[i]) {
            Some(k)
                if extra[i].starts_with("--")
                    && i + 1 < extra.len()
                    && !extra[i + 1].starts_with("--")
                    && base.get(k + 1).is_some_and(|v| !v.starts_with("--")) =>
            {
                base[k + 1] = extra[i + 1];
                i += 2;
            }
            _ => {
                rest.push(extra[i]);
                i += 1;
            }
        }
    }
    base.extend(rest);
    base
}

/// Every round's record without its wall times.
fn numbers(run: &Path) -> Vec<serde_json::Value> {
    let mut rounds: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(run.join("rounds.json")).unwrap()).unwrap();
    for r in &mut rounds {
        r.as_object_mut().unwrap().remove("seconds");
    }
    rounds
}

#[test]
fn three_rounds_write_trees_labels_and_records() {
    let dir = common::fresh("loop", "three");
    let out = ddt_train(&args(&["--out", "lp"]), &dir);
    assert!(out.contains("seed 0: 4 rounds, 20 labels"), "{out}");
    let run = dir.join("lp/seed-0");
    let rounds = numbers(&run);
    assert_eq!(rounds.len(), 4);
    for (r, rec) in rounds.iter().enumerate() {
        assert_eq!(rec["round"], r);
        let labels = [0, 10, 20, 20][r];
        assert_eq!(rec["labels_after"], labels, "{rec}");
        assert_eq!(rec["asked"], if r == 1 || r == 2 { 10 } else { 0 });
        for key in ["return_in", "return_out"] {
            let v = rec[key].as_f64().unwrap();
            assert!((0.0..=200.0).contains(&v), "{key} {v}");
        }
        let theta = rec["theta_star_degrees"].as_f64().unwrap();
        assert!(theta.abs() <= 12.0 + 1e-9, "{theta}");
        // Each round's tree loads (ddt-core's reader, as the explorer's) and says which round.
        let tree = run.join(format!("rounds/{r:03}/tree.json"));
        let t = ddt_core::io::read_tree_file(&tree).unwrap();
        assert_eq!(t.spec().metadata["rlhf_loop"]["round"], r);
    }
    // The labels after each asking round: a valid dataset file of 10 and 20 answers, every 5th
    // held out.
    for (r, n) in [(1, 10), (2, 20)] {
        let file = run.join(format!("rounds/{r:03}/labels.safetensors"));
        let v = ddt_train(&["data", "validate", file.to_str().unwrap()], &dir);
        assert!(v.contains("valid"), "{v}");
        let d = ddt_learn::dataset::file::read_dataset(&file).unwrap();
        assert_eq!(d.pairs.len(), n);
        assert_eq!(
            d.pairs
                .iter()
                .filter(|p| p.split == ddt_learn::dataset::Split::Validation)
                .count(),
            n / 5
        );
        assert_eq!(d.meta.labeler, "the oracle teacher");
    }
    // The agent trained 512 steps a round; the pool's tree is the first round's.
    assert_eq!(rounds[3]["agent_steps"], 3 * 512);
    // The same command again is refused (the run exists); --resume of a finished run is a no-op.
    let again = refused(&args(&["--out", "lp"]), &dir);
    assert!(again.contains("--resume continues it"), "{again}");
    ddt_train(&args(&["--out", "lp", "--resume"]), &dir);
    assert_eq!(numbers(&run), rounds);
}

/// Waits until `file` exists (the child still running), then SIGKILLs the child.
fn kill_when(child: &mut std::process::Child, file: &Path) {
    let started = Instant::now();
    while !file.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before {} appeared",
            file.display()
        );
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no {} within 2 minutes",
            file.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
}

#[test]
fn a_run_killed_twice_and_resumed_equals_one_never_stopped() {
    let dir = common::fresh("loop", "kill");
    let long = ["--labels", "10,20,30", "--steps-per-round", "2048"];
    ddt_train(&args(&[&["--out", "whole"][..], &long].concat()), &dir);
    let spawn = |resume: bool| {
        let mut a = args(&[&["--out", "killed"][..], &long].concat());
        if resume {
            a.push("--resume");
        }
        Command::new(env!("CARGO_BIN_EXE_ddt-train"))
            .args(a)
            .current_dir(&dir)
            .spawn()
            .unwrap()
    };
    let run = dir.join("killed/seed-0");
    // Once as soon as the run has its config (before or during round 0), once mid-run.
    kill_when(&mut spawn(false), &run.join("config.json"));
    kill_when(&mut spawn(true), &run.join("rounds/002/round.json"));
    assert!(!run.join("rounds/004").exists(), "killed before the end");
    ddt_train(
        &args(&[&["--out", "killed", "--resume"][..], &long].concat()),
        &dir,
    );
    let whole = dir.join("whole/seed-0");
    assert_eq!(numbers(&run), numbers(&whole));
    for r in 0..5 {
        let tree = format!("rounds/{r:03}/tree.json");
        assert_eq!(
            std::fs::read(run.join(&tree)).unwrap(),
            std::fs::read(whole.join(&tree)).unwrap(),
            "{tree}"
        );
    }
    assert_eq!(
        std::fs::read(run.join("rounds/003/labels.safetensors")).unwrap(),
        std::fs::read(whole.join("rounds/003/labels.safetensors")).unwrap()
    );
    // A resume with other settings is refused, naming what changed.
    let err = refused(
        &args(
            &[
                &["--out", "killed", "--resume", "--query", "random"][..],
                &long,
            ]
            .concat(),
        ),
        &dir,
    );
    assert!(
        err.contains("query: was \"disagreement\", now \"random\""),
        "{err}"
    );
}

/// The label tab's answers file for `queries`: the true return's preference for each pair.
fn answer_like_a_person(queries: &Path, out: &Path) {
    let bytes = std::fs::read(queries).unwrap();
    let pool = ddt_learn::dataset::file::parse_dataset(queries, &bytes).unwrap();
    let labels: Vec<_> = pool
        .pairs
        .iter()
        .enumerate()
        .map(|(pair, p)| {
            let (a, b) = (
                pool.snippets[p.a].true_return,
                pool.snippets[p.b].true_return,
            );
            let label = if b > a {
                1.0
            } else if b < a {
                0.0
            } else {
                0.5
            };
            ddt_learn::dataset::human::HumanLabel {
                pair,
                label,
                swapped: pair % 2 == 0,
                held_out: ddt_learn::dataset::human::is_held_out(pair),
                at_ms: 0.0,
            }
        })
        .collect();
    let info = ddt_learn::dataset::human::LabellingInfo {
        labeller: "ada".into(),
        written: "2026-12-20T00:00:00Z".into(),
        source_name: "queries.safetensors".into(),
        source_fingerprint: ddt_learn::dataset::file::fingerprint(&bytes),
        strategy: "random".into(),
        skipped: vec![],
    };
    let d = ddt_learn::dataset::human::human_dataset(&pool, &labels, &info).unwrap();
    ddt_learn::dataset::file::write_dataset(out, &d).unwrap();
}

#[test]
fn people_answer_through_files_and_the_loop_goes_on() {
    let dir = common::fresh("loop", "file");
    std::fs::create_dir_all(dir.join("answers")).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_ddt-train"))
        .args(args(&[
            "--out",
            "lp",
            "--teacher",
            "file",
            "--answers",
            "answers",
            "--answers-timeout",
            "120",
        ]))
        .current_dir(&dir)
        .spawn()
        .unwrap();
    let run = dir.join("lp/seed-0");
    for r in [1, 2] {
        let queries = run.join(format!("rounds/{r:03}/queries.safetensors"));
        let started = Instant::now();
        while !queries.exists() {
            assert!(
                started.elapsed() < Duration::from_secs(120),
                "no queries for round {r}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(50)); // written atomically; the name is final
        answer_like_a_person(
            &queries,
            &dir.join(format!("answers/round-{r}.safetensors")),
        );
    }
    assert!(child.wait().unwrap().success());
    let rounds = numbers(&run);
    assert_eq!(rounds.len(), 4);
    assert_eq!(rounds[2]["labels_after"], 20);
    let d =
        ddt_learn::dataset::file::read_dataset(&run.join("rounds/002/labels.safetensors")).unwrap();
    assert!(
        d.meta.labeler.ends_with("round-2.safetensors"),
        "{}",
        d.meta.labeler
    );
}

#[test]
fn bad_settings_are_refused_with_the_setting_named() {
    let dir = common::fresh("loop", "bad");
    for (extra, says) in [
        (&["--per-round", "0"][..], "--per-round"),
        (&["--labels", "0"][..], "--labels"),
        (&["--teacher", "file"][..], "--teacher file needs --answers"),
        (
            &["--per-round", "1000", "--labels", "1000"][..],
            "at most the",
        ),
        (&["--clip-len", "500"][..], "--clip-len"),
    ] {
        let err = refused(&args(&[&["--out", "bad"][..], extra].concat()), &dir);
        assert!(err.contains(says), "{extra:?}: {err}");
        let _ = std::fs::remove_dir_all(dir.join("bad"));
    }
    // A pool for another environment.
    common::cartpole_data(&dir, "cp.safetensors");
    let mut d = ddt_learn::dataset::file::read_dataset(&dir.join("cp.safetensors")).unwrap();
    d.meta.environment = "mnist-0-3".into();
    ddt_learn::dataset::file::write_dataset(&dir.join("other.safetensors"), &d).unwrap();
    let err = refused(
        &args(&["--out", "bad", "--pool", "other.safetensors"]),
        &dir,
    );
    assert!(
        err.contains("other.safetensors") && err.contains("a CartPole pool"),
        "{err}"
    );
}

#[test]
fn the_report_aggregates_seeds_beside_the_no_loop_baseline() {
    let dir = common::fresh("loop", "report");
    ddt_train(
        &args(&["--out", "none", "--teacher", "none", "--seeds", "2"]),
        &dir,
    );
    ddt_train(&args(&["--out", "oracle", "--seeds", "3"]), &dir);
    // The baseline runs the same rounds (agent steps) as a teacher that answers every query.
    for seed in 0..2 {
        let n = numbers(&dir.join(format!("none/seed-{seed}")));
        assert_eq!(n.len(), 4);
        assert!(n.iter().all(|r| r["labels_after"] == 0));
    }
    let text = ddt_train(
        &["loop", "report", "none", "oracle", "--out", "report"],
        &dir,
    );
    let row = text
        .lines()
        .find(|l| l.starts_with("| oracle |"))
        .unwrap()
        .to_string();
    // The edge return at 10 labels: round 2 of each seed (the first whose reward had 10); with
    // three seeds the IQM cuts nothing, so it is their mean.
    let at_10: Vec<f64> = (0..3)
        .map(|s| {
            numbers(&dir.join(format!("oracle/seed-{s}")))[2]["return_out"]
                .as_f64()
                .unwrap()
        })
        .collect();
    let mean = at_10.iter().sum::<f64>() / 3.0;
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    assert!(
        cells[7].starts_with(&format!("{mean:.1} [")),
        "{row}: {at_10:?}"
    );
    assert!(text.contains("| none | none |"), "{text}");
    for f in [
        "tables.md",
        "summary.json",
        "loop-return.png",
        "loop-theta.png",
    ] {
        assert!(dir.join("report").join(f).exists(), "{f}");
    }
}
