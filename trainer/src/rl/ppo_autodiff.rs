//! The reference for PPO's hand-derived gradient (`actor_critic`): the same loss written with
//! burn tensors and differentiated by burn's autodiff, as PPO trained before the hand-derived
//! path. It is tested against that path and timed beside it (`ddt-train bench --case ppo`), and
//! trains PPO when `PpoConfig::gradient` asks for it.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::activation::{log_softmax, tanh};
use burn::tensor::{Device, Tensor, TensorData};

use super::actor_critic::{ActorCritic, LossCoefficients, Minibatch, PpoLoss, ACTIONS, OBS};
use crate::model::ddt::values;
use crate::model::layers::{param, DenseLayer};

/// Actor and critic as burn modules (visiting order: the actor's layers, then the critic's).
#[derive(Module, Debug)]
pub struct BurnActorCritic {
    /// Policy layers.
    pub actor: Vec<DenseLayer>,
    /// Value layers.
    pub critic: Vec<DenseLayer>,
}

impl BurnActorCritic {
    /// The modules holding `net`'s parameters on `device`.
    pub fn of(net: &ActorCritic, device: &Device) -> Self {
        let shapes = ActorCritic::slot_shapes(net.hidden);
        let mut layers = net.slots.chunks(2).zip(shapes.chunks(2)).map(|(s, sh)| {
            let (i, o) = sh[0];
            DenseLayer {
                weight: param(s[0].clone(), [i, o], device),
                bias: param(s[1].clone(), [o], device),
            }
        });
        Self {
            actor: layers.by_ref().take(3).collect(),
            critic: layers.collect(),
        }
    }
}

/// z = h W + b per layer, tanh between layers.
///
/// # Shapes
/// - `x`: [B, in] -> [B, out]
pub fn forward(layers: &[DenseLayer], x: Tensor<2>) -> Tensor<2> {
    let last = layers.len() - 1;
    let mut h = x;
    for (i, l) in layers.iter().enumerate() {
        h = h.matmul(l.weight.val()) + l.bias.val().unsqueeze::<2>();
        if i < last {
            h = tanh(h);
        }
    }
    h
}

struct CollectGradients<'a> {
    grads: &'a GradientsParams,
    out: Vec<Vec<f32>>,
}

impl ModuleVisitor for CollectGradients<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let g = self
            .grads
            .get::<D>(param.id)
            .map_or_else(|| vec![0.0; param.val().dims().iter().product()], values);
        self.out.push(g);
    }
}

/// PPO's loss on `batch` and its gradient per slot, by burn's autodiff on `device` (an
/// autodiff device).
///
/// # Shapes
/// - `batch.obs`: [B, 4]; the other fields [B]
pub fn loss_and_gradients(
    net: &ActorCritic,
    batch: &Minibatch,
    c: LossCoefficients,
    device: &Device,
) -> (PpoLoss, Vec<Vec<f32>>) {
    let model = BurnActorCritic::of(net, device);
    let b = batch.actions.len();
    let t1 = |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v, [b]), device);
    let x = Tensor::<2>::from_data(
        TensorData::new(batch.obs.iter().copied().collect::<Vec<_>>(), [b, OBS]),
        device,
    );
    let onehot: Vec<f32> = batch
        .actions
        .iter()
        .flat_map(|&a| (0..ACTIONS).map(move |k| if k == a { 1.0 } else { 0.0 }))
        .collect();
    let onehot = Tensor::<2>::from_data(TensorData::new(onehot, [b, ACTIONS]), device);
    let old = t1(batch.old_logp.clone());
    let adv = t1(batch.advantages.clone());
    let ret = t1(batch.returns.clone());
    let logp_all = log_softmax(forward(&model.actor, x.clone()), 1); // [B, 2]
    let logp = (logp_all.clone() * onehot).sum_dim(1).reshape([b]); // [B]
    let entropy = (logp_all.clone().exp() * logp_all).sum_dim(1).neg().mean(); // [1]
    let ratio = (logp - old).exp();
    let surrogate =
        (adv.clone() * ratio.clone()).min_pair(adv * ratio.clamp(1.0 - c.clip, 1.0 + c.clip));
    let policy_loss = surrogate.mean().neg();
    let value = forward(&model.critic, x).reshape([b]);
    let value_loss = (value - ret).powi_scalar(2).mean();
    let loss = policy_loss.clone() + value_loss.clone() * c.value - entropy.clone() * c.entropy;
    let scalar = |t: Tensor<1>| values(t)[0];
    let parts = PpoLoss {
        total: scalar(loss.clone()),
        policy: scalar(policy_loss),
        value: scalar(value_loss),
        entropy: scalar(entropy),
    };
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    let mut collect = CollectGradients {
        grads: &grads,
        out: Vec::with_capacity(net.slots.len()),
    };
    model.visit(&mut collect);
    (parts, collect.out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ddt_learn::rng::Rng;
    use ndarray::Array2;

    /// A minibatch where every case of the clipped surrogate occurs: ratios inside and outside
    /// the clip range, positive and negative advantages.
    fn batch(net: &ActorCritic, b: usize, rng: &mut Rng) -> Minibatch {
        let obs = Array2::from_shape_fn((b, OBS), |_| rng.range(-2.0, 2.0) as f32);
        let actor = net.actor();
        let actions: Vec<usize> = (0..b).map(|i| i % 2).collect();
        let old_logp = (0..b)
            .map(|i| {
                let z = actor.forward(obs.row(i).as_slice().unwrap());
                let m = z[0].max(z[1]);
                let lse = m + ((z[0] - m).exp() + (z[1] - m).exp()).ln();
                // Shift the old log-probability so ratios spread over exp(-0.5)..exp(0.5).
                z[actions[i]] - lse + rng.range(-0.5, 0.5) as f32
            })
            .collect();
        Minibatch {
            obs,
            actions,
            old_logp,
            advantages: (0..b).map(|_| rng.range(-2.0, 2.0) as f32).collect(),
            returns: (0..b).map(|_| rng.range(-5.0, 5.0) as f32).collect(),
        }
    }

    #[test]
    fn hand_derived_gradient_matches_autodiff() {
        let device = crate::model::cpu_device().autodiff();
        // SB3's default entropy coefficient (0), and a large one so its gradient shows.
        for (seed, entropy) in [(0, 0.0), (1, 0.3), (2, 0.01)] {
            let c = LossCoefficients {
                clip: 0.2,
                entropy,
                value: 0.5,
            };
            let mut rng = Rng::new(seed);
            let net = ActorCritic::init(16, &mut rng);
            let batch = batch(&net, 257, &mut rng);
            let (hand, hand_grads) = net.loss_and_gradients(&batch, c);
            let (burn, burn_grads) = loss_and_gradients(&net, &batch, c, &device);
            for (a, b) in [
                (hand.total, burn.total),
                (hand.policy, burn.policy),
                (hand.value, burn.value),
                (hand.entropy, burn.entropy),
            ] {
                assert!(
                    (a - b).abs() <= 1e-5 * b.abs().max(1e-3),
                    "{hand:?} vs {burn:?}"
                );
            }
            assert_eq!(hand_grads.len(), burn_grads.len());
            for (k, (h, b)) in hand_grads.iter().zip(&burn_grads).enumerate() {
                assert_eq!(h.len(), b.len(), "slot {k}");
                let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                assert!(scale > 0.0, "slot {k} has no gradient");
                for (x, y) in h.iter().zip(b) {
                    assert!(
                        (x - y).abs() <= 1e-5 * scale,
                        "slot {k}: {x} vs {y} (max |g| {scale})"
                    );
                }
            }
        }
    }

    #[test]
    fn plain_forward_matches_burn() {
        let device = crate::model::cpu_device();
        let net = ActorCritic::init(8, &mut Rng::new(3));
        let model = BurnActorCritic::of(&net, &device);
        let x = [0.1f32, -0.2, 0.03, 0.5];
        let burn = values(forward(
            &model.actor,
            Tensor::from_data(TensorData::new(x.to_vec(), [1, 4]), &device),
        ));
        let plain = net.actor().forward(&x);
        for (a, b) in plain.iter().zip(&burn) {
            assert!((a - b).abs() < 1e-6, "{plain:?} vs {burn:?}");
        }
    }
}
