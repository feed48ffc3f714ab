//! Several people's labels of one pool: merging keeps every answer with its labeller and keeps
//! held-out pairs out of training for all; agreement and Cohen's kappa match a hand count;
//! one labeller / majority / mean pick the labels; other pools and double answers are refused.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/tiny.rs"]
mod tiny;

use std::path::{Path, PathBuf};

use ddt_learn::dataset::human::{human_dataset, HumanLabel, LabellingInfo};
use ddt_learn::dataset::merge::{
    agreements, choose_labels, fleiss_kappa, labelling_of, majority_agreement, merge, LabelChoice,
};
use ddt_learn::dataset::{PreferenceDataset, Split};

fn file(who: &str, answers: &[(usize, f32)], held_out: &[usize]) -> (PathBuf, PreferenceDataset) {
    let info = LabellingInfo {
        labeller: who.into(),
        written: "2026-12-16T12:00:00Z".into(),
        source_name: "tiny.safetensors".into(),
        source_fingerprint: "sha256:pool".into(),
        strategy: "random".into(),
        skipped: vec![],
    };
    let labels: Vec<HumanLabel> = answers
        .iter()
        .map(|&(pair, label)| HumanLabel {
            pair,
            label,
            swapped: false,
            held_out: held_out.contains(&pair),
            at_ms: 0.0,
        })
        .collect();
    let d = human_dataset(&tiny::dataset(), &labels, &info).unwrap();
    (PathBuf::from(format!("{who}.safetensors")), d)
}

fn ada() -> (PathBuf, PreferenceDataset) {
    file(
        "ada",
        &[(0, 1.0), (1, 1.0), (2, 0.0), (3, 0.0), (4, 0.5), (5, 1.0)],
        &[4],
    )
}

fn bo() -> (PathBuf, PreferenceDataset) {
    file(
        "bo",
        &[
            (0, 1.0),
            (1, 0.0),
            (2, 0.0),
            (3, 0.0),
            (4, 0.5),
            (5, 1.0),
            (8, 1.0),
        ],
        &[5],
    )
}

fn states(d: &PreferenceDataset, k: usize) -> (Vec<f32>, Vec<f32>) {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    d.extend_snippet(d.pairs[k].a, &mut a);
    d.extend_snippet(d.pairs[k].b, &mut b);
    (a, b)
}

#[test]
fn merging_keeps_every_answer_with_its_labeller_and_a_shared_hold_out() {
    let m = merge(&[ada(), bo()]).unwrap();
    m.validate(Path::new("m")).unwrap();
    assert_eq!(m.pairs.len(), 13);
    let l = labelling_of(Path::new("m"), &m).unwrap();
    assert_eq!(l.labellers.iter().filter(|n| *n == "ada").count(), 6);
    assert_eq!(l.source_pairs[6..], [0, 1, 2, 3, 4, 5, 8]);
    // Pool pairs 4 (ada held it out) and 5 (bo did) validate for both.
    for (r, p) in m.pairs.iter().zip(&l.source_pairs) {
        assert_eq!(
            r.split == Split::Validation,
            *p == 4 || *p == 5,
            "pool pair {p}"
        );
    }
    // The same pool pair shows the same states in both halves.
    assert_eq!(states(&m, 1), states(&m, 7));
    assert_eq!(m.meta.source, "tiny.safetensors labelled by ada, bo");
}

#[test]
fn agreement_and_kappa_match_a_hand_count() {
    let m = merge(&[ada(), bo()]).unwrap();
    let a = agreements(Path::new("m"), &m).unwrap();
    assert_eq!(a.len(), 1);
    // 6 shared pairs, 5 alike. ada: 2 worse, 1 equal, 3 better; bo: 3, 1, 2.
    // Chance = (2*3 + 1*1 + 3*2) / 36 = 13/36; kappa = (30/36 - 13/36) / (23/36) = 17/23.
    assert_eq!(
        (a[0].a.as_str(), a[0].b.as_str(), a[0].shared),
        ("ada", "bo", 6)
    );
    assert!((a[0].raw - 5.0 / 6.0).abs() < 1e-12);
    assert!((a[0].kappa.unwrap() - 17.0 / 23.0).abs() < 1e-12);
    // One and the same answer throughout: kappa is undefined, not a number.
    let m = merge(&[file("x", &[(0, 1.0)], &[]), file("y", &[(0, 1.0)], &[])]).unwrap();
    assert_eq!(agreements(Path::new("m"), &m).unwrap()[0].kappa, None);
}

#[test]
fn fleiss_kappa_and_agreement_with_the_majority_match_a_hand_count() {
    let cy = file("cy", &[(1, 0.0), (0, 0.0)], &[]);
    let m = merge(&[ada(), bo(), cy]).unwrap();
    let f = fleiss_kappa(Path::new("m"), &m).unwrap().unwrap();
    // Pairs with two answers or more, counts (a, equal, b): 0 (1, 0, 2), 1 (2, 0, 1), 2 and 3
    // (2, 0, 0), 4 (0, 2, 0), 5 (0, 0, 2); pair 8 has one answer. P_i = 1/3, 1/3, 1, 1, 1, 1:
    // P-bar = 7/9; shares 7/14, 2/14, 5/14: P-e = 78/196; kappa = 335/531.
    assert_eq!((f.pairs, f.answers), (6, 14));
    assert!((f.observed - 7.0 / 9.0).abs() < 1e-12);
    assert!((f.chance - 78.0 / 196.0).abs() < 1e-12);
    assert!((f.kappa.unwrap() - 335.0 / 531.0).abs() < 1e-12);
    // ada: pairs 1-5 have a majority among the others (0 ties), 4 of 5 alike; bo: 2-5, all
    // alike (0 and 1 tie, 8 has no one else); cy: pair 0 only (1 ties), unlike.
    let g = majority_agreement(Path::new("m"), &m).unwrap();
    let row = |n: &str| {
        g.iter()
            .find(|r| r.labeller == n)
            .map(|r| (r.compared, r.rate))
            .unwrap()
    };
    assert_eq!(row("ada"), (5, Some(0.8)));
    assert_eq!(row("bo"), (4, Some(1.0)));
    assert_eq!(row("cy"), (1, Some(0.0)));
    let lone = merge(&[file("x", &[(0, 1.0)], &[])]).unwrap();
    assert_eq!(fleiss_kappa(Path::new("m"), &lone).unwrap(), None);
}

#[test]
fn one_labeller_the_majority_or_the_mean_labels_each_pool_pair_once() {
    let cy = file("cy", &[(1, 0.0), (0, 0.0)], &[]);
    let m = merge(&[ada(), bo(), cy]).unwrap();
    let label_of = |d: &PreferenceDataset, pool: usize| {
        let l = labelling_of(Path::new("c"), d).unwrap();
        let k = l.source_pairs.iter().position(|&p| p == pool).unwrap();
        d.pairs[k].label
    };
    let majority = choose_labels(Path::new("m"), &m, &LabelChoice::Majority).unwrap();
    assert_eq!(majority.pairs.len(), 7);
    // Pair 1: 1, 0, 0 -> 0; pair 0: 1, 1, 0 -> 1; pair 8: bo alone -> 1.
    assert_eq!(
        (
            label_of(&majority, 1),
            label_of(&majority, 0),
            label_of(&majority, 8)
        ),
        (0.0, 1.0, 1.0)
    );
    let two = merge(&[ada(), bo()]).unwrap();
    let tie = choose_labels(Path::new("m"), &two, &LabelChoice::Majority).unwrap();
    assert_eq!(label_of(&tie, 1), 0.5, "one says better, one worse: a tie");
    let mean = choose_labels(Path::new("m"), &m, &LabelChoice::Mean).unwrap();
    assert!((label_of(&mean, 0) - 2.0 / 3.0).abs() < 1e-6);
    let only = choose_labels(Path::new("m"), &m, &LabelChoice::Labeller("cy".into())).unwrap();
    assert_eq!(only.pairs.len(), 2);
    assert_eq!(only.meta.extra["labelling"]["labeller"], "cy");
    assert_eq!(
        mean.pairs
            .iter()
            .filter(|p| p.split == Split::Validation)
            .count(),
        2
    );
    let e = choose_labels(Path::new("m"), &m, &LabelChoice::Labeller("zed".into()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("answers by the chosen labeller") && e.contains("\"ada\""),
        "{e}"
    );
    assert_eq!(
        "labeller:ada".parse::<LabelChoice>().unwrap(),
        LabelChoice::Labeller("ada".into())
    );
    assert!("labeller:".parse::<LabelChoice>().is_err());
}

#[test]
fn other_pools_double_answers_and_plain_files_are_refused() {
    let (path, mut other) = bo();
    other.meta.extra.get_mut("labelling").unwrap()["source_fingerprint"] = "sha256:other".into();
    let e = merge(&[ada(), (path, other)]).unwrap_err().to_string();
    assert_eq!(
        e,
        "bo.safetensors: extra.labelling.source_fingerprint: expected sha256:pool (the first file's pool), found sha256:other"
    );
    let e = merge(&[ada(), file("ada", &[(3, 1.0)], &[])])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("one answer by ada per pool pair") && e.contains("pool pair 3"),
        "{e}"
    );
    let e = merge(&[(PathBuf::from("plain.safetensors"), tiny::dataset())])
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(
            "plain.safetensors: metadata extra.labelling: expected a file of human labels"
        ),
        "{e}"
    );
}
