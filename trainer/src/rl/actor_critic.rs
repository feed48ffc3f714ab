//! PPO's actor and critic as plain f32 parameters, and the gradient of PPO's loss on a minibatch
//! derived by hand (no autodiff, no burn): on 64x64 MLPs the loss is a few batched matrix
//! products, and an autodiff graph's per-op overhead costs more than the arithmetic.
//!
//! Both networks are obs [4] -> hidden -> hidden -> out with tanh between layers (actor: 2
//! logits; critic: 1 value). Parameters are 12 slots in burn's visiting order, the order the
//! autodiff reference (`ppo_autodiff`) and Adam's state use: per network (actor, then critic),
//! per layer, the weight [in, out] row-major, then the bias [out].
//!
//! The loss on a minibatch of B transitions (SB3's, as the paper trained):
//!
//! ```text
//! log p = log_softmax(actor(x))        ratio = exp(log p[a] - log p_old)
//! L_clip = -mean_i min(A_i ratio_i, A_i clamp(ratio_i, 1 - c, 1 + c))
//! H = mean_i -sum_k p_ik log p_ik      L_v = mean_i (critic(x_i) - R_i)^2
//! L = L_clip + c_v L_v - c_e H
//! ```
//!
//! and its gradient with respect to the logits z and the value v (then back through each MLP):
//!
//! ```text
//! dL/dz_ik = g_i ratio_i (1[k = a_i] - p_ik) + (c_e / B) p_ik (log p_ik + H_i)
//!     g_i  = -A_i / B where the unclipped term is the minimum (ties included), else 0
//!            (outside the clip range the clamped ratio is constant)
//! dL/dv_i  = 2 c_v (v_i - R_i) / B
//! ```
//!
//! using d(-sum_k p_k log p_k)/dz_j = -p_j (log p_j + H).

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

use super::tanh::tanh_in_place;
use ddt_learn::rng::Rng;

/// Observation width (CartPole's x, x', theta, theta').
pub const OBS: usize = 4;
/// Actions (push left, push right).
pub const ACTIONS: usize = 2;

/// The layer widths of the actor and the critic.
fn net_dims(hidden: usize) -> [[usize; 4]; 2] {
    [[OBS, hidden, hidden, ACTIONS], [OBS, hidden, hidden, 1]]
}

/// Slots per network: weight and bias of three layers.
const SLOTS_PER_NET: usize = 6;

/// The actor's and the critic's parameters (12 slots, see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActorCritic {
    /// Hidden width of both networks.
    pub hidden: usize,
    /// The slots, in visiting order.
    pub slots: Vec<Vec<f32>>,
}

/// One PPO minibatch: transitions gathered from a rollout, advantages already normalised.
#[derive(Debug, Clone, PartialEq)]
pub struct Minibatch {
    /// Observations, [B, 4].
    pub obs: Array2<f32>,
    /// Actions taken, [B].
    pub actions: Vec<usize>,
    /// Log-probabilities of the actions under the rollout's policy, [B].
    pub old_logp: Vec<f32>,
    /// Normalised advantages, [B].
    pub advantages: Vec<f32>,
    /// Value targets (advantage plus the rollout's value), [B].
    pub returns: Vec<f32>,
}

/// The coefficients of PPO's loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossCoefficients {
    /// Ratio clip c.
    pub clip: f32,
    /// Entropy bonus c_e.
    pub entropy: f32,
    /// Value loss c_v.
    pub value: f32,
}

/// The loss on one minibatch and its parts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PpoLoss {
    /// L = L_clip + c_v L_v - c_e H.
    pub total: f32,
    /// The clipped surrogate's loss L_clip.
    pub policy: f32,
    /// The value loss L_v (mean squared error).
    pub value: f32,
    /// The policy's mean entropy H.
    pub entropy: f32,
}

impl ActorCritic {
    /// PyTorch's default initialisation, uniform +-1/sqrt(fan_in) for weights and biases, drawn
    /// from `rng` slot by slot in visiting order (the draws burn's `uniform_param` made).
    pub fn init(hidden: usize, rng: &mut Rng) -> Self {
        let mut slots = Vec::with_capacity(2 * SLOTS_PER_NET);
        for dims in net_dims(hidden) {
            for w in dims.windows(2) {
                let k = 1.0 / (w[0].max(1) as f64).sqrt();
                slots.push(ddt_learn::config::uniform(rng, w[0] * w[1], k));
                slots.push(ddt_learn::config::uniform(rng, w[1], k));
            }
        }
        Self { hidden, slots }
    }

    /// Lengths of the slots (Adam's state).
    pub fn slot_lengths(&self) -> Vec<usize> {
        self.slots.iter().map(Vec::len).collect()
    }

    /// The shapes of the slots, in visiting order: [in, out] for weights, [out, 1] for biases.
    pub fn slot_shapes(hidden: usize) -> Vec<(usize, usize)> {
        net_dims(hidden)
            .iter()
            .flat_map(|dims| dims.windows(2).flat_map(|w| [(w[0], w[1]), (w[1], 1)]))
            .collect()
    }

    fn net(&self, which: usize) -> Vec<Layer<'_>> {
        let dims = net_dims(self.hidden)[which];
        (0..3)
            .map(|j| {
                let s = which * SLOTS_PER_NET + 2 * j;
                Layer {
                    weight: ArrayView2::from_shape((dims[j], dims[j + 1]), &self.slots[s][..])
                        .unwrap_or_else(|_| unreachable!("slots are made by init")),
                    bias: &self.slots[s + 1],
                }
            })
            .collect()
    }

    /// The actor as a plain MLP (evaluation of the trained policy).
    pub fn actor(&self) -> PlainMlp {
        PlainMlp::of(&self.net(0))
    }

    /// The actor's logits and the critic's values of a batch of observations (rollouts).
    ///
    /// # Shapes
    /// - `obs`: [N, 4] -> logits [N, 2], values [N]
    pub fn policy_and_values(&self, obs: ArrayView2<'_, f32>) -> (Array2<f32>, Vec<f32>) {
        let logits = forward(&self.net(0), obs).output;
        (logits, self.values(obs))
    }

    /// The critic's values of a batch of observations.
    ///
    /// # Shapes
    /// - `obs`: [N, 4] -> [N]
    pub fn values(&self, obs: ArrayView2<'_, f32>) -> Vec<f32> {
        forward(&self.net(1), obs).output.column(0).to_vec()
    }

    /// PPO's loss on `batch` and its gradient with respect to every slot (visiting order).
    ///
    /// # Shapes
    /// - `batch.obs`: [B, 4]; the other fields [B]
    /// - gradients: the slots' lengths
    pub fn loss_and_gradients(
        &self,
        batch: &Minibatch,
        coefficients: LossCoefficients,
    ) -> (PpoLoss, Vec<Vec<f32>>) {
        let x = batch.obs.view();
        let (actor, critic) = (self.net(0), self.net(1));
        let actor_pass = forward(&actor, x); // logits [B, 2]
        let critic_pass = forward(&critic, x); // values [B, 1]
        let (policy, entropy, g_logits) = policy_terms(&actor_pass.output, batch, coefficients);
        let (value, g_values) = value_terms(&critic_pass.output, &batch.returns, coefficients);
        let mut grads = backward(&actor, x, &actor_pass, g_logits);
        grads.extend(backward(&critic, x, &critic_pass, g_values));
        let total = policy + coefficients.value * value - coefficients.entropy * entropy;
        let loss = PpoLoss {
            total,
            policy,
            value,
            entropy,
        };
        (loss, grads)
    }
}

/// One layer's weight [in, out] and bias [out].
struct Layer<'a> {
    weight: ArrayView2<'a, f32>,
    bias: &'a [f32],
}

/// A forward pass's activations: the hidden layers after tanh, and the output.
struct Pass {
    hidden: Vec<Array2<f32>>,
    output: Array2<f32>,
}

/// z = h W + b per layer, tanh between layers (`rl::tanh`, within 2e-7 of libm's).
///
/// # Shapes
/// - `x`: [B, in] -> hidden [B, width] per hidden layer, output [B, out]
fn forward(layers: &[Layer<'_>], x: ArrayView2<'_, f32>) -> Pass {
    let mut hidden: Vec<Array2<f32>> = Vec::with_capacity(layers.len() - 1);
    for (j, layer) in layers.iter().enumerate() {
        let input = if j == 0 { x } else { hidden[j - 1].view() };
        let mut z = standard(input.dot(&layer.weight)); // [B, out]
        let values = z
            .as_slice_mut()
            .unwrap_or_else(|| unreachable!("made standard"));
        // Plain slice loops: they vectorise where ndarray's broadcasting would not.
        for row in values.chunks_exact_mut(layer.bias.len()) {
            row.iter_mut().zip(layer.bias).for_each(|(v, b)| *v += b);
        }
        if j + 1 == layers.len() {
            return Pass { hidden, output: z };
        }
        tanh_in_place(values);
        hidden.push(z);
    }
    unreachable!("a network has at least one layer")
}

/// The gradients of every layer's weight and bias from the gradient at the output.
///
/// # Shapes
/// - `x`: [B, in]; `g_output`: [B, out] -> per layer [in * out] and [out]
fn backward(
    layers: &[Layer<'_>],
    x: ArrayView2<'_, f32>,
    pass: &Pass,
    g_output: Array2<f32>,
) -> Vec<Vec<f32>> {
    let mut grads = vec![Vec::new(); 2 * layers.len()];
    let mut g = g_output; // dL/dz of the current layer, [B, out]
    for j in (0..layers.len()).rev() {
        let input = if j == 0 { x } else { pass.hidden[j - 1].view() };
        grads[2 * j] = row_major(input.t().dot(&g)); // [in, out]
        grads[2 * j + 1] = column_sums(&g); // [out]
        if j > 0 {
            let mut g_input = standard(g.dot(&layers[j].weight.t())); // [B, in]
            let h = pass.hidden[j - 1].view();
            let (Some(gs), Some(hs)) = (g_input.as_slice_mut(), h.to_slice()) else {
                unreachable!("products are made standard, activations are products")
            };
            // tanh' = 1 - tanh^2, from the stored activation (a slice loop that vectorises).
            gs.iter_mut()
                .zip(hs)
                .for_each(|(gv, &h)| *gv *= 1.0 - h * h);
            g = g_input;
        }
    }
    grads
}

/// `a` in standard (row-major) layout: ndarray returns a product column-major when both
/// factors have unit row strides (a [B, 1] gradient times a transposed [1, 64] weight).
fn standard(a: Array2<f32>) -> Array2<f32> {
    if a.is_standard_layout() {
        a
    } else {
        a.as_standard_layout().into_owned()
    }
}

/// Sums over the rows, one row at a time (a slice loop that vectorises; ndarray's
/// `sum_axis(Axis(0))` walks each column with a stride).
///
/// # Shapes
/// - `a`: [B, out] -> [out]
fn column_sums(a: &Array2<f32>) -> Vec<f32> {
    let mut sums = vec![0.0f32; a.ncols()];
    for row in a.outer_iter() {
        match row.to_slice() {
            Some(row) => sums.iter_mut().zip(row).for_each(|(s, v)| *s += v),
            None => sums.iter_mut().zip(row).for_each(|(s, v)| *s += v),
        }
    }
    sums
}

fn row_major(a: Array2<f32>) -> Vec<f32> {
    if a.is_standard_layout() {
        a.into_raw_vec_and_offset().0
    } else {
        a.iter().copied().collect()
    }
}

/// L_clip, H and dL/dz (module docs).
///
/// # Shapes
/// - `logits`: [B, 2] -> gradient [B, 2]
fn policy_terms(
    logits: &Array2<f32>,
    batch: &Minibatch,
    c: LossCoefficients,
) -> (f32, f32, Array2<f32>) {
    let b = logits.nrows();
    let inv_b = 1.0 / b as f32;
    let mut g = Array2::<f32>::zeros((b, ACTIONS));
    let (mut surrogate_sum, mut entropy_sum) = (0.0f32, 0.0f32);
    for (i, (z, mut gi)) in logits.outer_iter().zip(g.outer_iter_mut()).enumerate() {
        let m = z[0].max(z[1]);
        let lse = m + ((z[0] - m).exp() + (z[1] - m).exp()).ln();
        let logp = [z[0] - lse, z[1] - lse];
        let p = [logp[0].exp(), logp[1].exp()];
        let h = -(p[0] * logp[0] + p[1] * logp[1]);
        let a = batch.actions[i];
        let ratio = (logp[a] - batch.old_logp[i]).exp();
        let adv = batch.advantages[i];
        let unclipped = adv * ratio;
        let clipped = adv * ratio.clamp(1.0 - c.clip, 1.0 + c.clip);
        surrogate_sum += unclipped.min(clipped);
        entropy_sum += h;
        let g_ratio = if unclipped <= clipped {
            -adv * inv_b
        } else {
            0.0
        };
        for k in 0..ACTIONS {
            let onehot = if k == a { 1.0 } else { 0.0 };
            gi[k] = g_ratio * ratio * (onehot - p[k]) + c.entropy * inv_b * p[k] * (logp[k] + h);
        }
    }
    (-surrogate_sum * inv_b, entropy_sum * inv_b, g)
}

/// L_v and dL/dv (module docs).
///
/// # Shapes
/// - `values`: [B, 1]; `returns`: [B] -> gradient [B, 1]
fn value_terms(values: &Array2<f32>, returns: &[f32], c: LossCoefficients) -> (f32, Array2<f32>) {
    let b = values.nrows() as f32;
    let diff: Vec<f32> = values
        .column(0)
        .iter()
        .zip(returns)
        .map(|(v, r)| v - r)
        .collect();
    let loss = diff.iter().map(|d| d * d).sum::<f32>() / b;
    let g = diff.iter().map(|d| 2.0 * c.value * d / b).collect();
    let g = Array2::from_shape_vec((diff.len(), 1), g)
        .unwrap_or_else(|_| unreachable!("one gradient per value"));
    (loss, g)
}

/// A plain-f32 copy of an MLP for evaluating a trained policy one state at a time (a few
/// thousand flops a call, without matrices).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlainMlp {
    /// Per layer: (weights [in, out] row-major, bias [out], in, out).
    pub layers: Vec<(Vec<f32>, Vec<f32>, usize, usize)>,
}

impl PlainMlp {
    fn of(layers: &[Layer<'_>]) -> Self {
        Self {
            layers: layers
                .iter()
                .map(|l| {
                    let (i, o) = l.weight.dim();
                    (l.weight.iter().copied().collect(), l.bias.to_vec(), i, o)
                })
                .collect(),
        }
    }

    /// Output of one input (tanh between layers).
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        let mut h = x.to_vec();
        let last = self.layers.len() - 1;
        for (k, (w, b, i, o)) in self.layers.iter().enumerate() {
            let mut out = b.clone();
            for (r, &hv) in h.iter().enumerate().take(*i) {
                for (c, ov) in out.iter_mut().enumerate() {
                    *ov += hv * w[r * o + c];
                }
            }
            if k < last {
                tanh_in_place(&mut out);
            }
            h = out;
        }
        h
    }
}

/// Multiply-adds per transition of one network's forward pass, and of its backward pass (the
/// weight gradients of every layer and the input gradients of all but the first).
pub fn multiply_adds(hidden: usize) -> (usize, usize) {
    let mut forward = 0;
    let mut backward = 0;
    for dims in net_dims(hidden) {
        for (j, w) in dims.windows(2).enumerate() {
            forward += w[0] * w[1];
            backward += w[0] * w[1] * if j == 0 { 1 } else { 2 };
        }
    }
    (forward, backward)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coefficients() -> LossCoefficients {
        LossCoefficients {
            clip: 0.2,
            entropy: 0.01,
            value: 0.5,
        }
    }

    /// A 1-transition batch on a network whose actor outputs zero logits (every actor weight
    /// and bias zero): p = (1/2, 1/2), H = ln 2, ratio = exp(ln 1/2 - old).
    #[test]
    fn loss_and_logit_gradient_by_hand() {
        let mut net = ActorCritic::init(3, &mut Rng::new(1));
        for s in &mut net.slots[..SLOTS_PER_NET] {
            s.iter_mut().for_each(|v| *v = 0.0);
        }
        let old = (0.5f32).ln() - 0.1; // ratio = e^0.1 = 1.10517 (inside the clip range)
        let batch = Minibatch {
            obs: Array2::from_shape_vec((1, 4), vec![0.1, -0.2, 0.3, 0.0]).unwrap(),
            actions: vec![1],
            old_logp: vec![old],
            advantages: vec![2.0],
            returns: vec![0.0],
        };
        let (loss, grads) = net.loss_and_gradients(&batch, coefficients());
        let ratio = 0.1f32.exp();
        assert!((loss.policy + 2.0 * ratio).abs() < 1e-6, "{loss:?}");
        assert!((loss.entropy - std::f32::consts::LN_2).abs() < 1e-6);
        // dL/dz_1 = -A ratio (1 - 1/2) + c_e (1/2)(ln 1/2 + ln 2) = -ratio; dL/dz_0 = +ratio.
        // The last actor layer's bias gradient is dL/dz itself.
        let g_bias = &grads[5];
        assert!((g_bias[0] - ratio).abs() < 1e-6, "{g_bias:?}");
        assert!((g_bias[1] + ratio).abs() < 1e-6, "{g_bias:?}");
        // Its weight gradient is h2^T dL/dz, and h2 = tanh(0) = 0.
        assert!(grads[4].iter().all(|&g| g == 0.0));
    }

    /// Outside the clip range on the side where the clamped term is the minimum, the policy
    /// gradient vanishes and only the entropy term is left.
    #[test]
    fn clipped_ratio_has_no_policy_gradient() {
        let mut net = ActorCritic::init(3, &mut Rng::new(1));
        for s in &mut net.slots[..SLOTS_PER_NET] {
            s.iter_mut().for_each(|v| *v = 0.0);
        }
        let batch = Minibatch {
            obs: Array2::zeros((1, 4)),
            actions: vec![0],
            old_logp: vec![(0.5f32).ln() - 0.5], // ratio e^0.5 > 1.2 with A > 0: clipped
            advantages: vec![1.0],
            returns: vec![0.0],
        };
        let (loss, grads) = net.loss_and_gradients(&batch, coefficients());
        assert!((loss.policy + 1.2).abs() < 1e-6, "{loss:?}");
        // p log p + H = 0 at p = 1/2, so the entropy term is zero as well.
        assert!(grads[5].iter().all(|g| g.abs() < 1e-7), "{:?}", grads[5]);
    }

    #[test]
    fn value_gradient_by_hand() {
        let mut net = ActorCritic::init(2, &mut Rng::new(2));
        // Critic outputs its last bias (zero every other critic slot): v = 3.
        for s in &mut net.slots[SLOTS_PER_NET..] {
            s.iter_mut().for_each(|v| *v = 0.0);
        }
        net.slots[11][0] = 3.0;
        let batch = Minibatch {
            obs: Array2::zeros((2, 4)),
            actions: vec![0, 1],
            old_logp: vec![-0.7, -0.7],
            advantages: vec![0.0, 0.0],
            returns: vec![1.0, 2.0],
        };
        let (loss, grads) = net.loss_and_gradients(&batch, coefficients());
        // ((3-1)^2 + (3-2)^2) / 2 = 2.5; dL/db = 2 * 0.5 * ((3-1) + (3-2)) / 2 = 1.5.
        assert!((loss.value - 2.5).abs() < 1e-6, "{loss:?}");
        assert!((grads[11][0] - 1.5).abs() < 1e-6, "{:?}", grads[11]);
        // The weights into the output see h2 = tanh(0) = 0.
        assert!(grads[10].iter().all(|&g| g == 0.0));
    }

    #[test]
    fn init_shapes_and_multiply_adds() {
        let net = ActorCritic::init(64, &mut Rng::new(0));
        let shapes = ActorCritic::slot_shapes(64);
        assert_eq!(net.slots.len(), 12);
        for (s, (i, o)) in net.slots.iter().zip(shapes) {
            assert_eq!(s.len(), i * o);
        }
        // 4*64 + 64*64 + 64*2 = 4480 and 4*64 + 64*64 + 64 = 4416.
        assert_eq!(multiply_adds(64).0, 4480 + 4416);
        assert_eq!(multiply_adds(64).1, 4480 + 4096 + 128 + 4416 + 4096 + 64);
    }
}
