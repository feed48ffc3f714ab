//! Adam with L2 weight decay over flat parameter vectors, with its state serialisable so a
//! checkpoint can hold it and `--resume` continue exactly.
//!
//! The arithmetic is burn 0.22's `Adam` (and so PyTorch's `Adam(weight_decay=...)`): the decay is
//! added to the gradient, then `m / (sqrt(v) + eps)` with both moments bias-corrected. A test
//! checks one step against burn's optimiser.

use serde::{Deserialize, Serialize};

/// Adam's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamSettings {
    /// Learning rate.
    pub learning_rate: f32,
    /// First-moment decay.
    pub beta_1: f32,
    /// Second-moment decay.
    pub beta_2: f32,
    /// Denominator guard.
    pub epsilon: f32,
    /// L2 penalty added to the gradient (0 = none).
    pub weight_decay: f32,
}

impl AdamSettings {
    /// PyTorch's defaults (betas 0.9 / 0.999, eps 1e-8) with the given rate and decay.
    pub fn new(learning_rate: f32, weight_decay: f32) -> Self {
        Self {
            learning_rate,
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-8,
            weight_decay,
        }
    }
}

/// Adam's state for a list of parameter slots (one per tensor, in a fixed order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// Settings.
    pub settings: AdamSettings,
    /// Steps taken.
    pub time: u32,
    /// First moments, one vector per slot.
    pub moment_1: Vec<Vec<f32>>,
    /// Second moments.
    pub moment_2: Vec<Vec<f32>>,
}

impl Adam {
    /// Zero state for slots of the given lengths.
    pub fn new(settings: AdamSettings, slot_lengths: &[usize]) -> Self {
        Self {
            settings,
            time: 0,
            moment_1: slot_lengths.iter().map(|&n| vec![0.0; n]).collect(),
            moment_2: slot_lengths.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// Lengths of the slots this state was made for.
    pub fn slot_lengths(&self) -> Vec<usize> {
        self.moment_1.iter().map(Vec::len).collect()
    }

    /// Starts a step: advances time and returns the step's scale factors.
    pub fn begin_step(&mut self) -> AdamStep {
        self.time += 1;
        let s = &self.settings;
        let t = self.time.min(i32::MAX as u32) as i32;
        let correction_2 = (1.0 - s.beta_2.powi(t)).sqrt();
        AdamStep {
            settings: *s,
            combined: correction_2 / (1.0 - s.beta_1.powi(t)),
            epsilon: s.epsilon * correction_2,
        }
    }

    /// One update of every slot: `params[k] -= update(grads[k])`.
    ///
    /// # Panics
    /// If the slot count or lengths differ from the state's (a programming error: slots are fixed
    /// by the model's architecture).
    pub fn step(&mut self, params: &mut [&mut [f32]], grads: &[&[f32]]) {
        assert_eq!(params.len(), self.moment_1.len(), "Adam slot count");
        let step = self.begin_step();
        for (k, (p, g)) in params.iter_mut().zip(grads).enumerate() {
            step.apply(p, g, &mut self.moment_1[k], &mut self.moment_2[k]);
        }
    }

    /// Updates one slot with this step (for callers that visit parameters one at a time).
    pub fn step_slot(&mut self, step: &AdamStep, slot: usize, param: &mut [f32], grad: &[f32]) {
        step.apply(
            param,
            grad,
            &mut self.moment_1[slot],
            &mut self.moment_2[slot],
        );
    }
}

/// The scale factors of one step (shared by all slots).
#[derive(Debug, Clone, Copy)]
pub struct AdamStep {
    settings: AdamSettings,
    combined: f32,
    epsilon: f32,
}

impl AdamStep {
    fn apply(&self, param: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32]) {
        assert!(
            param.len() == grad.len() && param.len() == m.len() && m.len() == v.len(),
            "Adam slot length"
        );
        let s = &self.settings;
        for (((p, &g), m), v) in param.iter_mut().zip(grad).zip(m).zip(v) {
            let g = g + s.weight_decay * *p;
            *m = *m * s.beta_1 + g * (1.0 - s.beta_1);
            *v = *v * s.beta_2 + g * g * (1.0 - s.beta_2);
            *p -= s.learning_rate * (*m * self.combined) / (v.sqrt() + self.epsilon);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_weight_by_the_learning_rate_against_the_gradient_sign() {
        // With zero moments, step 1 gives m_hat = g, v_hat = g^2: the update is lr * g / (|g| +
        // eps), i.e. lr * sign(g) to within eps.
        let mut adam = Adam::new(AdamSettings::new(0.01, 0.0), &[3]);
        let mut p = vec![1.0, -2.0, 0.5];
        adam.step(&mut [&mut p], &[&[4.0, -0.001, 0.0]]);
        assert!((p[0] - 0.99).abs() < 1e-6, "{p:?}");
        assert!((p[1] - (-1.99)).abs() < 1e-5, "{p:?}");
        assert_eq!(p[2], 0.5);
    }

    #[test]
    fn weight_decay_is_added_to_the_gradient() {
        // g = 0 but decay 0.5 on p = 2 gives an effective gradient 1 > 0: p falls by lr.
        let mut adam = Adam::new(AdamSettings::new(0.1, 0.5), &[1]);
        let mut p = vec![2.0];
        adam.step(&mut [&mut p], &[&[0.0]]);
        assert!((p[0] - 1.9).abs() < 1e-6, "{p:?}");
    }
}
