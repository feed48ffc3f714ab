//! Distillation: a reward tree taught by another reward model (the teacher), and how faithful
//! it is. The teacher gives a reward to every observation of a dataset (a model the project can
//! evaluate, or per-state rewards computed anywhere, `trainer/DATASETS.md`); each pair is then
//! relabelled with the teacher's preference probability sigmoid(R_b - R_a) of the snippets'
//! summed rewards (Bradley-Terry's own model of a preference), and the tree trains on those soft
//! labels with the usual loss. Fidelity is measured on held-out pairs and states.

use ndarray::Array2;

use crate::dataset::{PreferenceDataset, Split};
use crate::error::LearnError;
use crate::pairs::{order_credit, StateRewards};

/// Observation rows a teacher model is evaluated on at once (bounds the gathered states).
const TEACHER_CHUNK_ROWS: usize = 4096;

/// The one tensor of a teacher-rewards file (`trainer/DATASETS.md`).
pub const TEACHER_REWARDS_TENSOR: &str = "rewards";

/// Largest header of a teacher-rewards file, in bytes (it names one tensor).
const MAX_TEACHER_HEADER: usize = 1 << 20;

/// The per-observation rewards in a teacher-rewards file's `bytes` (safetensors: one F32 tensor
/// `rewards` of shape [rows], the dataset's observation rows in order), checked: the size
/// before anything is parsed, then dtype, shape and finiteness. `file` names it in errors.
pub fn parse_teacher_rewards(
    bytes: &[u8],
    rows: usize,
    file: &std::path::Path,
) -> Result<Vec<f32>, LearnError> {
    let most = rows
        .checked_mul(4)
        .and_then(|n| n.checked_add(8 + MAX_TEACHER_HEADER))
        .unwrap_or(usize::MAX);
    if bytes.len() > most {
        return Err(LearnError::invalid(
            file,
            "file size",
            format!("at most {most} bytes ({rows} f32 rewards and a header)"),
            format!("{} bytes", bytes.len()),
        ));
    }
    let parsed = safetensors::SafeTensors::deserialize(bytes)
        .map_err(|e| LearnError::invalid(file, "safetensors layout", "a safetensors file", e))?;
    let tensor = parsed.tensor(TEACHER_REWARDS_TENSOR).map_err(|_| {
        LearnError::invalid(
            file,
            TEACHER_REWARDS_TENSOR,
            "an F32 tensor named `rewards`",
            format!("tensors {:?}", parsed.names()),
        )
    })?;
    if tensor.dtype() != safetensors::Dtype::F32 || tensor.shape() != [rows] {
        return Err(LearnError::invalid(
            file,
            TEACHER_REWARDS_TENSOR,
            format!("F32 of shape [{rows}] (one per observation row of the dataset)"),
            format!("{:?} of shape {:?}", tensor.dtype(), tensor.shape()),
        ));
    }
    let rewards: Vec<f32> = tensor
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    check_teacher_rewards(&rewards, rows, &file.display().to_string())?;
    Ok(rewards)
}

/// [`parse_teacher_rewards`] of the file at `path`, its size checked before it is read.
#[cfg(not(target_arch = "wasm32"))]
pub fn read_teacher_rewards(path: &std::path::Path, rows: usize) -> Result<Vec<f32>, LearnError> {
    let most = (rows as u64).saturating_mul(4) + 8 + MAX_TEACHER_HEADER as u64;
    let expected = format!("at most {most} bytes ({rows} f32 rewards and a header)");
    let bytes = crate::snapshot::read_at_most(path, most, &expected)?;
    parse_teacher_rewards(&bytes, rows, path)
}

/// A teacher-rewards file's bytes for `rewards` (what numpy users write with
/// `safetensors.numpy.save_file({"rewards": r.astype(np.float32)}, path)`).
pub fn teacher_rewards_bytes(rewards: &[f32]) -> Result<Vec<u8>, LearnError> {
    let data: Vec<u8> = rewards.iter().flat_map(|r| r.to_le_bytes()).collect();
    let view =
        safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![rewards.len()], &data)
            .map_err(|e| LearnError::input("teacher rewards", "a tensor", e))?;
    safetensors::serialize([(TEACHER_REWARDS_TENSOR, view)], None)
        .map_err(|e| LearnError::input("teacher rewards", "serialisable", e))
}

/// The teacher's reward of every observation row of `dataset`: `model` evaluated on the
/// `features` of each row (its soft reward), in chunks. Refuses non-finite rewards.
pub fn teacher_rewards(
    model: &dyn StateRewards,
    dataset: &PreferenceDataset,
    features: &[usize],
) -> Result<Vec<f32>, LearnError> {
    let rows = dataset.observations.len();
    let mut buf = vec![0.0; dataset.observations.row_len()];
    let mut rewards = Vec::with_capacity(rows);
    for start in (0..rows).step_by(TEACHER_CHUNK_ROWS) {
        let end = (start + TEACHER_CHUNK_ROWS).min(rows);
        let mut flat = Vec::with_capacity((end - start) * features.len());
        for r in start..end {
            dataset.observations.row_into(r, &mut buf);
            flat.extend(features.iter().map(|&j| buf[j]));
        }
        let states = Array2::from_shape_vec((end - start, features.len()), flat)
            .map_err(|e| LearnError::input("teacher states", "a matrix", e))?;
        let (soft, _) = model.rewards(states.view())?;
        rewards.extend(soft);
    }
    check_teacher_rewards(&rewards, rows, "teacher model")?;
    Ok(rewards)
}

/// Checks per-observation teacher rewards: one per observation row, all finite.
pub fn check_teacher_rewards(rewards: &[f32], rows: usize, what: &str) -> Result<(), LearnError> {
    if rewards.len() != rows {
        return Err(LearnError::input(
            what,
            format!("{rows} rewards (one per observation row of the dataset)"),
            rewards.len(),
        ));
    }
    if let Some((i, r)) = rewards.iter().enumerate().find(|(_, r)| !r.is_finite()) {
        return Err(LearnError::input(
            format!("{what}: reward of observation {i}"),
            "a finite number",
            r,
        ));
    }
    Ok(())
}

/// Each snippet's summed teacher reward (f64 sums of the f32 per-state rewards); `rewards`
/// must hold one finite value per observation row.
pub fn snippet_sums(dataset: &PreferenceDataset, rewards: &[f32]) -> Result<Vec<f64>, LearnError> {
    check_teacher_rewards(rewards, dataset.observations.len(), "teacher rewards")?;
    Ok((0..dataset.snippets.len())
        .map(|s| {
            dataset
                .snippet_steps(s)
                .iter()
                .map(|&r| f64::from(rewards[r]))
                .sum()
        })
        .collect())
}

/// `dataset` with every pair's label replaced by the teacher's preference probability
/// sigmoid(R_b - R_a) (same pairs, splits and observations); its labeler names the teacher.
pub fn relabel(
    dataset: &PreferenceDataset,
    rewards: &[f32],
    teacher: &str,
) -> Result<PreferenceDataset, LearnError> {
    let sums = snippet_sums(dataset, rewards)?;
    let mut taught = dataset.clone();
    for p in &mut taught.pairs {
        let margin = sums[p.b] - sums[p.a];
        p.label = (1.0 / (1.0 + (-margin).exp())) as f32;
    }
    taught.meta.labeler = format!("distilled from {teacher}");
    Ok(taught)
}

/// The regression objective's targets: the teacher's per-state `rewards` mapped affinely onto
/// the student's reward range [`lo`, `hi`] (its leaves' range), the smallest to `lo` and the
/// largest to `hi`, since a Bradley-Terry reward means only its differences: shift and scale are
/// free, and this choice makes every target reachable. All equal: every target is the middle.
pub fn regression_targets(rewards: &[f32], lo: f32, hi: f32) -> Vec<f32> {
    let (min, max) = rewards
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &r| {
            (a.min(r), b.max(r))
        });
    let spread = f64::from(max) - f64::from(min);
    rewards
        .iter()
        .map(|&r| {
            if spread > 0.0 {
                let unit = (f64::from(r) - f64::from(min)) / spread;
                (f64::from(lo) + unit * (f64::from(hi) - f64::from(lo))) as f32
            } else {
                0.5 * (lo + hi)
            }
        })
        .collect()
}

/// How faithfully a student reproduces its teacher, on held-out data.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fidelity {
    /// Held-out (validation) pairs compared.
    pub pairs: usize,
    /// Fraction of those pairs the student orders as the teacher does (the teacher's ties are
    /// left out; a student tie counts half, as [`order_credit`] scores).
    pub pair_agreement: f64,
    /// Distinct observation rows of the held-out pairs' snippets.
    pub states: usize,
    /// Spearman rank correlation of student and teacher per-state rewards on those rows
    /// (average ranks for ties; NaN when either side is constant).
    pub spearman: f64,
    /// Preference accuracy of the student on the dataset's own labels (the same pairs, the
    /// same rule as training's accuracy: [`order_credit`]).
    pub own_label_accuracy: f64,
}

/// The student's [`Fidelity`] to `rewards` (the teacher's, one per observation row) on the
/// validation pairs of `dataset` (the original, not the relabelled one).
pub fn fidelity(
    student: &dyn StateRewards,
    rewards: &[f32],
    dataset: &PreferenceDataset,
    features: &[usize],
) -> Result<Fidelity, LearnError> {
    let teacher_sums = snippet_sums(dataset, rewards)?;
    let held_out = dataset.pair_indices(Split::Validation);
    if held_out.is_empty() {
        return Err(LearnError::input(
            "fidelity",
            "a dataset with validation pairs",
            "none",
        ));
    }
    let mut rows: Vec<usize> = held_out
        .iter()
        .flat_map(|&i| {
            let p = dataset.pairs[i];
            [p.a, p.b]
        })
        .flat_map(|s| dataset.snippet_steps(s).iter().copied())
        .collect();
    rows.sort_unstable();
    rows.dedup();
    let student_rewards = rewards_of_rows(student, dataset, &rows, features)?;
    let teacher_rewards: Vec<f32> = rows.iter().map(|&r| rewards[r]).collect();
    let mut by_row = vec![0.0f32; dataset.observations.len()];
    for (&r, &v) in rows.iter().zip(&student_rewards) {
        by_row[r] = v;
    }
    let student_sums = snippet_sums(dataset, &by_row)?;
    // Teacher ties are left out of the agreement; soft labels out of the accuracy.
    let (mut agree, mut decided, mut own, mut own_decided) = (0.0, 0usize, 0.0, 0usize);
    for &i in &held_out {
        let p = dataset.pairs[i];
        let (sa, sb) = (student_sums[p.a], student_sums[p.b]);
        let (ta, tb) = (teacher_sums[p.a], teacher_sums[p.b]);
        if ta != tb {
            let teacher_label = if tb > ta { 1.0 } else { 0.0 };
            agree += order_credit(sa, sb, teacher_label).unwrap_or(0.0);
            decided += 1;
        }
        if let Some(credit) = order_credit(sa, sb, p.label) {
            own += credit;
            own_decided += 1;
        }
    }
    Ok(Fidelity {
        pairs: held_out.len(),
        pair_agreement: agree / decided.max(1) as f64,
        states: rows.len(),
        spearman: spearman(&student_rewards, &teacher_rewards),
        own_label_accuracy: own / own_decided.max(1) as f64,
    })
}

/// `model`'s soft reward of each of `rows` (observation indices of `dataset`).
fn rewards_of_rows(
    model: &dyn StateRewards,
    dataset: &PreferenceDataset,
    rows: &[usize],
    features: &[usize],
) -> Result<Vec<f32>, LearnError> {
    let mut buf = vec![0.0; dataset.observations.row_len()];
    let mut out = Vec::with_capacity(rows.len());
    for chunk in rows.chunks(TEACHER_CHUNK_ROWS) {
        let mut flat = Vec::with_capacity(chunk.len() * features.len());
        for &r in chunk {
            dataset.observations.row_into(r, &mut buf);
            flat.extend(features.iter().map(|&j| buf[j]));
        }
        let states = Array2::from_shape_vec((chunk.len(), features.len()), flat)
            .map_err(|e| LearnError::input("student states", "a matrix", e))?;
        out.extend(model.rewards(states.view())?.0);
    }
    Ok(out)
}

/// Ranks from 1, ties given the average of the ranks they span.
fn average_ranks(values: &[f32]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && values[order[end]] == values[order[start]] {
            end += 1;
        }
        // Positions start..end hold ranks start+1..=end: their mean.
        let rank = (start + end + 1) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = rank;
        }
        start = end;
    }
    ranks
}

/// Spearman's rank correlation: Pearson's correlation of the average ranks (NaN when either
/// side has no spread, or fewer than two values).
pub fn spearman(a: &[f32], b: &[f32]) -> f64 {
    let (ra, rb) = (average_ranks(a), average_ranks(b));
    let n = ra.len().min(rb.len());
    if n < 2 {
        return f64::NAN;
    }
    let mean = |r: &[f64]| r.iter().sum::<f64>() / n as f64;
    let (ma, mb) = (mean(&ra[..n]), mean(&rb[..n]));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa == 0.0 || sbb == 0.0 {
        return f64::NAN;
    }
    sab / (saa * sbb).sqrt()
}

#[cfg(test)]
#[cfg(not(target_arch = "wasm32"))]
mod tests {
    use super::*;

    #[test]
    fn ranks_average_over_ties() {
        assert_eq!(average_ranks(&[10.0, 30.0, 20.0]), vec![1.0, 3.0, 2.0]);
        assert_eq!(
            average_ranks(&[5.0, 5.0, 1.0, 5.0]),
            vec![3.0, 3.0, 1.0, 3.0]
        );
    }

    #[test]
    fn spearman_of_known_orders() {
        // Monotone -> 1; reversed -> -1.
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 25.0, 100.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        // By hand: ranks a = (1, 2, 3, 4), b = (2, 1, 4, 3): d^2 sums to 4, rho = 1 - 6*4/60 = 0.6.
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[2.0, 1.0, 4.0, 3.0]) - 0.6).abs() < 1e-12);
        assert!(spearman(&[1.0, 1.0], &[1.0, 2.0]).is_nan());
    }

    #[test]
    fn teacher_reward_files_round_trip_and_bad_ones_are_named() {
        let path = std::path::Path::new("r.safetensors");
        let bytes = teacher_rewards_bytes(&[1.5, -2.0, 0.25]).unwrap();
        assert_eq!(
            parse_teacher_rewards(&bytes, 3, path).unwrap(),
            vec![1.5, -2.0, 0.25]
        );
        let e = parse_teacher_rewards(&bytes, 4, path)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("r.safetensors") && e.contains("shape [4]") && e.contains("[3]"),
            "{e}"
        );
        let e = parse_teacher_rewards(b"junk", 3, path)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("r.safetensors") && e.contains("safetensors"),
            "{e}"
        );
        let nan = teacher_rewards_bytes(&[1.0, f32::NAN, 0.0]).unwrap();
        let e = parse_teacher_rewards(&nan, 3, path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("reward of observation 1"), "{e}");
        let huge = vec![0u8; 8 + (1 << 20) + 4 * 3 + 1];
        let e = parse_teacher_rewards(&huge, 3, path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("file size"), "{e}");
    }

    #[test]
    fn bad_teacher_rewards_are_named() {
        let e = check_teacher_rewards(&[1.0, 2.0], 3, "rewards.safetensors").unwrap_err();
        assert!(e.to_string().contains("3 rewards"), "{e}");
        let e = check_teacher_rewards(&[1.0, f32::NAN, 2.0], 3, "r").unwrap_err();
        assert!(e.to_string().contains("reward of observation 1"), "{e}");
    }
}
