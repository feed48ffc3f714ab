//! The MLP reward baseline without autodiff: its forward pass (how a trained `model.json` is
//! evaluated everywhere: validation, `eval`, RL, Python, the browser) and its hand-derived
//! backward, so it trains without burn (ddt-train tests it against burn's autodiff).
//!
//! Parameters are in burn's visiting order (per layer weight [in, out], then bias [out]), the
//! layout of snapshots and model files. z = h W + b per layer, h' = LeakyReLU(z) (slope 0.01)
//! between layers. Backward, with g = dL/dz of a layer: dW = h^T g, db = sum over rows of g,
//! dL/dh = g W^T, and through the activation dL/dz = dL/dh' * (1 if z >= 0 else 0.01).

use ndarray::{Array2, ArrayView2, Axis};

use crate::adam::Adam;
use crate::config::{check_lengths, MlpRewardConfig};
use crate::error::LearnError;
use crate::loss::{BatchLoss, PairBatch};
use crate::pairs::StateRewards;

/// LeakyReLU slope between the MLP's layers (PyTorch's default, as the burn module).
const SLOPE: f32 = 0.01;

/// An MLP reward's parameters, checked against its configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct NativeMlp {
    config: MlpRewardConfig,
    layers: Vec<(usize, usize)>,
    params: Vec<Vec<f32>>,
}

/// The forward pass kept for the backward: each layer's input and pre-activation.
struct KeptForward {
    inputs: Vec<Array2<f32>>,
    pre: Vec<Array2<f32>>,
}

impl NativeMlp {
    /// The network `config` with `params` in visiting order; an error names the first
    /// parameter whose length does not match.
    pub fn new(config: &MlpRewardConfig, params: Vec<Vec<f32>>) -> Result<Self, LearnError> {
        check_lengths("MLP", &config.parameter_lengths()?, &params)?;
        Ok(Self {
            config: config.clone(),
            layers: config.layers(),
            params,
        })
    }

    /// A network with weights drawn from `rng` ([`MlpRewardConfig::draw`], burn's draw).
    pub fn init(config: &MlpRewardConfig, rng: &mut crate::rng::Rng) -> Result<Self, LearnError> {
        Self::new(config, config.draw(rng)?)
    }

    /// The configuration.
    pub fn config(&self) -> &MlpRewardConfig {
        &self.config
    }

    /// The parameters, in burn's visiting order.
    pub fn params(&self) -> &[Vec<f32>] {
        &self.params
    }

    /// Lengths of the parameter slots (the Adam state's layout).
    pub fn slot_lengths(&self) -> Vec<usize> {
        self.params.iter().map(Vec::len).collect()
    }

    /// One Adam step with `grads` (in [`Self::params`]' layout).
    pub fn apply(&mut self, adam: &mut Adam, grads: &[Vec<f32>]) {
        let mut params: Vec<&mut [f32]> = self.params.iter_mut().map(Vec::as_mut_slice).collect();
        let grads: Vec<&[f32]> = grads.iter().map(Vec::as_slice).collect();
        adam.step(&mut params, &grads);
    }

    fn weight(&self, layer: usize) -> ArrayView2<'_, f32> {
        let (i, o) = self.layers[layer];
        ArrayView2::from_shape((i, o), &self.params[2 * layer][..])
            .unwrap_or_else(|_| unreachable!("checked in new"))
    }

    fn bias(&self, layer: usize) -> ArrayView2<'_, f32> {
        let (_, o) = self.layers[layer];
        ArrayView2::from_shape((1, o), &self.params[2 * layer + 1][..])
            .unwrap_or_else(|_| unreachable!("checked in new"))
    }

    fn check_width(&self, states: ArrayView2<'_, f32>) -> Result<(), LearnError> {
        let input = self.layers.first().map_or(0, |l| l.0);
        if states.ncols() != input {
            return Err(LearnError::input(
                "states",
                format!("{input} values per state (the network's input)"),
                states.ncols(),
            ));
        }
        Ok(())
    }

    /// The forward pass, keeping what the backward needs.
    ///
    /// # Shapes
    /// - `states`: [M, input] -> per layer: inputs [M, in], pre-activations [M, out]
    fn forward_kept(&self, states: ArrayView2<'_, f32>) -> KeptForward {
        let mut kept = KeptForward {
            inputs: Vec::with_capacity(self.layers.len()),
            pre: Vec::with_capacity(self.layers.len()),
        };
        let mut h: Array2<f32> = states.to_owned();
        for j in 0..self.layers.len() {
            let mut z = h.dot(&self.weight(j)); // [M, out]
            z += &self.bias(j);
            let next = if j + 1 < self.layers.len() {
                z.mapv(|v| if v >= 0.0 { v } else { v * SLOPE })
            } else {
                Array2::zeros((0, 0))
            };
            kept.inputs.push(std::mem::replace(&mut h, next));
            kept.pre.push(z);
        }
        kept
    }

    /// Loss of a batch and its gradient with respect to every parameter (visiting order).
    ///
    /// # Shapes
    /// - `batch.states`: [M, input]; `batch.ranges`, `batch.labels`: [B]
    pub fn loss_and_grads(
        &self,
        batch: &PairBatch<'_>,
    ) -> Result<(BatchLoss, Vec<Vec<f32>>), LearnError> {
        self.check_width(batch.states)?;
        let kept = self.forward_kept(batch.states);
        let last = self.layers.len() - 1;
        let rewards: Vec<f32> = kept.pre[last].column(0).to_vec();
        let (preference, dr) = batch.loss_backward(&rewards);
        let mut g = Array2::from_shape_vec((dr.len(), 1), dr)
            .unwrap_or_else(|_| unreachable!("one gradient per state")); // dL/dz, [M, out]
        let mut grads = vec![Vec::new(); self.params.len()];
        for j in (0..self.layers.len()).rev() {
            grads[2 * j] = kept.inputs[j].t().dot(&g).iter().copied().collect(); // [in, out]
            grads[2 * j + 1] = g.sum_axis(Axis(0)).to_vec(); // [out]
            if j > 0 {
                let mut dh = g.dot(&self.weight(j).t()); // [M, in]
                dh.zip_mut_with(&kept.pre[j - 1], |d, &z| {
                    if z < 0.0 {
                        *d *= SLOPE;
                    }
                });
                g = dh;
            }
        }
        Ok((
            BatchLoss {
                preference,
                penalty: 0.0,
            },
            grads,
        ))
    }

    /// Per-state rewards.
    ///
    /// # Shapes
    /// - `states`: [M, input] -> [M]
    pub fn forward(&self, states: ArrayView2<'_, f32>) -> Result<Vec<f32>, LearnError> {
        self.check_width(states)?;
        let mut h: Array2<f32> = states.to_owned();
        let last = self.layers.len() - 1;
        for j in 0..self.layers.len() {
            let mut z = h.dot(&self.weight(j)); // [M, out]
            z += &self.bias(j);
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

    /// The hand-derived gradient against central differences of the loss, in f64 sums of f32
    /// rewards, for every parameter of a 3-4-3-1 network (both signs of pre-activation occur).
    #[test]
    fn gradients_match_finite_differences() {
        let config = MlpRewardConfig {
            input: 3,
            hidden: vec![4, 3],
        };
        let mut rng = crate::rng::Rng::new(5);
        let mlp = NativeMlp::init(&config, &mut rng).unwrap();
        let states = Array2::from_shape_fn((9, 3), |_| rng.range(-2.0, 2.0) as f32);
        let ranges = vec![(0..2, 2..5), (5..7, 7..9), (0..3, 6..9)];
        let labels = vec![1.0, 0.0, 0.5];
        let batch = PairBatch {
            states: states.view(),
            ranges: &ranges,
            labels: &labels,
            targets: None,
            classes: None,
        };
        let (loss, grads) = mlp.loss_and_grads(&batch).unwrap();
        let rewards = mlp.forward(states.view()).unwrap();
        assert!((loss.preference - batch.loss_backward(&rewards).0).abs() < 1e-12);
        let eps = 1e-3f32;
        for (slot, g) in grads.iter().enumerate() {
            assert_eq!(g.len(), mlp.params[slot].len());
            for (k, &gk) in g.iter().enumerate() {
                let at = |d: f32| {
                    let mut m = mlp.clone();
                    m.params[slot][k] += d;
                    batch.loss_backward(&m.forward(states.view()).unwrap()).0
                };
                let numeric = (at(eps) - at(-eps)) / f64::from(2.0 * eps);
                assert!(
                    (numeric - f64::from(gk)).abs() < 2e-3,
                    "slot {slot} [{k}]: hand {gk} vs numeric {numeric}"
                );
            }
        }
    }
}
