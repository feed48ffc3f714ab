//! The preference dataset: observations, snippets (index ranges of steps), labelled pairs;
//! [`file`] is its safetensors file (`trainer/DATASETS.md`), [`store`] the observations,
//! [`subset`] a dataset cut down to some of its pairs, [`human`] a person's labels of a pool, [`merge`]
//! several people's.

pub mod file;
pub mod human;
pub mod merge;
pub mod store;
pub mod subset;

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use crate::dataset::store::{ObservationData, ObservationStore};
use crate::error::LearnError;
use crate::rng::Rng;

/// The value of the metadata's `format` field.
pub const DATASET_FORMAT: &str = "ddt-preferences";
/// The only dataset version this reader knows.
pub const DATASET_VERSION: u32 = 1;
/// Classes an observation may carry (`observation_classes`: 0 ..= this - 1), a bound on what a
/// classification tree's leaves allocate.
pub const MAX_CLASSES: usize = 1024;

/// Which part of the data a pair belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Split {
    /// Training pairs (stored as 0).
    Train,
    /// Validation pairs (stored as 1); never built from training images or episodes.
    Validation,
}

/// A snippet: `len` consecutive entries of the dataset's `steps`, from `offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnippetRecord {
    /// First entry in `steps`.
    pub offset: usize,
    /// Number of states.
    pub len: usize,
    /// True return (for evaluation only; NaN when unknown, e.g. human-labelled data).
    pub true_return: f32,
}

/// A labelled pair of snippets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairRecord {
    /// First snippet.
    pub a: usize,
    /// Second snippet.
    pub b: usize,
    /// Probability that `b` is preferred: 1, 0, or 0.5 for a tie (any value in [0, 1]).
    pub label: f32,
    /// Train or validation.
    pub split: Split,
}

/// Metadata stored with a dataset (JSON in the file's header).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetMeta {
    /// Always [`DATASET_FORMAT`].
    pub format: String,
    /// Always [`DATASET_VERSION`].
    pub version: u32,
    /// `cartpole`, `mnist-0-3`, ... or the user's own name.
    pub environment: String,
    /// Where observations came from.
    pub source: String,
    /// Seed of the generating run, if generated.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Who labelled the pairs.
    pub labeler: String,
    /// One name per observation value, for feature observations.
    #[serde(default)]
    pub feature_names: Vec<String>,
    /// The features a reward model reads by default (CartPole: cart position and pole angle).
    #[serde(default)]
    pub reward_features: Option<Vec<usize>>,
    /// Everything else: the generating config, creation time, ...
    #[serde(default)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl DatasetMeta {
    /// Metadata with the required fields.
    pub fn new(environment: &str, source: &str, seed: Option<u64>, labeler: &str) -> Self {
        Self {
            format: DATASET_FORMAT.into(),
            version: DATASET_VERSION,
            environment: environment.into(),
            source: source.into(),
            seed,
            labeler: labeler.into(),
            feature_names: Vec::new(),
            reward_features: None,
            extra: Default::default(),
        }
    }
}

/// Observations, snippets and labelled pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct PreferenceDataset {
    /// The observations.
    pub observations: ObservationStore,
    /// [T] observation row of each step; snippets are ranges of this.
    pub steps: Vec<usize>,
    /// The snippets.
    pub snippets: Vec<SnippetRecord>,
    /// The pairs.
    pub pairs: Vec<PairRecord>,
    /// Per observation row: its class (the digit of an MNIST image), or `None` where it has
    /// none; `None` altogether when the file has no `observation_classes` tensor. What the
    /// classification objective trains on ([`crate::classify`]).
    pub observation_classes: Option<Vec<Option<u16>>>,
    /// Metadata.
    pub meta: DatasetMeta,
}

impl PreferenceDataset {
    /// Checks every index and label; `file` names the source in errors.
    pub fn validate(&self, file: &Path) -> Result<(), LearnError> {
        let m = &self.meta;
        if m.format != DATASET_FORMAT {
            return Err(LearnError::invalid(
                file,
                "metadata.format",
                format!("\"{DATASET_FORMAT}\""),
                format!("{:?}", m.format),
            ));
        }
        if m.version != DATASET_VERSION {
            return Err(LearnError::invalid(
                file,
                "metadata.version",
                DATASET_VERSION.to_string(),
                m.version,
            ));
        }
        let row = self.observations.row_len();
        if row == 0 {
            return Err(LearnError::invalid(
                file,
                "observations",
                "observations with at least one value",
                format!("shape {:?}", self.observations.shape),
            ));
        }
        if !m.feature_names.is_empty() && m.feature_names.len() != row {
            return Err(LearnError::invalid(
                file,
                "metadata.feature_names",
                format!("{row} names (one per observation value)"),
                m.feature_names.len(),
            ));
        }
        for (j, name) in m.feature_names.iter().enumerate() {
            ddt_core::format::check_name(name).map_err(|found| {
                LearnError::invalid(
                    file,
                    format!("metadata.feature_names[{j}]"),
                    format!(
                        "1..={} characters without control characters",
                        ddt_core::format::MAX_NAME_CHARS
                    ),
                    found,
                )
            })?;
        }
        if let Some(f) = m
            .reward_features
            .as_ref()
            .and_then(|f| f.iter().find(|&&j| j >= row))
        {
            return Err(LearnError::invalid(
                file,
                "metadata.reward_features",
                format!("feature indices < {row}"),
                f,
            ));
        }
        if let ObservationData::F32(v) = &self.observations.data {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(LearnError::invalid(
                    file,
                    format!("observations (value {i})"),
                    "finite numbers",
                    v[i],
                ));
            }
        }
        if let Some(classes) = &self.observation_classes {
            if classes.len() != self.observations.len() {
                return Err(LearnError::invalid(
                    file,
                    "observation_classes",
                    format!(
                        "{} classes (one per observation row)",
                        self.observations.len()
                    ),
                    classes.len(),
                ));
            }
            if let Some(i) = classes
                .iter()
                .position(|c| c.is_some_and(|c| usize::from(c) >= MAX_CLASSES))
            {
                return Err(LearnError::invalid(
                    file,
                    format!("observation_classes[{i}]"),
                    format!("-1 (no class) or a class 0..{MAX_CLASSES}"),
                    format!("{:?}", classes[i]),
                ));
            }
        }
        self.validate_indices(file)
    }

    /// Checks steps, snippets and pairs point inside what they index, and the labels.
    fn validate_indices(&self, file: &Path) -> Result<(), LearnError> {
        let n_obs = self.observations.len();
        if let Some(t) = self.steps.iter().position(|&s| s >= n_obs) {
            return Err(LearnError::invalid(
                file,
                format!("steps[{t}]"),
                format!("an observation row < {n_obs}"),
                self.steps[t],
            ));
        }
        for (i, s) in self.snippets.iter().enumerate() {
            if s.len == 0
                || s.offset
                    .checked_add(s.len)
                    .is_none_or(|end| end > self.steps.len())
            {
                return Err(LearnError::invalid(
                    file,
                    format!("snippets[{i}]"),
                    format!("a non-empty range inside steps (0..{})", self.steps.len()),
                    format!("offset {} length {}", s.offset, s.len),
                ));
            }
        }
        let n_snip = self.snippets.len();
        for (i, p) in self.pairs.iter().enumerate() {
            if p.a >= n_snip || p.b >= n_snip {
                return Err(LearnError::invalid(
                    file,
                    format!("pairs[{i}]"),
                    format!("snippet indices < {n_snip}"),
                    format!("({}, {})", p.a, p.b),
                ));
            }
            if !(0.0..=1.0).contains(&p.label) {
                return Err(LearnError::invalid(
                    file,
                    format!("labels[{i}]"),
                    "a probability in [0, 1]",
                    p.label,
                ));
            }
        }
        Ok(())
    }

    /// Indices of the pairs of one split.
    pub fn pair_indices(&self, split: Split) -> Vec<usize> {
        (0..self.pairs.len())
            .filter(|&i| self.pairs[i].split == split)
            .collect()
    }

    /// The observation rows of a snippet.
    pub fn snippet_steps(&self, snippet: usize) -> &[usize] {
        let s = self.snippets[snippet];
        &self.steps[s.offset..s.offset + s.len]
    }

    /// Appends the observations of a snippet as f32 to `out` ([len * row_len]).
    pub fn extend_snippet(&self, snippet: usize, out: &mut Vec<f32>) {
        let row = self.observations.row_len();
        for &r in self.snippet_steps(snippet) {
            let start = out.len();
            out.resize(start + row, 0.0);
            self.observations.row_into(r, &mut out[start..]);
        }
    }

    /// Splits `indices` into batches of at most `batch_size`, shuffled when `rng` is given.
    pub fn batches(indices: &[usize], batch_size: usize, rng: Option<&mut Rng>) -> Vec<Vec<usize>> {
        let mut idx = indices.to_vec();
        if let Some(r) = rng {
            r.shuffle(&mut idx);
        }
        idx.chunks(batch_size.max(1))
            .map(<[usize]>::to_vec)
            .collect()
    }

    /// "observation classes (n rows without one): class: count, ..." when the file has classes.
    fn class_counts(&self) -> Option<String> {
        let classes = self.observation_classes.as_ref()?;
        let mut counts = std::collections::BTreeMap::<u16, usize>::new();
        for c in classes.iter().flatten() {
            *counts.entry(*c).or_default() += 1;
        }
        let listed: Vec<String> = counts.iter().map(|(c, n)| format!("{c}: {n}")).collect();
        Some(format!(
            "observation classes ({} rows without one): {}",
            classes.iter().filter(|c| c.is_none()).count(),
            listed.join(", ")
        ))
    }

    /// A text summary: counts, label balance, snippet lengths, return histograms.
    pub fn summary(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let m = &self.meta;
        let _ = writeln!(
            s,
            "environment: {}   source: {}   seed: {}",
            m.environment,
            m.source,
            m.seed.map_or("-".into(), |v| v.to_string())
        );
        let _ = writeln!(s, "labeler: {}", m.labeler);
        let kind = match &self.observations.data {
            ObservationData::F32(_) => "f32".to_string(),
            ObservationData::U8 { scale, .. } => format!("u8 x {scale}"),
        };
        let _ = writeln!(
            s,
            "observations: {} of shape {:?} ({kind}); steps: {}; snippets: {}",
            self.observations.len(),
            self.observations.shape,
            self.steps.len(),
            self.snippets.len()
        );
        if !m.feature_names.is_empty() {
            let _ = writeln!(
                s,
                "features: {}{}",
                m.feature_names.join(", "),
                m.reward_features
                    .as_ref()
                    .map_or(String::new(), |f| format!(
                        " (reward model reads {:?})",
                        f.iter()
                            .map(|&j| m.feature_names[j].as_str())
                            .collect::<Vec<_>>()
                    ))
            );
        }
        if let Some(line) = self.class_counts() {
            let _ = writeln!(s, "{line}");
        }
        for split in [Split::Train, Split::Validation] {
            let idx = self.pair_indices(split);
            let name = if split == Split::Train {
                "train"
            } else {
                "validation"
            };
            if idx.is_empty() {
                let _ = writeln!(s, "{name}: 0 pairs");
                continue;
            }
            let b = idx.iter().filter(|&&i| self.pairs[i].label > 0.5).count();
            let ties = idx.iter().filter(|&&i| self.pairs[i].label == 0.5).count();
            let lens: Vec<usize> = idx
                .iter()
                .flat_map(|&i| {
                    [
                        self.snippets[self.pairs[i].a].len,
                        self.snippets[self.pairs[i].b].len,
                    ]
                })
                .collect();
            let (lo, hi) = (
                lens.iter().min().copied().unwrap_or(0),
                lens.iter().max().copied().unwrap_or(0),
            );
            let _ = writeln!(
                s,
                "{name}: {} pairs; second preferred {:.1}%, first preferred {:.1}%, ties {:.1}%; snippet length {}",
                idx.len(),
                100.0 * b as f64 / idx.len() as f64,
                100.0 * (idx.len() - b - ties) as f64 / idx.len() as f64,
                100.0 * ties as f64 / idx.len() as f64,
                if lo == hi { lo.to_string() } else { format!("{lo}..{hi}") }
            );
            let returns: Vec<f32> = idx
                .iter()
                .flat_map(|&i| {
                    [
                        self.snippets[self.pairs[i].a].true_return,
                        self.snippets[self.pairs[i].b].true_return,
                    ]
                })
                .filter(|r| r.is_finite())
                .collect();
            if !returns.is_empty() {
                s.push_str(&histogram(
                    &format!("{name} snippet true returns"),
                    &returns,
                    10,
                ));
            }
        }
        s
    }
}

/// A text histogram with `bins` equal-width bins.
pub fn histogram(title: &str, values: &[f32], bins: usize) -> String {
    use std::fmt::Write;
    let lo = values.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut out = format!("  {title} (n = {}, min {lo}, max {hi}):\n", values.len());
    if !(lo.is_finite() && hi.is_finite()) {
        return out;
    }
    // Integer-valued data (returns of 0/1 rewards, digit sums) gets one bin per integer.
    let integers = values.iter().all(|v| v.fract() == 0.0) && hi - lo < 40.0;
    let (bins, width) = if integers {
        ((hi - lo) as usize + 1, 1.0)
    } else if hi > lo {
        (bins.max(1), (hi - lo) / bins.max(1) as f32)
    } else {
        (1, 1.0)
    };
    let mut counts = vec![0usize; bins];
    for &v in values {
        let b = (((v - lo) / width) as usize).min(bins - 1);
        counts[b] += 1;
    }
    let max = counts.iter().copied().max().unwrap_or(1).max(1);
    for (b, c) in counts.iter().enumerate() {
        let start = lo + b as f32 * width;
        let bar = "#".repeat((40 * c).div_ceil(max).min(40));
        if integers {
            let _ = writeln!(out, "    {start:>6} {c:>7} {bar}");
        } else {
            let _ = writeln!(
                out,
                "    [{start:>8.2}, {:>8.2}) {c:>7} {bar}",
                start + width
            );
        }
    }
    out
}
