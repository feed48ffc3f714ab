//! Gatherer: who labels a pair. The synthetic labeler prefers the snippet with the higher true
//! return, optionally through Bradley-Terry noise; labels from people come in dataset files.

use ddt_learn::rng::Rng;

/// What to do when both snippets have the same return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TiePolicy {
    /// Drop the pair (the paper's and the reference code's choice).
    #[default]
    Drop,
    /// Keep it with label 0.5.
    Half,
}

/// The synthetic labeler.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SyntheticLabeler {
    /// Tie handling.
    pub ties: TiePolicy,
    /// Bradley-Terry temperature: when set, "b preferred" is drawn with probability
    /// sigmoid((R_b - R_a) / temperature) instead of given by the sign of R_b - R_a.
    pub noise_temperature: Option<f64>,
}

impl SyntheticLabeler {
    /// The probability that b is preferred (0, 1 or 0.5), or `None` when the pair is dropped.
    pub fn label(&self, return_a: f32, return_b: f32, rng: &mut Rng) -> Option<f32> {
        if return_a == return_b {
            return match self.ties {
                TiePolicy::Drop => None,
                TiePolicy::Half => Some(0.5),
            };
        }
        match self.noise_temperature {
            None => Some(if return_b > return_a { 1.0 } else { 0.0 }),
            Some(t) => {
                let p = 1.0 / (1.0 + (-(f64::from(return_b) - f64::from(return_a)) / t).exp());
                Some(if rng.bernoulli(p) { 1.0 } else { 0.0 })
            }
        }
    }

    /// A short description for metadata.
    pub fn describe(&self) -> String {
        let ties = match self.ties {
            TiePolicy::Drop => "ties dropped",
            TiePolicy::Half => "ties labelled 0.5",
        };
        match self.noise_temperature {
            None => format!("synthetic: true return, noiseless, {ties}"),
            Some(t) => {
                format!("synthetic: true return, Bradley-Terry noise at temperature {t}, {ties}")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noiseless_labels_and_ties() {
        let mut rng = Rng::new(0);
        let l = SyntheticLabeler::default();
        assert_eq!(l.label(3.0, 5.0, &mut rng), Some(1.0));
        assert_eq!(l.label(5.0, 3.0, &mut rng), Some(0.0));
        assert_eq!(l.label(4.0, 4.0, &mut rng), None);
        let half = SyntheticLabeler {
            ties: TiePolicy::Half,
            ..l
        };
        assert_eq!(half.label(4.0, 4.0, &mut rng), Some(0.5));
    }

    #[test]
    fn bradley_terry_noise_matches_its_probability() {
        // Returns differ by 1 at temperature 1: b is preferred with sigmoid(1) = 0.7310586.
        let l = SyntheticLabeler {
            ties: TiePolicy::Drop,
            noise_temperature: Some(1.0),
        };
        let mut rng = Rng::new(5);
        let n = 40_000;
        let ones = (0..n)
            .filter(|_| l.label(0.0, 1.0, &mut rng) == Some(1.0))
            .count();
        let rate = ones as f64 / n as f64;
        // Standard error sqrt(0.73 * 0.27 / 40000) = 0.0022; allow 5 of them.
        assert!((rate - 0.7310586).abs() < 0.011, "{rate}");
    }
}
