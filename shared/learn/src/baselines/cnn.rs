//! The CNN reward baseline ([`crate::config::CnnRewardConfig`]) with a hand-derived gradient:
//! how the MNIST and T-REX baselines train and are evaluated (ddt-train's burn module
//! `CnnReward` is the reference it is tested against).
//!
//! burn's CPU convolution with autodiff spends most of a step on bookkeeping at these small
//! shapes (`ddt-train bench --case cnn` prints the ratio), which made the paper-size MNIST
//! baselines hours per run. Here every convolution is im2col + one GEMM per chunk of states:
//! pre [n P, O] = cols [n P, C K K] . W^T, with the patches of ddt-core's
//! [`ddt_core::inference::patch_row`]. Backward: dW = dpre^T . cols, and for every layer but
//! the first dcols = dpre . W, scattered back onto the input (col2im). The dense layers are the
//! usual GEMMs. The maths is exactly the burn module's (LeakyReLU after every layer
//! but the last, no padding); a test checks the rewards, the loss and every gradient against
//! burn's autodiff on the same parameters.
//!
//! Parameters are kept in burn's visiting order (per convolution weight [O, C, K, K] and bias
//! [O], per dense layer weight [in, out] and bias [out]), so snapshots, checkpoints and model
//! files are those of the burn module. States go through in fixed chunks of [`CHUNK`] on up to
//! `threads` threads; partial gradients are summed in chunk order, so results do not depend on
//! the thread count. The loss needs every state's reward first, so the forward's activations
//! are kept until the backward, or (batches over [`MAX_KEPT_VALUES`]) recomputed chunk by chunk.

use std::ops::Range;

use ddt_core::ConvGeometry;
use ndarray::{s, Array2, ArrayView2, Axis};

use crate::adam::Adam;
use crate::config::{check_lengths, CnnRewardConfig};
use crate::conv::{leaky, patches};
use crate::error::LearnError;
use crate::loss::{BatchLoss, PairBatch};
use crate::pairs::StateRewards;
use crate::parallel::{map_on_threads, threads};

/// States per work item.
pub const CHUNK: usize = 16;

/// A batch whose forward keeps more values than this (1 GiB) runs the forward again inside the
/// backward instead (an MNIST batch of 320 digits keeps 21 M, a T-REX pair of snippets 10 M).
const MAX_KEPT_VALUES: usize = 256 << 20;

/// A CNN reward's parameters, flat, in burn's visiting order.
#[derive(Debug, Clone, PartialEq)]
pub struct NativeCnn {
    config: CnnRewardConfig,
    params: Vec<Vec<f32>>,
    geometries: Vec<ConvGeometry>,
    /// (in, out) of each dense layer.
    dense: Vec<(usize, usize)>,
}

/// Convolution geometries, dense (in, out) pairs, parameter lengths in visiting order.
type Layout = (Vec<ConvGeometry>, Vec<(usize, usize)>, Vec<usize>);

/// One chunk's forward, kept for its backward.
struct ChunkForward {
    /// Per convolution: patches [n P, C K K] and pre-activations [n P, O].
    cols: Vec<Array2<f32>>,
    conv_pre: Vec<Array2<f32>>,
    /// Per dense layer: its input [n, in] and pre-activation [n, out].
    dense_in: Vec<Array2<f32>>,
    dense_pre: Vec<Array2<f32>>,
}

impl ChunkForward {
    fn rewards(&self) -> Vec<f32> {
        self.dense_pre
            .last()
            .map_or_else(Vec::new, |z| z.column(0).to_vec())
    }
}

fn d_leaky(pre: f32, slope: f32) -> f32 {
    if pre >= 0.0 {
        1.0
    } else {
        slope
    }
}

/// Adds each patch column back onto the image it was read from (the adjoint of [`patches`]).
///
/// # Shapes
/// - `dcols`: [P, C K K]; `dx`: [C, H, W]
fn col2im(g: &ConvGeometry, dcols: &[f32], dx: &mut [f32]) {
    let (k, s, p) = (g.kernel, g.stride, g.padding);
    let (h, w) = (g.in_height, g.in_width);
    let patch = g.patch_len();
    for (q, col) in dcols.chunks_exact(patch).enumerate() {
        let (oy, ox) = (q / g.out_width, q % g.out_width);
        for c in 0..g.in_channels {
            for ky in 0..k {
                let Some(iy) = (oy * s + ky).checked_sub(p).filter(|&iy| iy < h) else {
                    continue;
                };
                for kx in 0..k {
                    let Some(ix) = (ox * s + kx).checked_sub(p).filter(|&ix| ix < w) else {
                        continue;
                    };
                    dx[(c * h + iy) * w + ix] += col[(c * k + ky) * k + kx];
                }
            }
        }
    }
}

impl NativeCnn {
    /// The model `config` with `params` in burn's visiting order; an error names the first
    /// parameter whose length does not match.
    pub fn new(config: &CnnRewardConfig, params: Vec<Vec<f32>>) -> Result<Self, LearnError> {
        let (geometries, dense, expected) = Self::layout(config)?;
        check_lengths("CNN", &expected, &params)?;
        Ok(Self {
            config: config.clone(),
            params,
            geometries,
            dense,
        })
    }

    /// Each convolution's geometry, each dense layer's (in, out), and the parameter lengths in
    /// burn's visiting order; sizes that overflow are an error (nothing is allocated for them).
    fn layout(config: &CnnRewardConfig) -> Result<Layout, LearnError> {
        let too_large =
            || LearnError::config("CNN shapes", "sizes that fit in memory", "an overflow");
        let shapes = config.shapes()?;
        config
            .channels
            .checked_mul(config.height)
            .and_then(|v| v.checked_mul(config.width))
            .ok_or_else(too_large)?;
        let geometries: Vec<ConvGeometry> = config
            .convs
            .iter()
            .zip(shapes.windows(2))
            .map(|(c, pair)| {
                let ((ci, hi, wi), (o, ho, wo)) = (pair[0], pair[1]);
                ConvGeometry {
                    in_channels: ci,
                    in_height: hi,
                    in_width: wi,
                    out_channels: o,
                    kernel: c.kernel,
                    stride: c.stride,
                    padding: 0,
                    out_height: ho,
                    out_width: wo,
                }
            })
            .collect();
        let mut expected = Vec::new();
        for g in &geometries {
            let patch = g
                .in_channels
                .checked_mul(g.kernel)
                .and_then(|v| v.checked_mul(g.kernel))
                .ok_or_else(too_large)?;
            expected.push(g.out_channels.checked_mul(patch).ok_or_else(too_large)?);
            expected.push(g.out_channels);
        }
        let (c, h, w) = shapes[shapes.len() - 1];
        let mut dims = vec![c
            .checked_mul(h)
            .and_then(|v| v.checked_mul(w))
            .ok_or_else(too_large)?];
        dims.extend(&config.hidden);
        dims.push(1);
        let dense: Vec<(usize, usize)> = dims.windows(2).map(|d| (d[0], d[1])).collect();
        for &(i, o) in &dense {
            expected.push(i.checked_mul(o).ok_or_else(too_large)?);
            expected.push(o);
        }
        Ok((geometries, dense, expected))
    }

    /// Checks `params` against `config` without building anything.
    pub fn check_params(config: &CnnRewardConfig, params: &[Vec<f32>]) -> Result<(), LearnError> {
        check_lengths("CNN", &Self::layout(config)?.2, params)
    }

    /// A network with weights drawn from `rng` ([`CnnRewardConfig::draw`]).
    pub fn init(config: &CnnRewardConfig, rng: &mut crate::rng::Rng) -> Result<Self, LearnError> {
        Self::new(config, config.draw(rng)?)
    }

    /// The configuration.
    pub fn config(&self) -> &CnnRewardConfig {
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

    fn input_len(&self) -> usize {
        self.config.input_len()
    }

    /// The forward of `x`'s states, keeping what the backward needs.
    ///
    /// # Shapes
    /// - `x`: [n, C H W]; every kept array has n (dense) or n P (convolution) rows; rewards [n]
    fn forward_chunk(&self, x: ArrayView2<'_, f32>) -> ChunkForward {
        let n = x.nrows();
        let slope = self.config.leaky_relu_slope;
        let mut input = x.to_owned(); // [n, C H W]
        let (mut cols_all, mut conv_pre) = (Vec::new(), Vec::new());
        for (l, g) in self.geometries.iter().enumerate() {
            let (p, patch, o) = (g.out_height * g.out_width, g.patch_len(), g.out_channels);
            let mut cols = Array2::<f32>::zeros((n * p, patch));
            for (img, row) in input.rows().into_iter().enumerate() {
                let mut block = cols.slice_mut(s![img * p..(img + 1) * p, ..]);
                if let (Some(src), Some(dst)) = (row.as_slice(), block.as_slice_mut()) {
                    patches(g, src, dst);
                }
            }
            let w = ArrayView2::from_shape((o, patch), &self.params[2 * l][..])
                .unwrap_or_else(|_| unreachable!("checked in new"));
            let mut pre = cols.dot(&w.t()); // [n P, O]
            pre += &ArrayView2::from_shape((1, o), &self.params[2 * l + 1][..])
                .unwrap_or_else(|_| unreachable!("checked in new"));
            // Channel-major activations, the next layer's input layout.
            let mut act = Array2::<f32>::zeros((n, o * p));
            for (img, mut a) in act.rows_mut().into_iter().enumerate() {
                let block = pre.slice(s![img * p..(img + 1) * p, ..]);
                for ((q, ch), &v) in block.indexed_iter() {
                    a[ch * p + q] = leaky(v, slope);
                }
            }
            cols_all.push(cols);
            conv_pre.push(pre);
            input = act;
        }
        let (mut dense_in, mut dense_pre) = (Vec::new(), Vec::new());
        let nc = self.geometries.len();
        let last = self.dense.len() - 1;
        for (j, &(i, o)) in self.dense.iter().enumerate() {
            let w = ArrayView2::from_shape((i, o), &self.params[2 * nc + 2 * j][..])
                .unwrap_or_else(|_| unreachable!("checked in new"));
            let mut z = input.dot(&w); // [n, out]
            z += &ArrayView2::from_shape((1, o), &self.params[2 * nc + 2 * j + 1][..])
                .unwrap_or_else(|_| unreachable!("checked in new"));
            let next = if j < last {
                z.mapv(|v| leaky(v, slope))
            } else {
                Array2::zeros((0, 0))
            };
            dense_in.push(std::mem::replace(&mut input, next));
            dense_pre.push(z);
        }
        ChunkForward {
            cols: cols_all,
            conv_pre,
            dense_in,
            dense_pre,
        }
    }

    /// The gradient of sum_s g_s r_s over a chunk's states (`fwd`, their forward), in
    /// [`Self::params`]' layout.
    ///
    /// # Shapes
    /// - `g`: [n]
    fn backward_chunk(&self, fwd: &ChunkForward, g: &[f32]) -> Vec<Vec<f32>> {
        let n = g.len();
        let slope = self.config.leaky_relu_slope;
        let mut grads: Vec<Vec<f32>> = self.params.iter().map(|p| vec![0.0; p.len()]).collect();
        let nc = self.geometries.len();
        // Dense layers, last to first.
        let mut dz = Array2::from_shape_vec((n, 1), g.to_vec())
            .unwrap_or_else(|_| unreachable!("one value per state"));
        let mut d_input = Array2::<f32>::zeros((0, 0));
        for (j, &(i, o)) in self.dense.iter().enumerate().rev() {
            let w = ArrayView2::from_shape((i, o), &self.params[2 * nc + 2 * j][..])
                .unwrap_or_else(|_| unreachable!("checked in new"));
            let dw = fwd.dense_in[j].t().dot(&dz); // [in, out]
            grads[2 * nc + 2 * j] = dw.iter().copied().collect();
            grads[2 * nc + 2 * j + 1] = dz.sum_axis(Axis(0)).to_vec();
            let df = dz.dot(&w.t()); // [n, in]
            if j > 0 {
                let pre = &fwd.dense_pre[j - 1];
                dz = ndarray::Zip::from(&df)
                    .and(pre)
                    .map_collect(|&d, &z| d * d_leaky(z, slope));
            } else {
                d_input = df;
            }
        }
        // Convolutions, last to first: d_input is dL/d(activations) [n, O P], channel-major.
        for (l, geo) in self.geometries.iter().enumerate().rev() {
            let (p, patch, o) = (
                geo.out_height * geo.out_width,
                geo.patch_len(),
                geo.out_channels,
            );
            let pre = &fwd.conv_pre[l];
            let mut dpre = Array2::<f32>::zeros((n * p, o));
            for (img, d) in d_input.rows().into_iter().enumerate() {
                for q in 0..p {
                    for ch in 0..o {
                        let r = img * p + q;
                        dpre[[r, ch]] = d[ch * p + q] * d_leaky(pre[[r, ch]], slope);
                    }
                }
            }
            let dw = dpre.t().dot(&fwd.cols[l]); // [O, C K K]
            grads[2 * l] = dw.iter().copied().collect();
            grads[2 * l + 1] = dpre.sum_axis(Axis(0)).to_vec();
            if l == 0 {
                break; // no gradient flows into the states
            }
            let w = ArrayView2::from_shape((o, patch), &self.params[2 * l][..])
                .unwrap_or_else(|_| unreachable!("checked in new"));
            let dcols = dpre.dot(&w); // [n P, C K K]
            let in_len = geo.in_channels * geo.in_height * geo.in_width;
            let mut dx = Array2::<f32>::zeros((n, in_len));
            for (img, mut row) in dx.rows_mut().into_iter().enumerate() {
                let block = dcols.slice(s![img * p..(img + 1) * p, ..]);
                if let (Some(src), Some(dst)) = (block.as_slice(), row.as_slice_mut()) {
                    col2im(geo, src, dst);
                }
            }
            d_input = dx;
        }
        grads
    }

    fn check_width(&self, f: usize) -> Result<(), LearnError> {
        let n = self.input_len();
        if n == f {
            Ok(())
        } else {
            Err(LearnError::input(
                "states",
                format!("{n} values per state (the network's input)"),
                f,
            ))
        }
    }

    /// Values one state's forward keeps for the backward.
    fn kept_per_state(&self) -> usize {
        let conv: usize = self
            .geometries
            .iter()
            .map(|g| g.out_height * g.out_width * (g.patch_len() + g.out_channels))
            .sum();
        conv + self.dense.iter().map(|&(i, o)| i + o).sum::<usize>()
    }

    fn chunks(m: usize) -> Vec<Range<usize>> {
        (0..m.div_ceil(CHUNK))
            .map(|k| k * CHUNK..((k + 1) * CHUNK).min(m))
            .collect()
    }

    /// Per-state rewards on up to `threads` threads.
    ///
    /// # Shapes
    /// - `states`: [M, C H W] -> [M]
    pub fn rewards_on(
        &self,
        states: ArrayView2<'_, f32>,
        threads: usize,
    ) -> Result<Vec<f32>, LearnError> {
        self.check_width(states.ncols())?;
        let states = states.as_standard_layout();
        let parts = map_on_threads(&Self::chunks(states.nrows()), threads, |r| {
            Ok(self
                .forward_chunk(states.slice(s![r.clone(), ..]))
                .rewards())
        })?;
        Ok(parts.concat())
    }

    /// Loss of a batch and its gradient with respect to every parameter.
    ///
    /// # Shapes
    /// - `batch.states`: [M, C H W]; `batch.ranges`, `batch.labels`: [B]
    pub fn loss_and_grads(
        &self,
        batch: &PairBatch<'_>,
        threads: usize,
    ) -> Result<(BatchLoss, Vec<Vec<f32>>), LearnError> {
        self.loss_and_grads_keeping(batch, threads, MAX_KEPT_VALUES)
    }

    /// [`Self::loss_and_grads`], keeping the forward's activations if they are at most
    /// `max_kept` values.
    fn loss_and_grads_keeping(
        &self,
        batch: &PairBatch<'_>,
        threads: usize,
        max_kept: usize,
    ) -> Result<(BatchLoss, Vec<Vec<f32>>), LearnError> {
        let loss;
        self.check_width(batch.states.ncols())?;
        let states = batch.states.as_standard_layout();
        let chunks = Self::chunks(states.nrows());
        let forward = |r: &Range<usize>| Ok(self.forward_chunk(states.slice(s![r.clone(), ..])));
        let parts = if states.nrows() * self.kept_per_state() <= max_kept {
            let kept = map_on_threads(&chunks, threads, forward)?;
            let rewards: Vec<f32> = kept.iter().flat_map(ChunkForward::rewards).collect();
            let (preference, g) = batch.loss_backward(&rewards);
            loss = preference;
            let jobs: Vec<_> = chunks.iter().zip(&kept).collect();
            map_on_threads(&jobs, threads, |(r, fwd)| {
                Ok(self.backward_chunk(fwd, &g[(*r).clone()]))
            })?
        } else {
            // Too large to keep: the forward again, chunk by chunk.
            let rewards = self.rewards_on(batch.states, threads)?;
            let (preference, g) = batch.loss_backward(&rewards);
            loss = preference;
            map_on_threads(&chunks, threads, |r| {
                Ok(self.backward_chunk(&forward(r)?, &g[r.clone()]))
            })?
        };
        let mut grads: Vec<Vec<f32>> = self.params.iter().map(|p| vec![0.0; p.len()]).collect();
        for part in parts {
            for (a, b) in grads.iter_mut().zip(part) {
                a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
            }
        }
        Ok((
            BatchLoss {
                preference: loss,
                penalty: 0.0,
            },
            grads,
        ))
    }
}

impl StateRewards for NativeCnn {
    /// Chunks of states on every core (each state's reward does not depend on the split).
    fn rewards(
        &self,
        states: ArrayView2<'_, f32>,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), LearnError> {
        // A few states (PPO's per-step call) are not worth a thread.
        let threads = if states.nrows() <= CHUNK {
            1
        } else {
            threads()
        };
        Ok((self.rewards_on(states, threads)?, None))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ConvLayerConfig;

    /// col2im is the adjoint of the patch extraction: <patches(x), c> = <x, col2im(c)>.
    #[test]
    fn col2im_is_the_adjoint_of_patches() {
        let g = ConvGeometry {
            in_channels: 2,
            in_height: 7,
            in_width: 6,
            out_channels: 1,
            kernel: 3,
            stride: 2,
            padding: 0,
            out_height: 3,
            out_width: 2,
        };
        let x: Vec<f32> = (0..2 * 7 * 6).map(|i| (i as f32 * 0.37).sin()).collect();
        let c: Vec<f32> = (0..6 * g.patch_len())
            .map(|i| (i as f32 * 0.91).cos())
            .collect();
        let mut cols = vec![0.0; c.len()];
        patches(&g, &x, &mut cols);
        let mut back = vec![0.0; x.len()];
        col2im(&g, &c, &mut back);
        let lhs: f64 = cols.iter().zip(&c).map(|(a, b)| f64::from(a * b)).sum();
        let rhs: f64 = x.iter().zip(&back).map(|(a, b)| f64::from(a * b)).sum();
        assert!((lhs - rhs).abs() < 1e-4, "{lhs} vs {rhs}");
        // Pixel (0, 6, 5) of channel 0 lies in no patch (stride 2 from 0: rows 0..=6 are
        // covered, columns 0..=4 only), so it gets nothing back.
        assert_eq!(back[6 * 6 + 5], 0.0);
    }

    /// Keeping the activations and recomputing them give the same step, bit for bit.
    #[test]
    fn kept_and_recomputed_forwards_agree() {
        let config = CnnRewardConfig::mnist();
        let cnn = NativeCnn::init(&config, &mut crate::rng::Rng::new(3)).unwrap();
        let mut rng = crate::rng::Rng::new(4);
        let states = Array2::from_shape_fn((40, 784), |_| rng.uniform() as f32);
        let ranges = vec![(0..10, 10..20), (20..25, 25..40)];
        let batch = PairBatch {
            states: states.view(),
            ranges: &ranges,
            labels: &[1.0, 0.0],
            targets: None,
            classes: None,
        };
        assert!(40 * cnn.kept_per_state() <= MAX_KEPT_VALUES);
        let kept = cnn
            .loss_and_grads_keeping(&batch, 2, MAX_KEPT_VALUES)
            .unwrap();
        let recomputed = cnn.loss_and_grads_keeping(&batch, 2, 0).unwrap();
        assert_eq!(kept, recomputed);
        assert!(kept.0.preference > 0.0 && kept.1[0].iter().any(|&g| g != 0.0));
        // A state of the wrong width is refused, named.
        let narrow = Array2::<f32>::zeros((2, 783));
        let e = cnn
            .loss_and_grads(
                &PairBatch {
                    states: narrow.view(),
                    ranges: &[(0..1, 1..2)],
                    labels: &[1.0],
                    targets: None,
                    classes: None,
                },
                1,
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("784") && e.contains("783"), "{e}");
    }

    #[test]
    fn wrong_parameter_lengths_are_named() {
        let config = CnnRewardConfig {
            channels: 1,
            height: 5,
            width: 5,
            convs: vec![ConvLayerConfig {
                out_channels: 2,
                kernel: 3,
                stride: 1,
            }],
            hidden: vec![],
            leaky_relu_slope: 0.01,
        };
        let ok = vec![vec![0.0; 18], vec![0.0; 2], vec![0.0; 18], vec![0.0; 1]];
        assert!(NativeCnn::new(&config, ok.clone()).is_ok());
        let mut bad = ok;
        bad[2].pop();
        let e = NativeCnn::new(&config, bad).unwrap_err().to_string();
        assert!(e.contains("CNN parameter 2") && e.contains("18"), "{e}");
    }
}
