//! Building blocks shared by the burn modules (the baselines, PPO's networks): a dense layer and
//! parameters made from values or from PyTorch's default initialisation.

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor, TensorData};
use ddt_learn::rng::Rng;

/// A dense layer's parameters.
#[derive(Module, Debug)]
pub struct DenseLayer {
    /// [in, out].
    pub weight: Param<Tensor<2>>,
    /// [out].
    pub bias: Param<Tensor<1>>,
}

/// A parameter holding `values` of `shape`.
pub fn param<const D: usize>(
    values: Vec<f32>,
    shape: [usize; D],
    device: &Device,
) -> Param<Tensor<D>> {
    Param::from_tensor(Tensor::from_data(TensorData::new(values, shape), device))
}

/// Uniform +-1/sqrt(fan_in) values of `shape` (PyTorch's default for Linear and Conv2d), drawn
/// as ddt-learn draws them.
pub fn uniform_param<const D: usize>(
    shape: [usize; D],
    fan_in: usize,
    device: &Device,
    rng: &mut Rng,
) -> Param<Tensor<D>> {
    let k = 1.0 / (fan_in.max(1) as f64).sqrt();
    let values = ddt_learn::config::uniform(rng, shape.iter().product(), k);
    param(values, shape, device)
}
