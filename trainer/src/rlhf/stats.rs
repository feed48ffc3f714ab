//! Aggregates over seeds as rliable reports them (Agarwal et al. 2021): the interquartile mean
//! (the mean of the middle 50% of runs, scipy's `trim_mean(x, 0.25)`: `floor(n / 4)` runs cut
//! from each end) and a 95% percentile bootstrap interval of it. With one task the stratified
//! bootstrap is the plain one: resample the n runs with replacement, take each resample's IQM,
//! and report the 2.5th and 97.5th percentiles of those.

use serde::{Deserialize, Serialize};

use ddt_learn::rng::Rng;

/// Bootstrap resamples (rliable's default).
pub const RESAMPLES: usize = 50_000;

/// An interquartile mean with its 95% interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// The IQM of the runs.
    pub iqm: f64,
    /// 2.5th percentile of the bootstrap IQMs.
    pub low: f64,
    /// 97.5th percentile.
    pub high: f64,
    /// The mean of the runs.
    pub mean: f64,
    /// Runs.
    pub runs: usize,
}

/// scipy's `trim_mean(values, 0.25)`; NaN for no values.
pub fn iqm(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let middle = &v[cut..v.len() - cut];
    if middle.is_empty() {
        return f64::NAN;
    }
    middle.iter().sum::<f64>() / middle.len() as f64
}

/// The `q`-quantile of sorted `v` by linear interpolation (numpy's default).
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// The IQM of `values` and its 95% percentile bootstrap interval over `resamples` resamples
/// drawn from `seed`.
pub fn iqm_interval(values: &[f64], resamples: usize, seed: u64) -> Interval {
    let n = values.len();
    if n == 0 {
        return Interval {
            iqm: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
            mean: f64::NAN,
            runs: 0,
        };
    }
    let mut rng = Rng::new(seed);
    let mut draws = vec![0.0; n];
    let mut stats: Vec<f64> = (0..resamples.max(1))
        .map(|_| {
            for d in &mut draws {
                *d = values[rng.below(n)];
            }
            iqm(&draws)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    Interval {
        iqm: iqm(values),
        low: quantile(&stats, 0.025),
        high: quantile(&stats, 0.975),
        mean: values.iter().sum::<f64>() / n as f64,
        runs: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_is_scipys_trimmed_mean() {
        // 10 runs: floor(2.5) = 2 cut from each end, the mean of the middle six.
        let v = [9.0, 1.0, 8.0, 2.0, 7.0, 3.0, 6.0, 4.0, 5.0, 100.0];
        assert_eq!(iqm(&v), (3.0 + 4.0 + 5.0 + 6.0 + 7.0 + 8.0) / 6.0);
        // Three runs: nothing cut.
        assert_eq!(iqm(&[1.0, 2.0, 6.0]), 3.0);
        assert!(iqm(&[]).is_nan());
        assert_eq!(quantile(&[0.0, 10.0], 0.25), 2.5);
    }

    #[test]
    fn intervals_cover_the_iqm_and_collapse_on_equal_runs() {
        let v: Vec<f64> = (0..10).map(f64::from).collect();
        let i = iqm_interval(&v, 2_000, 1);
        assert!(i.low < i.iqm && i.iqm < i.high, "{i:?}");
        assert!(i.low >= 0.0 && i.high <= 9.0);
        let same = iqm_interval(&[4.0; 5], 100, 1);
        assert_eq!((same.low, same.iqm, same.high), (4.0, 4.0, 4.0));
        // The same seed, the same interval.
        assert_eq!(iqm_interval(&v, 500, 7), iqm_interval(&v, 500, 7));
    }
}
