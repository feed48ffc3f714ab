//! People as the teacher: a round writes its queries as a label pool (`queries.safetensors`,
//! which the explorer's label tab opens with `?label=` or a file drop) and waits for an answers
//! file about that pool in a directory: the label tab's "download labels", or `ddt-train data
//! merge` of several people's (then each pair takes the majority's answer, ties 0.5). An
//! answers file names its pool by fingerprint; files about other pools are ignored and named.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::error::TrainerError;
use ddt_learn::dataset::file::{dataset_bytes, fingerprint, read_dataset};
use ddt_learn::dataset::merge::{choose_labels, labelling_of, LabelChoice};
use ddt_learn::dataset::PreferenceDataset;

/// How often the directory is looked at.
const POLL: Duration = Duration::from_millis(500);

/// Writes `pool` to `path` (atomically) and returns its fingerprint, the name answers give it.
pub fn write_queries(path: &Path, pool: &PreferenceDataset) -> Result<String, TrainerError> {
    let bytes = dataset_bytes(path, pool)?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(TrainerError::io(dir))?;
    }
    ddt_core::io::write_atomic(path, &bytes).map_err(TrainerError::io(path))?;
    Ok(fingerprint(&bytes))
}

/// The answers in `file` about the pool of `pool_fingerprint` ((pool pair, label)), or `None`
/// when the file is about another pool of the environment. Refuses a file that is not a file of
/// human labels, a file for another environment, pairs the pool
/// lacks, one person's pair answered twice, and labels that are not numbers in [0, 1] (checked
/// again when they are added).
pub fn answers_in(
    file: &Path,
    pool: &PreferenceDataset,
    pool_fingerprint: &str,
) -> Result<Option<Vec<(usize, f32)>>, TrainerError> {
    let d = read_dataset(file)?;
    if d.meta.environment != pool.meta.environment {
        return Err(TrainerError::invalid(
            file,
            "metadata.environment",
            format!("{:?} (the loop's)", pool.meta.environment),
            format!("{:?}", d.meta.environment),
        ));
    }
    let l = labelling_of(file, &d)?;
    if l.source_fingerprint != pool_fingerprint {
        return Ok(None);
    }
    let people: std::collections::BTreeSet<&String> = l.labellers.iter().collect();
    let (d, l) = if people.len() > 1 {
        let chosen = choose_labels(file, &d, &LabelChoice::Majority)?;
        let l = labelling_of(file, &chosen)?;
        (chosen, l)
    } else {
        (d, l)
    };
    let mut seen = std::collections::HashSet::new();
    let mut answers = Vec::with_capacity(l.source_pairs.len());
    for (k, &pair) in l.source_pairs.iter().enumerate() {
        if pair >= pool.pairs.len() {
            return Err(TrainerError::invalid(
                file,
                format!("extra.labelling.source_pairs[{k}]"),
                format!("a pair of the round's {} queries", pool.pairs.len()),
                pair,
            ));
        }
        if !seen.insert(pair) {
            return Err(TrainerError::invalid(
                file,
                format!("extra.labelling.source_pairs[{k}]"),
                "each query answered once",
                format!("pair {pair} again"),
            ));
        }
        let label = d.pairs[k].label;
        if !(0.0..=1.0).contains(&label) {
            return Err(TrainerError::invalid(
                file,
                format!("pairs[{k}].label"),
                "a label in [0, 1]",
                label,
            ));
        }
        answers.push((pair, label));
    }
    Ok(Some(answers))
}

/// Waits for an answers file about the pool of `pool_fingerprint` in `dir` (`.safetensors`
/// files, looked at in name order every half second), telling `note` once about each file that
/// answers another pool; an error after `timeout` without one.
pub fn wait_for_answers(
    dir: &Path,
    pool: &PreferenceDataset,
    pool_fingerprint: &str,
    timeout: Option<Duration>,
    note: &dyn Fn(&str),
) -> Result<(PathBuf, Vec<(usize, f32)>), TrainerError> {
    let started = Instant::now();
    let mut told = std::collections::HashSet::new();
    loop {
        let mut files: Vec<PathBuf> = match std::fs::read_dir(dir) {
            Ok(entries) => entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
                .collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(TrainerError::io(dir)(e)),
        };
        files.sort();
        for f in files {
            match answers_in(&f, pool, pool_fingerprint)? {
                Some(a) => return Ok((f, a)),
                None if told.insert(f.clone()) => note(&format!(
                    "ignoring {}: it answers another pool",
                    f.display()
                )),
                None => {}
            }
        }
        if timeout.is_some_and(|t| started.elapsed() >= t) {
            return Err(TrainerError::input(
                format!("answers in {}", dir.display()),
                format!(
                    "a file answering the queries of fingerprint {pool_fingerprint} within {} s",
                    timeout.map_or(0, |t| t.as_secs())
                ),
                "none",
            ));
        }
        std::thread::sleep(POLL);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ddt_learn::dataset::human::{human_dataset, HumanLabel, LabellingInfo};
    use ddt_learn::dataset::DatasetMeta;
    use ddt_learn::rlhf::clips::{ClipSet, Episode};

    fn pool() -> PreferenceDataset {
        let e = Episode {
            observations: (0..40).map(|v| v as f32).collect(),
            rewards: vec![1.0; 10],
        };
        let set = ClipSet::cut(&[e], 4, 2).unwrap();
        let mut meta = DatasetMeta::new("cartpole", "test", None, "unanswered");
        meta.feature_names = vec!["a".into(), "b".into(), "c".into(), "d".into()];
        set.pool(&[(0, 1), (2, 3), (4, 0)], meta).unwrap().0
    }

    /// A person's answers file about `pool` (as the label tab writes it) in `dir`.
    fn answers_file(
        dir: &Path,
        name: &str,
        pool: &PreferenceDataset,
        print: &str,
        who: &str,
        pairs: &[(usize, f32)],
    ) -> PathBuf {
        let labels: Vec<HumanLabel> = pairs
            .iter()
            .map(|&(pair, label)| HumanLabel {
                pair,
                label,
                swapped: false,
                held_out: false,
                at_ms: 0.0,
            })
            .collect();
        let info = LabellingInfo {
            labeller: who.into(),
            written: "2026-12-20T00:00:00Z".into(),
            source_name: "queries.safetensors".into(),
            source_fingerprint: print.into(),
            strategy: "random".into(),
            skipped: vec![],
        };
        let d = human_dataset(pool, &labels, &info).unwrap();
        let path = dir.join(name);
        ddt_learn::dataset::file::write_dataset(&path, &d).unwrap();
        path
    }

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ddt-answers-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_round_reads_the_answers_to_its_own_pool_and_ignores_others() {
        let dir = temp("own");
        let pool = pool();
        let print = write_queries(&dir.join("round/queries.safetensors"), &pool).unwrap();
        let answers = dir.join("answers");
        std::fs::create_dir_all(&answers).unwrap();
        answers_file(
            &answers,
            "a-old.safetensors",
            &pool,
            "sha256:another",
            "ada",
            &[(0, 1.0)],
        );
        answers_file(
            &answers,
            "b.safetensors",
            &pool,
            &print,
            "ada",
            &[(2, 0.0), (0, 0.5)],
        );
        let notes = std::sync::Mutex::new(Vec::new());
        let (file, got) = wait_for_answers(
            &answers,
            &pool,
            &print,
            Some(Duration::from_secs(5)),
            &|n| notes.lock().unwrap().push(n.to_string()),
        )
        .unwrap();
        assert!(file.ends_with("b.safetensors"));
        assert_eq!(got, vec![(2, 0.0), (0, 0.5)]);
        assert!(notes.lock().unwrap()[0].contains("a-old.safetensors: it answers another pool"));
        // Several people's merged file: the majority per pair (ties 0.5).
        let bo = answers_file(
            &answers,
            "bo.safetensors",
            &pool,
            &print,
            "bo",
            &[(2, 1.0), (1, 1.0)],
        );
        let cy = answers_file(&answers, "cy.safetensors", &pool, &print, "cy", &[(2, 1.0)]);
        let files: Vec<(PathBuf, PreferenceDataset)> = [answers.join("b.safetensors"), bo, cy]
            .into_iter()
            .map(|p| {
                let d = read_dataset(&p).unwrap();
                (p, d)
            })
            .collect();
        let merged = ddt_learn::dataset::merge::merge(&files).unwrap();
        let m = dir.join("merged.safetensors");
        ddt_learn::dataset::file::write_dataset(&m, &merged).unwrap();
        let mut got = answers_in(&m, &pool, &print).unwrap().unwrap();
        got.sort_by_key(|a| a.0);
        assert_eq!(got, vec![(0, 0.5), (1, 1.0), (2, 1.0)]);
    }

    #[test]
    fn bad_answers_files_are_refused_by_name() {
        let dir = temp("bad");
        let pool = pool();
        let print = write_queries(&dir.join("queries.safetensors"), &pool).unwrap();
        let good = answers_file(
            &dir,
            "good.safetensors",
            &pool,
            &print,
            "ada",
            &[(0, 1.0), (1, 0.0)],
        );
        let mut d = read_dataset(&good).unwrap();
        let rewrite = |name: &str, d: &PreferenceDataset| {
            let p = dir.join(name);
            ddt_learn::dataset::file::write_dataset(&p, d).unwrap();
            p
        };
        let set_pairs = |d: &mut PreferenceDataset, pairs: serde_json::Value| {
            d.meta.extra.get_mut("labelling").unwrap()["source_pairs"] = pairs;
        };
        set_pairs(&mut d, serde_json::json!([0, 7]));
        let unknown = rewrite("unknown.safetensors", &d);
        set_pairs(&mut d, serde_json::json!([1, 1]));
        let twice = rewrite("twice.safetensors", &d);
        set_pairs(&mut d, serde_json::json!([0, 1]));
        d.meta.environment = "mnist-0-3".into();
        let other = rewrite("other.safetensors", &d);
        for (file, says) in [
            (unknown, "a pair of the round's 3 queries"),
            (twice, "each query answered once"),
            (other, "metadata.environment"),
        ] {
            let err = answers_in(&file, &pool, &print).unwrap_err().to_string();
            assert!(
                err.contains(says) && err.contains(file.to_str().unwrap()),
                "{err}"
            );
        }
        let err = wait_for_answers(
            &dir.join("none"),
            &pool,
            &print,
            Some(Duration::from_millis(10)),
            &|_| {},
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("within 0 s") && err.contains(&print), "{err}");
    }
}
