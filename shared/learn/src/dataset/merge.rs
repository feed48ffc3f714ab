//! Several people's labels of one pool in one file: `ddt-train data merge` concatenates their
//! files of human labels ([`crate::dataset::human`]), each answer keeping its labeller's name,
//! measures how often labellers agree on the pairs they share (raw agreement and Cohen's kappa
//! per two labellers, Fleiss' kappa over all, each labeller against the others' majority),
//! and [`choose_labels`] turns the merged answers into one label per pool pair: one labeller's,
//! the majority's, or the mean as a soft label.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::dataset::human::HUMAN_LABELER;
use crate::dataset::{ObservationData, ObservationStore, PairRecord, PreferenceDataset, Split};
use crate::error::LearnError;

/// Who gave each answer of a file of human labels, read from `extra.labelling`.
#[derive(Debug, Clone, PartialEq)]
pub struct Labelling {
    /// The pool's fingerprint.
    pub source_fingerprint: String,
    /// The pool's file name.
    pub source_file: String,
    /// Per pair of the file: its index in the pool.
    pub source_pairs: Vec<usize>,
    /// Per pair of the file: its labeller (a merged file lists them; a single person's file
    /// names one labeller for all).
    pub labellers: Vec<String>,
}

fn invalid(file: &Path, field: &str, expected: &str, found: impl ToString) -> LearnError {
    LearnError::Invalid {
        file: file.to_path_buf(),
        field: field.into(),
        expected: expected.into(),
        found: found.to_string(),
    }
}

/// The labelling record of `d` (read from `file`), checked: one source pair and labeller per pair.
pub fn labelling_of(file: &Path, d: &PreferenceDataset) -> Result<Labelling, LearnError> {
    let field = "metadata extra.labelling";
    let l = d.meta.extra.get("labelling").ok_or_else(|| {
        invalid(
            file,
            field,
            "a file of human labels (the explorer's download)",
            "none",
        )
    })?;
    let text = |k: &str| l.get(k).and_then(|v| v.as_str()).map(str::to_string);
    let fingerprint = text("source_fingerprint").ok_or_else(|| {
        invalid(
            file,
            "extra.labelling.source_fingerprint",
            "a string",
            "none",
        )
    })?;
    let source_pairs: Vec<usize> = l
        .get("source_pairs")
        .and_then(|v| serde_json::from_value(v.clone()).ok())
        .filter(|v: &Vec<usize>| v.len() == d.pairs.len())
        .ok_or_else(|| {
            invalid(
                file,
                "extra.labelling.source_pairs",
                &format!("{} pool pair indices", d.pairs.len()),
                "another value",
            )
        })?;
    let labellers = match (l.get("pair_labellers"), text("labeller")) {
        (Some(v), _) => serde_json::from_value::<Vec<String>>(v.clone())
            .ok()
            .filter(|v| v.len() == d.pairs.len())
            .ok_or_else(|| {
                invalid(
                    file,
                    "extra.labelling.pair_labellers",
                    &format!("{} names", d.pairs.len()),
                    "another value",
                )
            })?,
        (None, Some(name)) => vec![name; d.pairs.len()],
        (None, None) => return Err(invalid(file, "extra.labelling.labeller", "a name", "none")),
    };
    Ok(Labelling {
        source_fingerprint: fingerprint,
        source_file: text("source_file").unwrap_or_default(),
        source_pairs,
        labellers,
    })
}

/// Appends `d`'s observations, steps, snippets and pairs to `out` (indices shifted).
fn append(
    out: &mut PreferenceDataset,
    d: &PreferenceDataset,
    file: &Path,
) -> Result<(), LearnError> {
    if out.observations.shape != d.observations.shape {
        return Err(invalid(
            file,
            "observations",
            &format!("shape {:?} (the first file's)", out.observations.shape),
            format!("{:?}", d.observations.shape),
        ));
    }
    let (rows, steps, snippets) = (out.observations.len(), out.steps.len(), out.snippets.len());
    match (&mut out.observations.data, &d.observations.data) {
        (ObservationData::F32(a), ObservationData::F32(b)) => a.extend_from_slice(b),
        (ObservationData::U8 { data: a, scale: s }, ObservationData::U8 { data: b, scale: t })
            if s == t =>
        {
            a.extend_from_slice(b)
        }
        _ => {
            return Err(invalid(
                file,
                "observations",
                "the first file's dtype and scale",
                "others",
            ))
        }
    }
    out.steps.extend(d.steps.iter().map(|&r| r + rows));
    out.snippets
        .extend(d.snippets.iter().map(|s| crate::dataset::SnippetRecord {
            offset: s.offset + steps,
            ..*s
        }));
    out.pairs.extend(d.pairs.iter().map(|p| PairRecord {
        a: p.a + snippets,
        b: p.b + snippets,
        ..*p
    }));
    match (&mut out.observation_classes, &d.observation_classes) {
        (Some(a), Some(b)) => a.extend_from_slice(b),
        (a, _) => *a = None,
    }
    Ok(())
}

/// The answers of `files` (path, dataset) in one file: every answer once, labelled by whom; a
/// pool pair any labeller held out is a validation pair for all (no pair trains and validates).
/// Refuses files of other pools, other observation shapes, or a labeller answering a pair twice.
pub fn merge(files: &[(PathBuf, PreferenceDataset)]) -> Result<PreferenceDataset, LearnError> {
    let Some((first_path, first)) = files.first() else {
        return Err(LearnError::config("files to merge", "at least one", 0));
    };
    let mut out = PreferenceDataset {
        observations: ObservationStore {
            shape: first.observations.shape.clone(),
            data: match first.observations.data {
                ObservationData::F32(_) => ObservationData::F32(Vec::new()),
                ObservationData::U8 { scale, .. } => ObservationData::U8 {
                    data: Vec::new(),
                    scale,
                },
            },
        },
        steps: Vec::new(),
        snippets: Vec::new(),
        pairs: Vec::new(),
        observation_classes: first.observation_classes.as_ref().map(|_| Vec::new()),
        meta: first.meta.clone(),
    };
    let pool = labelling_of(first_path, first)?;
    let (mut source_pairs, mut labellers) = (Vec::new(), Vec::new());
    let mut seen = HashMap::<(String, usize), &Path>::new();
    for (path, d) in files {
        let l = labelling_of(path, d)?;
        if l.source_fingerprint != pool.source_fingerprint {
            return Err(invalid(
                path,
                "extra.labelling.source_fingerprint",
                &format!("{} (the first file's pool)", pool.source_fingerprint),
                l.source_fingerprint,
            ));
        }
        for (&p, who) in l.source_pairs.iter().zip(&l.labellers) {
            if let Some(other) = seen.insert((who.clone(), p), path) {
                return Err(invalid(
                    path,
                    "extra.labelling",
                    &format!("one answer by {who} per pool pair"),
                    format!("pool pair {p} also answered in {}", other.display()),
                ));
            }
        }
        append(&mut out, d, path)?;
        source_pairs.extend(l.source_pairs);
        labellers.extend(l.labellers);
    }
    let held_out: BTreeSet<usize> = out
        .pairs
        .iter()
        .zip(&source_pairs)
        .filter(|(r, _)| r.split == Split::Validation)
        .map(|(_, &p)| p)
        .collect();
    for (r, p) in out.pairs.iter_mut().zip(&source_pairs) {
        r.split = if held_out.contains(p) {
            Split::Validation
        } else {
            Split::Train
        };
    }
    let per_pair = |key: &str| -> Option<Vec<serde_json::Value>> {
        let mut all = Vec::new();
        for (_, d) in files {
            let v = d.meta.extra.get("labelling")?.get(key)?.as_array()?;
            all.extend(v.iter().cloned());
        }
        Some(all)
    };
    let (swapped, times) = (per_pair("shown_swapped"), per_pair("labelled_at_ms"));
    let names: BTreeSet<&String> = labellers.iter().collect();
    out.meta.labeler = HUMAN_LABELER.into();
    out.meta.source = format!(
        "{} labelled by {}",
        pool.source_file,
        names
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    out.meta.extra.insert("labelling".into(), serde_json::json!({
        "labeller": "several",
        "labellers": names,
        "source_file": pool.source_file,
        "source_fingerprint": pool.source_fingerprint,
        "source_pairs": source_pairs,
        "pair_labellers": labellers,
        "shown_swapped": swapped,
        "labelled_at_ms": times,
        "merged_from": files.iter().map(|(p, _)| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect::<Vec<_>>(),
    }));
    Ok(out)
}

/// How often two labellers agree on the pool pairs both answered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Agreement {
    /// One labeller.
    pub a: String,
    /// The other.
    pub b: String,
    /// Pool pairs both answered.
    pub shared: usize,
    /// Fraction of them with the same answer.
    pub raw: f64,
    /// Cohen's kappa over the answers better / worse / equal (None when chance agreement is 1:
    /// both always gave one and the same answer).
    pub kappa: Option<f64>,
}

/// An answer's category: 0 (a better), 1 (equal), 2 (b better); soft labels to the nearest.
fn category(label: f32) -> usize {
    if label < 0.25 {
        0
    } else if label > 0.75 {
        2
    } else {
        1
    }
}

/// Agreement of every two labellers of a merged file (by name; pairs with nothing shared left out).
pub fn agreements(file: &Path, merged: &PreferenceDataset) -> Result<Vec<Agreement>, LearnError> {
    let l = labelling_of(file, merged)?;
    let mut answers = BTreeMap::<&str, HashMap<usize, usize>>::new();
    for ((r, &p), who) in merged.pairs.iter().zip(&l.source_pairs).zip(&l.labellers) {
        answers.entry(who).or_default().insert(p, category(r.label));
    }
    let names: Vec<&str> = answers.keys().copied().collect();
    let mut out = Vec::new();
    for (i, a) in names.iter().enumerate() {
        for b in &names[i + 1..] {
            let both: Vec<(usize, usize)> = answers[a]
                .iter()
                .filter_map(|(p, &x)| answers[b].get(p).map(|&y| (x, y)))
                .collect();
            if both.is_empty() {
                continue;
            }
            let n = both.len() as f64;
            let observed = both.iter().filter(|(x, y)| x == y).count() as f64 / n;
            let share = |pick: fn(&(usize, usize)) -> usize, c| {
                both.iter().filter(|t| pick(t) == c).count() as f64 / n
            };
            let chance: f64 = (0..3).map(|c| share(|t| t.0, c) * share(|t| t.1, c)).sum();
            out.push(Agreement {
                a: a.to_string(),
                b: b.to_string(),
                shared: both.len(),
                raw: observed,
                kappa: (chance < 1.0).then(|| (observed - chance) / (1.0 - chance)),
            });
        }
    }
    Ok(out)
}

/// Fleiss' kappa over the pool pairs several labellers answered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleissKappa {
    /// Pool pairs with two answers or more.
    pub pairs: usize,
    /// Their answers.
    pub answers: usize,
    /// Mean observed agreement P-bar.
    pub observed: f64,
    /// Chance agreement P-e (the squared shares of the three answers, summed).
    pub chance: f64,
    /// (P-bar - P-e) / (1 - P-e); None when P-e is 1.
    pub kappa: Option<f64>,
}

/// The three answers' counts per pool pair of a merged file: a (better), equal, b (better).
fn counts_per_pair(
    file: &Path,
    merged: &PreferenceDataset,
) -> Result<BTreeMap<usize, [usize; 3]>, LearnError> {
    let l = labelling_of(file, merged)?;
    let mut counts = BTreeMap::<usize, [usize; 3]>::new();
    for (r, &p) in merged.pairs.iter().zip(&l.source_pairs) {
        counts.entry(p).or_default()[category(r.label)] += 1;
    }
    Ok(counts)
}

/// Fleiss' kappa of a merged file (Fleiss 1971, with each pair's own number of answers n_i:
/// P_i = (sum_j n_ij^2 - n_i) / (n_i (n_i - 1)), p_j = sum_i n_ij / sum_i n_i); None when no
/// pool pair has two answers.
pub fn fleiss_kappa(
    file: &Path,
    merged: &PreferenceDataset,
) -> Result<Option<FleissKappa>, LearnError> {
    let counts = counts_per_pair(file, merged)?;
    let several: Vec<&[usize; 3]> = counts
        .values()
        .filter(|c| c.iter().sum::<usize>() >= 2)
        .collect();
    if several.is_empty() {
        return Ok(None);
    }
    let answers: usize = several.iter().map(|c| c.iter().sum::<usize>()).sum();
    let observed = several
        .iter()
        .map(|c| {
            let n = c.iter().sum::<usize>() as f64;
            (c.iter().map(|&x| (x * x) as f64).sum::<f64>() - n) / (n * (n - 1.0))
        })
        .sum::<f64>()
        / several.len() as f64;
    let chance: f64 = (0..3)
        .map(|j| {
            let share = several.iter().map(|c| c[j]).sum::<usize>() as f64 / answers as f64;
            share * share
        })
        .sum();
    Ok(Some(FleissKappa {
        pairs: several.len(),
        answers,
        observed,
        chance,
        kappa: (chance < 1.0).then(|| (observed - chance) / (1.0 - chance)),
    }))
}

/// How often one labeller gave the answer the others' majority gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MajorityAgreement {
    /// The labeller.
    pub labeller: String,
    /// Their answers on pairs where the other labellers have a strict majority answer.
    pub compared: usize,
    /// Fraction of those equal to it.
    pub rate: Option<f64>,
}

/// Per labeller, agreement with the majority of the *other* labellers of each pair (their own
/// answer left out, so one person is not compared with themselves; pairs where the others tie
/// are left out).
pub fn majority_agreement(
    file: &Path,
    merged: &PreferenceDataset,
) -> Result<Vec<MajorityAgreement>, LearnError> {
    let l = labelling_of(file, merged)?;
    let counts = counts_per_pair(file, merged)?;
    let mut tally = BTreeMap::<&str, (usize, usize)>::new();
    for ((r, &p), who) in merged.pairs.iter().zip(&l.source_pairs).zip(&l.labellers) {
        let mine = category(r.label);
        let mut others = counts[&p];
        others[mine] -= 1;
        let top = *others.iter().max().unwrap_or(&0);
        let winners: Vec<usize> = (0..3).filter(|&c| others[c] == top).collect();
        let entry = tally.entry(who).or_default();
        if top > 0 && winners.len() == 1 {
            entry.0 += 1;
            entry.1 += usize::from(winners[0] == mine);
        }
    }
    Ok(tally
        .into_iter()
        .map(|(who, (compared, same))| MajorityAgreement {
            labeller: who.to_string(),
            compared,
            rate: (compared > 0).then(|| same as f64 / compared as f64),
        })
        .collect())
}

/// Which label of a merged file trains.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelChoice {
    /// This labeller's answers only.
    Labeller(String),
    /// Per pool pair, the answer most labellers gave (a tie between answers: 0.5).
    Majority,
    /// Per pool pair, the mean answer (a soft label).
    Mean,
}

impl std::str::FromStr for LabelChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "majority" => Ok(Self::Majority),
            "mean" => Ok(Self::Mean),
            _ => match s.strip_prefix("labeller:") {
                Some(name) if !name.is_empty() => Ok(Self::Labeller(name.into())),
                _ => Err(format!(
                    "expected majority, mean or labeller:NAME, found {s}"
                )),
            },
        }
    }
}

/// One pair per pool pair of a merged file, labelled as `choice` says.
pub fn choose_labels(
    file: &Path,
    merged: &PreferenceDataset,
    choice: &LabelChoice,
) -> Result<PreferenceDataset, LearnError> {
    let l = labelling_of(file, merged)?;
    let mut by_pool = BTreeMap::<usize, Vec<usize>>::new();
    for (k, (&p, who)) in l.source_pairs.iter().zip(&l.labellers).enumerate() {
        if matches!(choice, LabelChoice::Labeller(n) if n != who) {
            continue;
        }
        by_pool.entry(p).or_default().push(k);
    }
    if by_pool.is_empty() {
        let names: BTreeSet<&String> = l.labellers.iter().collect();
        return Err(invalid(
            file,
            "extra.labelling.pair_labellers",
            &format!("answers by the chosen labeller (the file has {names:?})"),
            "none",
        ));
    }
    let records: Vec<PairRecord> = by_pool
        .values()
        .map(|ks| {
            let labels: Vec<f32> = ks.iter().map(|&k| merged.pairs[k].label).collect();
            let label = match choice {
                LabelChoice::Mean => labels.iter().sum::<f32>() / labels.len() as f32,
                _ => {
                    let mut count = [0usize; 3];
                    for &x in &labels {
                        count[category(x)] += 1;
                    }
                    let top = *count.iter().max().unwrap_or(&0);
                    let winners: Vec<usize> = (0..3).filter(|&c| count[c] == top).collect();
                    if winners.len() == 1 {
                        [0.0, 0.5, 1.0][winners[0]]
                    } else {
                        0.5
                    }
                }
            };
            let split = if ks
                .iter()
                .any(|&k| merged.pairs[k].split == Split::Validation)
            {
                Split::Validation
            } else {
                Split::Train
            };
            PairRecord {
                label,
                split,
                ..merged.pairs[ks[0]]
            }
        })
        .collect();
    let mut out = merged.subset(&records);
    let chosen: Vec<usize> = by_pool.keys().copied().collect();
    if let Some(serde_json::Value::Object(m)) = out.meta.extra.get_mut("labelling") {
        m.insert("source_pairs".into(), serde_json::json!(chosen));
        m.insert(
            "labels_chosen".into(),
            serde_json::to_value(choice).unwrap_or_default(),
        );
        m.remove("pair_labellers");
        m.remove("shown_swapped");
        m.remove("labelled_at_ms");
        if let LabelChoice::Labeller(name) = choice {
            m.insert("labeller".into(), name.clone().into());
        }
    }
    Ok(out)
}
