//! A burn module's float parameters as flat vectors, in the module's visiting order: read them
//! (checkpoints, model files), write them back (resume, loading) and take an Adam step on them
//! with [`ddt_learn::adam::Adam`], whose state is then part of the checkpoint.
//!
//! Keying by visiting order rather than by burn's `ParamId` is what lets a checkpoint be resumed
//! by a new process: the order is fixed by the architecture, the ids are not.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, Parameter};
use burn::optim::GradientsParams;
use burn::tensor::{Tensor, TensorData};

use ddt_learn::adam::{Adam, AdamStep};
use ddt_learn::rng::Rng;
use ddt_learn::snapshot::Snapshot;

use crate::error::TrainerError;
use crate::model::{BurnInit, RewardDdt, RewardModel};

struct Collect(Vec<Vec<f32>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.push(crate::model::ddt::values(param.val()));
    }
}

/// Every float parameter's values, in visiting order.
pub fn flatten<M: Module>(module: &M) -> Vec<Vec<f32>> {
    let mut c = Collect(Vec::new());
    module.visit(&mut c);
    c.0
}

/// The burn module (on `device`) holding a snapshot's parameters; lengths are checked before
/// anything is built, so a file's config cannot make init allocate more than the file holds.
pub fn module_of(
    snapshot: &Snapshot,
    device: &burn::tensor::Device,
) -> Result<RewardModel, TrainerError> {
    let tree = |t: Result<ddt_core::RewardTree, ddt_core::FormatError>, train_beta| {
        let tree = t.map_err(|e| TrainerError::input("snapshot", "a valid tree", e))?;
        Ok(RewardModel::Ddt(RewardDdt::from_tree(
            &tree, train_beta, device,
        )?))
    };
    let (config, values) = match snapshot {
        Snapshot::SimpleTree(t) => return tree(t.export(Default::default()), t.config.train_beta),
        Snapshot::SophisticatedTree(t) => {
            return tree(t.export(Default::default()), t.config.train_beta)
        }
        Snapshot::Burn { config, params } => (config, params),
    };
    snapshot.check()?;
    let module = config.init(device, &mut Rng::new(0))?;
    load(module, values)
        .map_err(|e| TrainerError::input("model parameters", "the model's shapes", e))
}

/// Lengths of the parameter slots, in visiting order.
pub fn slot_lengths<M: Module>(module: &M) -> Vec<usize> {
    flatten(module).iter().map(Vec::len).collect()
}

struct Load<'a> {
    values: &'a [Vec<f32>],
    next: usize,
    mismatch: Option<String>,
}

impl ModuleMapper for Load<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let k = self.next;
        self.next += 1;
        let (id, tensor, mapper) = param.consume();
        let shape = tensor.dims();
        let n: usize = shape.iter().product();
        let tensor = match self.values.get(k) {
            Some(v) if v.len() == n => Parameter::set_require_grad(
                Tensor::from_data(TensorData::new(v.clone(), shape), &tensor.device()),
                true,
            ),
            found => {
                self.mismatch.get_or_insert_with(|| {
                    format!(
                        "parameter {k}: expected {n} values, found {}",
                        found.map_or("none".to_string(), |v| v.len().to_string())
                    )
                });
                tensor
            }
        };
        Param::from_mapped_value(id, tensor, mapper)
    }
}

/// `module` with its float parameters replaced by `values` (visiting order); an error names the
/// first slot whose length does not match.
pub fn load<M: Module>(module: M, values: &[Vec<f32>]) -> Result<M, String> {
    let mut l = Load {
        values,
        next: 0,
        mismatch: None,
    };
    let module = module.map(&mut l);
    if let Some(m) = l.mismatch {
        return Err(m);
    }
    if l.next != values.len() {
        return Err(format!(
            "expected {} parameters, found {}",
            l.next,
            values.len()
        ));
    }
    Ok(module)
}

struct Step<'a> {
    adam: &'a mut Adam,
    step: AdamStep,
    grads: GradientsParams,
    next: usize,
    scale: f32,
}

impl ModuleMapper for Step<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let slot = self.next;
        self.next += 1;
        let (id, tensor, mapper) = param.consume();
        let Some(grad) = self.grads.remove::<D>(id) else {
            return Param::from_mapped_value(id, tensor, mapper);
        };
        let shape = tensor.dims();
        let device = tensor.device();
        let mut value = crate::model::ddt::values(tensor);
        let mut grad = crate::model::ddt::values(grad);
        if self.scale != 1.0 {
            grad.iter_mut().for_each(|g| *g *= self.scale);
        }
        self.adam.step_slot(&self.step, slot, &mut value, &grad);
        let tensor = Parameter::set_require_grad(
            Tensor::from_data(TensorData::new(value, shape), &device),
            true,
        );
        Param::from_mapped_value(id, tensor, mapper)
    }
}

/// One Adam step of `module` with the gradients of `loss`.
pub fn adam_step<M: Module>(module: M, adam: &mut Adam, loss: Tensor<1>) -> M {
    adam_step_clipped(module, adam, loss, None)
}

struct GradNorm<'a> {
    grads: &'a GradientsParams,
    sum_squares: f64,
}

impl ModuleVisitor for GradNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            self.sum_squares += crate::model::ddt::values(g)
                .iter()
                .map(|&v| f64::from(v) * f64::from(v))
                .sum::<f64>();
        }
    }
}

/// [`adam_step`], first scaling the gradients so their global L2 norm is at most `max_norm`
/// (PyTorch's `clip_grad_norm_`, as PPO uses).
pub fn adam_step_clipped<M: Module>(
    module: M,
    adam: &mut Adam,
    loss: Tensor<1>,
    max_norm: Option<f32>,
) -> M {
    let grads = GradientsParams::from_grads(loss.backward(), &module);
    let scale = match max_norm {
        Some(max) => {
            let mut n = GradNorm {
                grads: &grads,
                sum_squares: 0.0,
            };
            module.visit(&mut n);
            let norm = n.sum_squares.sqrt() as f32;
            if norm > max {
                max / (norm + 1e-6)
            } else {
                1.0
            }
        }
        None => 1.0,
    };
    let step = adam.begin_step();
    module.map(&mut Step {
        adam,
        step,
        grads,
        next: 0,
        scale,
    })
}
