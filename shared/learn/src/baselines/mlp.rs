//! The MLP reward baseline's forward pass without autodiff (it trains on burn's autodiff in
//! ddt-train; this is how a trained `model.json` is evaluated everywhere else: validation,
//! `eval`, RL, Python, the browser).
//!
//! Parameters are in burn's visiting order (per layer weight [in, out], then bias [out]), the
//! layout of snapshots and model files. z = x W + b per layer, LeakyReLU (0.01) between layers.

use ndarray::{Array2, ArrayView2};

use crate::config::MlpRewardConfig;
use crate::error::LearnError;
use crate::pairs::StateRewards;
use crate::snapshot::check_lengths;

/// LeakyReLU slope between the MLP's layers (PyTorch's default, as the burn module).
const SLOPE: f32 = 0.01;

/// An MLP reward's parameters, checked against its configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct NativeMlp {
    layers: Vec<(usize, usize)>,
    params: Vec<Vec<f32>>,
}

impl NativeMlp {
    /// The network `config` with `params` in visiting order; an error names the first
    /// parameter whose length does not match.
    pub fn new(config: &MlpRewardConfig, params: Vec<Vec<f32>>) -> Result<Self, LearnError> {
        check_lengths("MLP", &config.parameter_lengths()?, &params)?;
        Ok(Self {
            layers: config.layers(),
            params,
        })
    }

    /// Per-state rewards.
    ///
    /// # Shapes
    /// - `states`: [M, input] -> [M]
    pub fn forward(&self, states: ArrayView2<'_, f32>) -> Result<Vec<f32>, LearnError> {
        let input = self.layers.first().map_or(0, |l| l.0);
        if states.ncols() != input {
            return Err(LearnError::input(
                "states",
                format!("{input} values per state (the network's input)"),
                states.ncols(),
            ));
        }
        let mut h: Array2<f32> = states.to_owned();
        let last = self.layers.len() - 1;
        for (j, &(i, o)) in self.layers.iter().enumerate() {
            let w = ArrayView2::from_shape((i, o), &self.params[2 * j][..])
                .unwrap_or_else(|_| unreachable!("checked in new"));
            let b = ArrayView2::from_shape((1, o), &self.params[2 * j + 1][..])
                .unwrap_or_else(|_| unreachable!("checked in new"));
            let mut z = h.dot(&w); // [M, out]
            z += &b;
            if j < last {
                z.mapv_inplace(|v| if v >= 0.0 { v } else { v * SLOPE });
            }
            h = z;
        }
        Ok(h.column(0).to_vec())
    }
}

impl StateRewards for NativeMlp {
    fn rewards(
        &self,
        states: ArrayView2<'_, f32>,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), LearnError> {
        Ok((self.forward(states)?, None))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-2-1 network worked by hand: h = leaky([1, -2] W1 + b1), r = h W2 + b2.
    #[test]
    fn a_small_network_gives_the_hand_computed_reward() {
        let config = MlpRewardConfig {
            input: 2,
            hidden: vec![2],
        };
        // W1 = [[1, 0.5], [1, 1]] (row per input), b1 = [0.5, 0]; W2 = [[2], [-1]], b2 = [0.25].
        let params = vec![
            vec![1.0, 0.5, 1.0, 1.0],
            vec![0.5, 0.0],
            vec![2.0, -1.0],
            vec![0.25],
        ];
        let mlp = NativeMlp::new(&config, params).unwrap();
        let x = ndarray::arr2(&[[1.0f32, -2.0]]);
        // z1 = [1 - 2 + 0.5, 0.5 - 2] = [-0.5, -1.5] -> leaky [-0.005, -0.015];
        // r = -0.01 + 0.015 + 0.25 = 0.255.
        let r = mlp.forward(x.view()).unwrap();
        assert!((r[0] - 0.255).abs() < 1e-6, "{r:?}");
        let e = mlp.forward(ndarray::arr2(&[[1.0f32]]).view()).unwrap_err();
        assert!(e.to_string().contains("2 values per state"), "{e}");
    }
}
