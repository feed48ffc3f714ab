//! A burn module's float parameters as flat vectors, in the module's visiting order: read them
//! (checkpoints, model files), write them back (resume, loading) and take an Adam step on them
//! with [`crate::optim::Adam`], whose state is then part of the checkpoint.
//!
//! Keying by visiting order rather than by burn's `ParamId` is what lets a checkpoint be resumed
//! by a new process: the order is fixed by the architecture, the ids are not.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, Parameter};
use burn::optim::GradientsParams;
use burn::tensor::{Tensor, TensorData};

use crate::optim::{Adam, AdamStep};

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
        let grad = crate::model::ddt::values(grad);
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
    let grads = GradientsParams::from_grads(loss.backward(), &module);
    let step = adam.begin_step();
    module.map(&mut Step {
        adam,
        step,
        grads,
        next: 0,
    })
}
