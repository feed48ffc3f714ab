//! The label tab's logic, natively: sides and labels, the hold-out, skip and undo, resuming a
//! stored session, uncertain picks, and the tree that learns from the answers (its agreement
//! worked out here from its rewards).
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

use std::collections::HashSet;

use ddt_learn::dataset::human::{HumanLabel, LabellingInfo};
use ddt_learn::dataset::{
    DatasetMeta, ObservationStore, PairRecord, PreferenceDataset, SnippetRecord, Split,
};
use ddt_learn::pairs::StateRewards;
use ddt_learn::query::QueryStrategy;
use ddt_learn::rng::Rng;
use ddt_viewer::label::session::{predicted_preference, Choice, LabelSession, Shown, FIRST_RANDOM};
use ddt_viewer::label::training::{agreement_with_file, LeafChoice, LiveTrainer, TreeChoice};

/// `train` training pairs and 4 validation pairs of one-state snippets; reward = x0, labels by
/// it. Snippet 2k and 2k+1 form pair k.
fn pool(train: usize) -> PreferenceDataset {
    let mut rng = Rng::new(5);
    let n = train + 4;
    let mut observations = ObservationStore::new_f32(vec![2]);
    let mut snippets = Vec::new();
    for s in 0..2 * n {
        let x = [rng.range(-1.0, 1.0) as f32, rng.range(-1.0, 1.0) as f32];
        observations.push_f32(&x).unwrap();
        snippets.push(SnippetRecord {
            offset: s,
            len: 1,
            true_return: x[0],
        });
    }
    let pairs = (0..n)
        .map(|k| PairRecord {
            a: 2 * k,
            b: 2 * k + 1,
            label: if snippets[2 * k + 1].true_return > snippets[2 * k].true_return {
                1.0
            } else {
                0.0
            },
            split: if k < train {
                Split::Train
            } else {
                Split::Validation
            },
        })
        .collect();
    let mut meta = DatasetMeta::new("toy", "tests/labelling.rs", Some(5), "synthetic");
    meta.feature_names = vec!["x0".into(), "x1".into()];
    PreferenceDataset {
        observations,
        steps: (0..2 * n).collect(),
        snippets,
        pairs,
        observation_classes: None,
        meta,
    }
}

fn info() -> LabellingInfo {
    LabellingInfo {
        labeller: "test".into(),
        written: "2026-12-16T00:00:00Z".into(),
        source_name: "toy".into(),
        source_fingerprint: "sha256:0".into(),
        strategy: "random".into(),
        skipped: vec![],
    }
}

/// The answer a person following the true return gives about the pair on screen.
fn truthful(pool: &PreferenceDataset, shown: Shown) -> Choice {
    let (l, r) = shown.sides(pool);
    if pool.snippets[l].true_return > pool.snippets[r].true_return {
        Choice::Left
    } else {
        Choice::Right
    }
}

#[test]
fn answers_are_stored_as_p_of_b_whatever_side_b_was_shown_on() {
    let d = pool(30);
    let mut s = LabelSession::new("sha256:x", "toy", 1);
    let mut sides = HashSet::new();
    for k in 0..30 {
        let shown = s.next(&d, None, &[0, 1]).unwrap().unwrap();
        sides.insert(shown.swapped);
        let choice = [Choice::Left, Choice::Right, Choice::Equal][k % 3];
        let l = s.answer(choice, k as f64, None).unwrap();
        let expected = match (choice, shown.swapped) {
            (Choice::Equal, _) => 0.5,
            (Choice::Left, false) | (Choice::Right, true) => 0.0,
            _ => 1.0,
        };
        assert_eq!(
            (l.pair, l.label, l.swapped),
            (shown.pair, expected, shown.swapped)
        );
        assert_eq!(l.held_out, (k + 1) % 5 == 0);
    }
    // Both sides occur; every training pair once; then nothing is left.
    assert_eq!(sides.len(), 2);
    let pairs: HashSet<usize> = s.labels.iter().map(|l| l.pair).collect();
    assert_eq!(pairs, (0..30).collect());
    assert_eq!(s.next(&d, None, &[0, 1]).unwrap(), None);
    let p = s.progress(&d);
    assert_eq!(
        (p.labelled, p.held_out, p.ties, p.remaining),
        (30, 6, 10, 0)
    );
    // Left chosen: answers 0, 3, 6, ... (10 of them); 29 answers over 29 ms.
    assert_eq!(p.left, 10);
    assert!((p.per_minute.unwrap() - 60_000.0).abs() < 1e-6);
}

#[test]
fn skipped_pairs_come_back_last_and_undo_shows_the_pair_again() {
    let d = pool(6);
    let mut s = LabelSession::new("sha256:x", "toy", 2);
    let first = s.next(&d, None, &[0]).unwrap().unwrap();
    s.skip();
    let mut seen = vec![];
    while let Some(shown) = s.next(&d, None, &[0]).unwrap() {
        seen.push(shown.pair);
        s.answer(Choice::Left, 0.0, None);
    }
    // The skipped pair is the last asked; 6 answers in all.
    assert_eq!(seen.len(), 6);
    assert_eq!(*seen.last().unwrap(), first.pair);
    assert!(s.skipped.is_empty());
    let last = *s.labels.last().unwrap();
    assert_eq!(s.undo().unwrap(), last);
    assert_eq!(
        s.current,
        Some(Shown {
            pair: last.pair,
            swapped: last.swapped
        })
    );
    assert_eq!(s.labels.len(), 5);
}

#[test]
fn a_stored_session_resumes_the_same_sequence_and_a_bad_one_is_refused() {
    let d = pool(30);
    let mut a = LabelSession::new("sha256:x", "toy", 9);
    for _ in 0..7 {
        a.next(&d, None, &[0]).unwrap();
        a.answer(Choice::Right, 0.0, None);
    }
    a.next(&d, None, &[0]).unwrap();
    a.skip();
    let text = serde_json::to_string(&a).unwrap();
    let mut b: LabelSession = serde_json::from_str(&text).unwrap();
    b = b.checked(&d).unwrap();
    for _ in 0..10 {
        assert_eq!(
            a.next(&d, None, &[0]).unwrap(),
            b.next(&d, None, &[0]).unwrap()
        );
        a.answer(Choice::Left, 1.0, None);
        b.answer(Choice::Left, 1.0, None);
    }
    assert_eq!(a, b);
    let mut bad = b.clone();
    bad.labels[0].pair = 99;
    assert!(bad.checked(&d).is_none());
    let mut bad = b;
    bad.skipped.push(34);
    assert!(bad.checked(&d).is_none());
}

/// Reward = the first feature; pair 13 is the only one whose snippets score alike.
struct FirstFeature;

impl StateRewards for FirstFeature {
    fn rewards(
        &self,
        states: ndarray::ArrayView2<'_, f32>,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), ddt_learn::LearnError> {
        Ok((states.column(0).to_vec(), None))
    }
}

#[test]
fn after_the_first_random_answers_the_most_uncertain_pair_comes_next() {
    let mut d = pool(14);
    // Make pair 13's snippets equal under the reward: its predicted preference is exactly 1/2.
    let row = d.observations.row(26);
    d.observations = {
        let mut o = ObservationStore::new_f32(vec![2]);
        for r in 0..d.observations.len() {
            o.push_f32(&if r == 27 {
                row.clone()
            } else {
                d.observations.row(r)
            })
            .unwrap();
        }
        o
    };
    let mut s = LabelSession::new("sha256:x", "toy", 3);
    s.strategy = QueryStrategy::Uncertain;
    // Ten answers about pairs 0..10: four open pairs, all of them candidates.
    s.labels = (0..FIRST_RANDOM)
        .map(|pair| HumanLabel {
            pair,
            label: 1.0,
            swapped: false,
            held_out: false,
            at_ms: 0.0,
        })
        .collect();
    let shown = s.next(&d, Some(&FirstFeature), &[0, 1]).unwrap().unwrap();
    assert_eq!(shown.pair, 13);
}

#[test]
fn the_tree_learns_from_answers_and_its_agreement_is_its_held_out_accuracy() {
    let d = pool(60);
    let mut s = LabelSession::new("sha256:x", "toy", 4);
    let mut trainer = LiveTrainer::for_pool(&d).unwrap();
    for _ in 0..9 {
        let shown = s.next(&d, None, &[0, 1]).unwrap().unwrap();
        s.answer(truthful(&d, shown), 0.0, None);
    }
    // Nine answers: no training yet.
    trainer.labels_changed(&d, &s.labels, &info()).unwrap();
    assert!(!trainer.is_running());
    while let Some(shown) = s
        .next(&d, trainer.tree().map(|t| t as &dyn StateRewards), &[0, 1])
        .unwrap()
    {
        // What the tree on screen predicts, before the answer reaches its training.
        let predicted = trainer
            .tree()
            .map(|t| predicted_preference(t, &d, &[0, 1], shown.pair).unwrap());
        s.answer(truthful(&d, shown), 0.0, predicted);
        trainer.labels_changed(&d, &s.labels, &info()).unwrap();
        // A few batches per answer, as the page's slices give it.
        let mut budget = 40;
        trainer
            .work(|| {
                budget -= 1;
                budget > 0
            })
            .unwrap();
    }
    while trainer.is_running() {
        trainer.work(|| true).unwrap();
    }
    let status = trainer.status().unwrap().clone();
    assert_eq!(status.labels, 60);
    assert!(!status.running);
    // The agreement, by hand: the held-out answers the best tree orders the same way.
    let tree = trainer.tree().unwrap();
    let held: Vec<&HumanLabel> = s.labels.iter().filter(|l| l.held_out).collect();
    assert_eq!(held.len(), 12);
    let reward = |snippet: usize| {
        let x = d.observations.row(d.snippet_steps(snippet)[0]);
        tree.rewards(ndarray::Array2::from_shape_vec((1, 2), x).unwrap().view())
            .unwrap()
            .0[0]
    };
    let agree = held
        .iter()
        .filter(|l| {
            let p = d.pairs[l.pair];
            (reward(p.b) > reward(p.a)) == (l.label == 1.0)
        })
        .count();
    assert!((status.agreement.unwrap() - agree as f64 / 12.0).abs() < 1e-9);
    assert!(
        agree >= 10,
        "a depth-2 tree on x0 orders {agree} of 12 held-out pairs"
    );
    // And on the pool's own validation labels.
    assert!(agreement_with_file(tree, &d).unwrap() >= 0.75);
    // The foresight, by hand: every answer after the first tree had a prediction; it counts
    // those on the answer's side of 0.5.
    let (agreed, n) = s.progress(&d).foresight;
    let by_hand: Vec<bool> = s
        .labels
        .iter()
        .zip(&s.predicted)
        .filter_map(|(l, p)| Some(((*p)? > 0.5) == (l.label == 1.0)))
        .collect();
    assert!(n >= 40 && n == by_hand.len(), "{n} predictions");
    assert_eq!(agreed, by_hand.iter().filter(|&&b| b).count());
    assert!(
        agreed * 10 >= n * 7,
        "the learning tree foresaw {agreed} of {n} answers"
    );
}

#[test]
fn foresight_counts_the_decided_answers_a_prediction_got_right_and_undo_takes_it_back() {
    let d = pool(10);
    let mut s = LabelSession::new("sha256:x", "toy", 2);
    // (answer, prediction of P(b better)) in the order given; labels are P(b better) too.
    let plan = [
        (None, 0.0),      // no tree yet: not counted
        (Some(0.9), 1.0), // right
        (Some(0.2), 1.0), // wrong
        (Some(0.3), 0.0), // right
        (Some(0.5), 0.0), // undecided prediction: wrong
        (Some(0.9), 0.5), // a tie answer: not counted
    ];
    for (predicted, label) in plan {
        let shown = s.next(&d, None, &[0, 1]).unwrap().unwrap();
        // The choice that stores `label` for this pair's sides.
        let b_better = label == 1.0;
        let choice = if label == 0.5 {
            Choice::Equal
        } else if b_better != shown.swapped {
            Choice::Right
        } else {
            Choice::Left
        };
        let got = s.answer(choice, 0.0, predicted).unwrap();
        assert_eq!(got.label, label);
    }
    assert_eq!(s.progress(&d).foresight, (2, 4));
    s.undo();
    s.undo();
    assert_eq!((s.predicted.len(), s.progress(&d).foresight), (4, (2, 3)));
    // A session stored before predictions were recorded reads as none for each answer; a
    // prediction outside [0, 1] is refused.
    let mut old = serde_json::to_value(&s).unwrap();
    old.as_object_mut().unwrap().remove("predicted");
    let back: LabelSession = serde_json::from_value(old).unwrap();
    let back = back.checked(&d).unwrap();
    assert_eq!(back.predicted, vec![None; 4]);
    assert_eq!(back.progress(&d).foresight, (0, 0));
    let mut bad = s.clone();
    bad.predicted[1] = Some(1.5);
    assert!(bad.checked(&d).is_none());
}

#[test]
fn the_trees_depth_is_editable_within_bounds() {
    use ddt_learn::config::ModelConfig;
    let d = pool(20);
    let depth = |t: &LiveTrainer| match t.model() {
        ModelConfig::Ddt(c) => c.depth,
        _ => 0,
    };
    // The preset of an unknown environment: depth 2.
    assert_eq!(depth(&LiveTrainer::for_pool(&d).unwrap()), 2);
    let with_depth = |depth| TreeChoice {
        depth,
        ..TreeChoice::default()
    };
    assert_eq!(
        depth(&LiveTrainer::for_pool_with(&d, with_depth(Some(4))).unwrap()),
        4
    );
    for bad in [0, ddt_viewer::label::training::MAX_DEPTH + 1] {
        let e = LiveTrainer::for_pool_with(&d, with_depth(Some(bad)))
            .err()
            .unwrap()
            .to_string();
        assert_eq!(e, format!("tree depth: expected 1 ..= 6, found {bad}"));
    }
}

#[test]
fn the_leaves_and_the_penalty_are_editable_over_the_presets_rewards() {
    use ddt_learn::config::{LeafConfig, ModelConfig};
    // The preset of an unknown environment: IL between 0 and 1, no penalty.
    let d = pool(20);
    let leaves = |t: &LiveTrainer| match t.model() {
        ModelConfig::Ddt(c) => c.leaves.clone(),
        _ => unreachable!("the tab trains trees"),
    };
    let default = LiveTrainer::for_pool(&d).unwrap();
    assert_eq!(
        leaves(&default),
        LeafConfig::Interpolation {
            r_min: 0.0,
            r_max: 1.0
        }
    );
    assert_eq!(default.config().penalty_lambda, 0.0);
    let chosen = TreeChoice {
        depth: None,
        leaves: Some(LeafChoice::Classes),
        penalty: true,
    };
    let t = LiveTrainer::for_pool_with(&d, chosen).unwrap();
    assert_eq!(
        leaves(&t),
        LeafConfig::Classes {
            rewards: vec![0.0, 1.0]
        }
    );
    assert_eq!(t.config().penalty_lambda, 0.05);
    // The conversions keep the reward range: MNIST 0-3's IL (0, 3) -> CRL over 0, 1, 2, 3;
    // CartPole's CRL (0, 1) -> IL (0, 1); a range that is not whole numbers keeps its ends.
    let il = |r_min, r_max| LeafConfig::Interpolation { r_min, r_max };
    let crl = |rewards: &[f32]| LeafConfig::Classes {
        rewards: rewards.to_vec(),
    };
    assert_eq!(
        LeafChoice::Classes.leaves(&il(0.0, 3.0)),
        crl(&[0.0, 1.0, 2.0, 3.0])
    );
    assert_eq!(
        LeafChoice::Classes.leaves(&il(-0.5, 2.5)),
        crl(&[-0.5, 2.5])
    );
    assert_eq!(
        LeafChoice::Classes.leaves(&il(0.0, 40.0)),
        crl(&[0.0, 40.0])
    );
    assert_eq!(
        LeafChoice::Interpolation.leaves(&crl(&[1.0, 0.0, 0.5])),
        il(0.0, 1.0)
    );
    assert_eq!(
        LeafChoice::Classes.leaves(&crl(&[0.0, 1.0])),
        crl(&[0.0, 1.0])
    );
    for c in [LeafChoice::Interpolation, LeafChoice::Classes] {
        assert_eq!(LeafChoice::from_name(c.name()), Some(c));
    }
    assert_eq!(LeafChoice::from_name(""), None);
}

/// The one showing policy (page and worker alike) on a real trainer: nothing before a tree has
/// trained, a new best tree as soon as it exists, nothing again within the post interval while
/// training runs, and the best tree once more when training ends after a mid-epoch one.
#[test]
fn the_shared_policy_shows_best_trees_no_faster_than_its_interval() {
    use ddt_viewer::label::schedule::{Post, Shown, POST_EVERY_MS};
    let d = pool(60);
    let mut s = LabelSession::new("sha256:x", "toy", 4);
    let mut trainer = LiveTrainer::for_pool(&d).unwrap();
    let mut shown = Shown::default();
    assert_eq!(
        shown.next(&trainer, 1.0, 0.0).0,
        Post::Nothing,
        "nothing trained yet"
    );
    while let Some(pair) = s.next(&d, None, &[0, 1]).unwrap() {
        s.answer(truthful(&d, pair), 0.0, None);
    }
    trainer.labels_changed(&d, &s.labels, &info()).unwrap();
    let mut now = 1_000.0;
    let mut best_at = Vec::new();
    while trainer.is_running() {
        let mut budget = 3;
        trainer
            .work(|| {
                budget -= 1;
                budget > 0
            })
            .unwrap();
        now += 40.0; // a slice and a rest
        let (post, tree, status) = shown.next(&trainer, 10.0, now);
        match post {
            Post::Best => {
                assert!(tree.is_some() && status.is_some());
                if trainer.is_running() {
                    best_at.push(now);
                }
            }
            Post::Live => assert!(tree.is_some() && status.unwrap().live),
            Post::Status => assert!(tree.is_none() && status.is_some()),
            Post::Nothing => assert!(tree.is_none()),
        }
    }
    assert!(!best_at.is_empty(), "a best tree was shown");
    assert!(
        best_at.windows(2).all(|w| w[1] - w[0] >= POST_EVERY_MS),
        "best trees at most every {POST_EVERY_MS} ms while training runs: {best_at:?}"
    );
    // Stopped: a new best tree, if any, goes at once; then only the numbers.
    let (post, _, _) = shown.next(&trainer, 10.0, now + 1.0);
    assert_ne!(post, Post::Live);
    let (post, tree, _) = shown.next(&trainer, 10.0, now + 2.0);
    assert_eq!((post, tree.is_some()), (Post::Status, false));
}
