//! The loop's growing dataset: every answered query appended as a labelled pair (its two
//! clips' observations copied in), every [`HOLD_OUT_EVERY`]-th answer a validation pair as in
//! the label tab, so the file written after each round is a dataset file like any other.

use crate::dataset::human::is_held_out;
pub use crate::dataset::human::HOLD_OUT_EVERY;
use crate::dataset::{ObservationStore, PairRecord, PreferenceDataset, SnippetRecord, Split};
use crate::error::LearnError;

/// An empty dataset whose metadata and observation shape are `like`'s (no pool to start from).
pub fn empty_like(meta: crate::dataset::DatasetMeta, row_len: usize) -> PreferenceDataset {
    PreferenceDataset {
        observations: ObservationStore::new_f32(vec![row_len]),
        steps: Vec::new(),
        snippets: Vec::new(),
        pairs: Vec::new(),
        observation_classes: None,
        meta,
    }
}

/// Checks `answers` ((pool pair, P(b preferred))) against `pool`: each pair of the pool at most
/// once, each label a number in [0, 1]. `source` names where they came from in errors.
pub fn check_answers(
    pool: &PreferenceDataset,
    answers: &[(usize, f32)],
    source: &str,
) -> Result<(), LearnError> {
    let mut seen = vec![false; pool.pairs.len()];
    for (k, &(pair, label)) in answers.iter().enumerate() {
        let field = || format!("{source}: answer {k}");
        if pair >= pool.pairs.len() {
            return Err(LearnError::config(
                field(),
                format!("a pair of the round's pool (< {})", pool.pairs.len()),
                format!("pair {pair}"),
            ));
        }
        if !(0.0..=1.0).contains(&label) {
            return Err(LearnError::config(field(), "a label in [0, 1]", label));
        }
        if std::mem::replace(&mut seen[pair], true) {
            return Err(LearnError::config(
                field(),
                "each pair answered once",
                format!("pair {pair} again"),
            ));
        }
    }
    Ok(())
}

/// Appends `answers` about `pool`'s pairs to `dataset` (after [`check_answers`]); `answered` is
/// how many answers the loop held before, which decides the held-out ones.
pub fn append_answers(
    dataset: &mut PreferenceDataset,
    pool: &PreferenceDataset,
    answers: &[(usize, f32)],
    answered: usize,
    source: &str,
) -> Result<(), LearnError> {
    check_answers(pool, answers, source)?;
    if pool.observations.row_len() != dataset.observations.row_len() {
        return Err(LearnError::config(
            format!("{source}: observations"),
            format!(
                "{} values each (the loop's dataset)",
                dataset.observations.row_len()
            ),
            pool.observations.row_len(),
        ));
    }
    if matches!(
        dataset.observations.data,
        crate::dataset::ObservationData::U8 { .. }
    ) {
        return Err(LearnError::config(
            format!("{source}: the loop's dataset"),
            "f32 observations (clips of an agent's states)",
            "a u8 store",
        ));
    }
    let mut copied = std::collections::HashMap::new();
    let mut row = vec![0.0f32; pool.observations.row_len()];
    for (k, &(pair, label)) in answers.iter().enumerate() {
        let p = pool.pairs[pair];
        let mut snippet = |s: usize| -> Result<usize, LearnError> {
            if let Some(&i) = copied.get(&s) {
                return Ok(i);
            }
            let offset = dataset.steps.len();
            for &r in pool.snippet_steps(s) {
                pool.observations.row_into(r, &mut row);
                let new = dataset.observations.push_f32(&row)?;
                dataset.steps.push(new);
            }
            dataset.snippets.push(SnippetRecord {
                offset,
                ..pool.snippets[s]
            });
            copied.insert(s, dataset.snippets.len() - 1);
            Ok(dataset.snippets.len() - 1)
        };
        let (a, b) = (snippet(p.a)?, snippet(p.b)?);
        let split = if is_held_out(answered + k) {
            Split::Validation
        } else {
            Split::Train
        };
        dataset.pairs.push(PairRecord { a, b, label, split });
    }
    Ok(())
}

/// `first` followed by `second`'s observations, snippets and pairs (renumbered), with
/// `first`'s metadata: the pool and the loop's labels as one training set. Both need f32
/// observations of one size.
pub fn concatenated(
    first: &PreferenceDataset,
    second: &PreferenceDataset,
) -> Result<PreferenceDataset, LearnError> {
    use crate::dataset::ObservationData::F32;
    let (F32(a), F32(b)) = (&first.observations.data, &second.observations.data) else {
        return Err(LearnError::config(
            "the loop's datasets",
            "f32 observations",
            "a u8 store",
        ));
    };
    if first.observations.shape != second.observations.shape {
        return Err(LearnError::config(
            "the loop's labels",
            format!(
                "observations of shape {:?} (the pool's)",
                first.observations.shape
            ),
            format!("{:?}", second.observations.shape),
        ));
    }
    let mut d = first.clone();
    let (rows, steps, snippets) = (
        first.observations.len(),
        first.steps.len(),
        first.snippets.len(),
    );
    let mut values = a.clone();
    values.extend_from_slice(b);
    d.observations.data = F32(values);
    d.steps.extend(second.steps.iter().map(|&r| r + rows));
    d.snippets
        .extend(second.snippets.iter().map(|s| SnippetRecord {
            offset: s.offset + steps,
            ..*s
        }));
    d.pairs.extend(second.pairs.iter().map(|p| PairRecord {
        a: p.a + snippets,
        b: p.b + snippets,
        ..*p
    }));
    d.observation_classes = None;
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::DatasetMeta;
    use crate::rlhf::clips::{ClipSet, Episode};

    fn pool() -> PreferenceDataset {
        let e = Episode {
            observations: (0..12).map(|v| v as f32).collect(),
            rewards: vec![1.0; 6],
        };
        let set = ClipSet::cut(&[e], 2, 2).unwrap();
        set.pool(
            &[(0, 1), (1, 2), (2, 0)],
            DatasetMeta::new("toy", "test", None, "none"),
        )
        .unwrap()
        .0
    }

    #[test]
    fn answers_become_pairs_and_every_fifth_validates() {
        let pool = pool();
        let mut d = empty_like(pool.meta.clone(), 2);
        append_answers(&mut d, &pool, &[(2, 1.0), (0, 0.0)], 3, "answers").unwrap();
        assert_eq!(d.pairs.len(), 2);
        // Answers 3 and 4 of the loop (0-based): the 5th (index 4) is held out.
        assert_eq!(
            (d.pairs[0].split, d.pairs[1].split),
            (Split::Train, Split::Validation)
        );
        // Pair 2 of the pool is (clip 2, clip 0): its states are values 8..12 and 0..4.
        let states = |s: usize| {
            d.snippet_steps(s)
                .iter()
                .flat_map(|&r| d.observations.row(r))
                .collect::<Vec<_>>()
        };
        assert_eq!(states(d.pairs[0].a), vec![8.0, 9.0, 10.0, 11.0]);
        assert_eq!(states(d.pairs[0].b), vec![0.0, 1.0, 2.0, 3.0]);
        // Clip 0 is copied once, and pair 0 of the pool reuses it.
        assert_eq!(d.snippets.len(), 3);
        assert_eq!(d.pairs[1].a, d.pairs[0].b);
        d.validate(std::path::Path::new("loop")).unwrap();
    }

    #[test]
    fn a_concatenation_keeps_both_datasets_pairs_and_states() {
        let pool = pool();
        let mut first = empty_like(pool.meta.clone(), 2);
        append_answers(&mut first, &pool, &[(0, 1.0)], 0, "a").unwrap();
        let mut second = empty_like(pool.meta.clone(), 2);
        append_answers(&mut second, &pool, &[(1, 0.0), (2, 0.5)], 1, "b").unwrap();
        let both = concatenated(&first, &second).unwrap();
        both.validate(std::path::Path::new("both")).unwrap();
        assert_eq!(both.pairs.len(), 3);
        let states = |d: &PreferenceDataset, s: usize| {
            d.snippet_steps(s)
                .iter()
                .flat_map(|&r| d.observations.row(r))
                .collect::<Vec<_>>()
        };
        for (k, p) in second.pairs.iter().enumerate() {
            let q = both.pairs[1 + k];
            assert_eq!((q.label, q.split), (p.label, p.split));
            assert_eq!(states(&both, q.a), states(&second, p.a));
            assert_eq!(states(&both, q.b), states(&second, p.b));
        }
        assert!(concatenated(&first, &empty_like(pool.meta.clone(), 3)).is_err());
    }

    #[test]
    fn bad_answers_are_refused_by_name_and_nothing_is_added() {
        let pool = pool();
        let mut d = empty_like(pool.meta.clone(), 2);
        for (answers, says) in [
            (vec![(3usize, 1.0f32)], "a pair of the round's pool (< 3)"),
            (vec![(0, 1.0), (0, 0.0)], "each pair answered once"),
            (vec![(1, f32::NAN)], "a label in [0, 1]"),
            (vec![(1, 1.5)], "a label in [0, 1]"),
        ] {
            let err = append_answers(&mut d, &pool, &answers, 0, "answers.safetensors")
                .unwrap_err()
                .to_string();
            assert!(
                err.contains(says) && err.contains("answers.safetensors"),
                "{err}"
            );
            assert!(d.pairs.is_empty() && d.steps.is_empty());
        }
        let mut wide = empty_like(pool.meta.clone(), 3);
        assert!(append_answers(&mut wide, &pool, &[(0, 1.0)], 0, "x").is_err());
    }
}
