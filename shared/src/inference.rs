//! Exact inference: routing probabilities, path probabilities, soft and argmax rewards.
//!
//! The maths (the paper's, as `shared/FORMAT.md` states them for readers):
//! - node i routes LEFT with p_i(x) = sigmoid(beta * (w_i . h_i(x) + b_i)), where h_i(x) = x for
//!   a simple node and flatten(LeakyReLU(conv_i(x))) for a sophisticated one;
//! - a leaf's path probability is the product of p (left turns) and 1 - p (right turns) along
//!   its path, computed as a sum of log-sigmoids so that depth-12 trees do not underflow;
//! - soft reward = sum_l P_l(x) * (Q_l . R); argmax reward = the argmax value of the leaf with
//!   the largest path probability (ties: lowest leaf index).
//!
//! [`RewardTree::forward_state`] fills caller-provided [`InferenceBuffers`] and allocates
//! nothing (the browser calls it on every stroke); [`RewardTree::forward_batch`] gives identical
//! bits. For simple-node trees both compute every node's w . x with one register-blocked kernel
//! ([`crate::math::dots`]: a batch's states four at a time against three nodes at a time, one
//! state against all nodes), whose every sum runs in the same order whatever the block; a batch
//! then routes eight states side by side (`lane_routing`) with the same per-state arithmetic,
//! and the exponentials and logarithms are ddt-core's own f32 routines
//! ([`crate::math::exp_nonpositive`], [`crate::math::ln_1p_unit`]) rather than the platform's
//! libm, so one state and a batch, native and wasm32, agree bit for bit. Sophisticated nodes run
//! their convolution per state; when all nodes share one geometry (the paper's Atari trees),
//! each output row's patches are built once for all nodes and multiplied by every node's kernels
//! in the same blocked kernel (2.1x the per-node path on the depth-2 Atari tree, one thread).

use ndarray::{Array1, Array2, ArrayView2, ArrayViewD, Ix2};

use crate::direct_conv::{conv_all, split_phases, Phases};
use crate::error::InputError;
use crate::format::NodeSpec;
use crate::lane_routing::{LaneBuffers, LANES};
use crate::math::{dot, dots, exp_nonpositive, leaky_relu, sigmoid_and_logs};
use crate::tree::{ConvGeometry, RewardTree, SharedConv};

/// States per call of the blocked kernel in [`RewardTree::forward_batch`] (bounds its scratch to
/// BATCH_CHUNK x n_nodes values, and a copy of that many rows where one is needed).
const BATCH_CHUNK: usize = 256;

/// The convolution scratch of [`InferenceBuffers`], borrowed apart from its other fields.
struct ConvScratch<'a> {
    conv: &'a mut [f32],
    cols: &'a mut [f32],
    phases: &'a mut [f32],
}

/// Scratch and output space for [`RewardTree::forward_state`], sized for one tree.
#[derive(Debug, Clone)]
pub struct InferenceBuffers {
    routing: Vec<f32>,
    /// log P of reaching every heap position: internal nodes then leaves.
    log_reach: Vec<f32>,
    path: Vec<f32>,
    input: Vec<f32>,
    conv: Vec<f32>,
    /// One output row of convolution patches.
    cols: Vec<f32>,
    /// The input split by column phase for the shared convolution ([C, H + 2P, S, len]).
    phases: Vec<f32>,
}

impl InferenceBuffers {
    /// p_i(x), the probability of routing left, for every internal node (heap order).
    pub fn routing(&self) -> &[f32] {
        &self.routing
    }

    /// P_l(x) for every leaf, left to right.
    pub fn path(&self) -> &[f32] {
        &self.path
    }

    /// log P of reaching internal node i (index i) or leaf l (index n_nodes + l).
    pub fn log_reach(&self) -> &[f32] {
        &self.log_reach
    }

    /// Convolution outputs and patch-row scratch.
    pub(crate) fn conv_scratch(&mut self) -> (&mut [f32], &mut [f32]) {
        (&mut self.conv, &mut self.cols)
    }
}

/// One state prepared for node-by-node logits ([`RewardTree::node_logit_of`]): split by column
/// phase once when the tree's nodes share a convolution geometry, so each node it reaches
/// costs one direct convolution of its own kernels (the path of [`RewardTree::forward_state`],
/// bit for bit), not a patch matrix.
pub(crate) struct PreparedState<'a> {
    /// The normalised state.
    x: &'a [f32],
    /// Whether `phases` holds it split (shared-convolution trees).
    split: bool,
}

/// The scalar outputs of one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateOutput {
    /// sum_l P_l(x) * (Q_l . R).
    pub soft_reward: f32,
    /// The leaf with the largest path probability.
    pub argmax_leaf: usize,
    /// That leaf's argmax reward value.
    pub argmax_reward: f32,
}

/// Outputs of a batch of N states.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchOutput {
    /// [N, n_nodes]: probability of routing left at each node.
    pub routing: Array2<f32>,
    /// [N, n_leaves]: path probability of each leaf.
    pub path: Array2<f32>,
    /// [N]: soft reward.
    pub soft_reward: Array1<f32>,
    /// [N]: argmax leaf.
    pub argmax_leaf: Array1<usize>,
    /// [N]: argmax reward.
    pub argmax_reward: Array1<f32>,
}

impl BatchOutput {
    /// Stores one state's routing and outputs as row `r`.
    fn write_state(&mut self, r: usize, o: StateOutput, buffers: &InferenceBuffers) {
        // Fresh arrays in standard layout: rows are contiguous slices.
        if let (Some(routing), Some(path)) = (
            self.routing.row_mut(r).into_slice(),
            self.path.row_mut(r).into_slice(),
        ) {
            routing.copy_from_slice(&buffers.routing);
            path.copy_from_slice(&buffers.path);
        }
        self.soft_reward[r] = o.soft_reward;
        self.argmax_leaf[r] = o.argmax_leaf;
        self.argmax_reward[r] = o.argmax_reward;
    }

    /// Stores lane `lane` of a routed lane group as row `r`.
    fn write_lane(&mut self, r: usize, tree: &RewardTree, lanes: &LaneBuffers, lane: usize) {
        // Fresh arrays in standard layout: rows are contiguous slices.
        if let (Some(routing), Some(path)) = (
            self.routing.row_mut(r).into_slice(),
            self.path.row_mut(r).into_slice(),
        ) {
            lanes.routing_of(lane, routing);
            lanes.path_of(lane, path);
        }
        let (soft, leaf) = lanes.output(lane);
        self.soft_reward[r] = soft;
        self.argmax_leaf[r] = leaf;
        self.argmax_reward[r] = tree.leaf_argmax[leaf];
    }
}

impl RewardTree {
    /// Buffers sized for this tree, for [`RewardTree::forward_state`].
    pub fn buffers(&self) -> InferenceBuffers {
        let n = self.n_nodes();
        let conv = self
            .conv
            .iter()
            .flatten()
            .map(ConvGeometry::out_len)
            .max()
            .unwrap_or(0);
        // The shared path keeps every node's outputs at once.
        let (conv, phases) = match &self.shared_conv {
            Some(sc) => (
                n * conv,
                Phases::of(&sc.geometry).buffer_len(sc.geometry.in_channels),
            ),
            None => (conv, 0),
        };
        let cols = self
            .conv
            .iter()
            .flatten()
            .map(|g| g.out_width * g.patch_len())
            .max()
            .unwrap_or(0);
        InferenceBuffers {
            routing: vec![0.0; n],
            log_reach: vec![0.0; 2 * n + 1],
            path: vec![0.0; n + 1],
            input: vec![
                0.0;
                if self.normalization.is_some() {
                    self.input_len
                } else {
                    0
                }
            ],
            conv: vec![0.0; conv],
            cols: vec![0.0; cols],
            phases: vec![0.0; phases],
        }
    }

    /// One state: fills `buffers` (routing and path probabilities) and returns the rewards.
    ///
    /// # Shapes
    /// - `x`: [input_len], the observation flattened row-major ((C, H, W) for images).
    pub fn forward_state(
        &self,
        x: &[f32],
        buffers: &mut InferenceBuffers,
    ) -> Result<StateOutput, InputError> {
        if x.len() != self.input_len {
            return Err(InputError::Shape {
                what: "observation",
                expected: vec![self.input_len],
                found: vec![x.len()],
            });
        }
        self.check_buffers(buffers)?;
        Ok(self.forward_unchecked(x, buffers))
    }

    /// The soft reward of one state (a convenience over [`RewardTree::forward_state`]).
    pub fn soft_reward(
        &self,
        x: &[f32],
        buffers: &mut InferenceBuffers,
    ) -> Result<f32, InputError> {
        self.forward_state(x, buffers).map(|o| o.soft_reward)
    }

    /// A batch of states, one per row.
    ///
    /// # Shapes
    /// - `x`: [N, input_len]
    /// - returns routing [N, n_nodes], path [N, n_leaves], rewards [N]
    pub fn forward_batch(&self, x: ArrayView2<'_, f32>) -> Result<BatchOutput, InputError> {
        let (n, d) = x.dim();
        if d != self.input_len {
            return Err(InputError::Shape {
                what: "observations",
                expected: vec![n, self.input_len],
                found: vec![n, d],
            });
        }
        let mut out = BatchOutput {
            routing: Array2::zeros((n, self.n_nodes())),
            path: Array2::zeros((n, self.n_leaves())),
            soft_reward: Array1::zeros(n),
            argmax_leaf: Array1::zeros(n),
            argmax_reward: Array1::zeros(n),
        };
        let mut buffers = self.buffers();
        if let Some(w) = &self.simple_weights {
            self.forward_batch_simple(x, w, &mut out);
            return Ok(out);
        }
        let mut row_copy = Vec::new();
        for (r, row) in x.outer_iter().enumerate() {
            let state = match row.as_slice() {
                Some(s) => s,
                None => {
                    row_copy.clear();
                    row_copy.extend(row.iter().copied());
                    &row_copy[..]
                }
            };
            let o = self.forward_unchecked(state, &mut buffers);
            out.write_state(r, o, &buffers);
        }
        Ok(out)
    }

    /// [`Self::forward_batch`] of a simple-node tree: chunks of rows through the blocked kernel
    /// (so scratch stays bounded), then routed [`LANES`] states at a time; the last few states
    /// of a chunk one at a time. Every path gives the bits of [`Self::forward_state`].
    ///
    /// # Shapes
    /// - `x`: [N, input_len]; `w`: [n_nodes, input_len]
    fn forward_batch_simple(&self, x: ArrayView2<'_, f32>, w: &[f32], out: &mut BatchOutput) {
        let (n, f, nodes) = (x.nrows(), self.input_len, self.n_nodes());
        let mut z = vec![0.0f32; BATCH_CHUNK.min(n) * nodes];
        let mut rows_buf = Vec::new();
        let (mut buffers, mut lanes) = (self.buffers(), LaneBuffers::new(self));
        for start in (0..n).step_by(BATCH_CHUNK) {
            let rows = BATCH_CHUNK.min(n - start);
            let chunk = x.slice(ndarray::s![start..start + rows, ..]);
            let states = match (&self.normalization, chunk.as_slice()) {
                (None, Some(s)) => s,
                _ => {
                    rows_buf.clear();
                    rows_buf.extend(chunk.iter().copied());
                    if let Some(ms) = &self.normalization {
                        for row in rows_buf.chunks_exact_mut(f) {
                            for (v, &(mean, inv_std)) in row.iter_mut().zip(ms) {
                                *v = (*v - mean) * inv_std;
                            }
                        }
                    }
                    &rows_buf[..]
                }
            };
            dots(states, rows, w, nodes, f, &mut z);
            let grouped = rows - rows % LANES;
            for k in (0..grouped).step_by(LANES) {
                self.route_lanes(&z[k * nodes..(k + LANES) * nodes], &mut lanes);
                for lane in 0..LANES {
                    out.write_lane(start + k + lane, self, &lanes, lane);
                }
            }
            for k in grouped..rows {
                let zr = &z[k * nodes..(k + 1) * nodes];
                for ((r, &v), &b) in buffers.routing.iter_mut().zip(zr).zip(&self.simple_bias) {
                    *r = self.spec.beta * (v + b);
                }
                let o = self.route(&mut buffers);
                out.write_state(start + k, o, &buffers);
            }
        }
    }

    /// A batch given in its natural shape: [N, features] or [N, C, H, W].
    ///
    /// # Shapes
    /// - `x`: [N, ...input shape]
    pub fn forward_batch_nd(&self, x: ArrayViewD<'_, f32>) -> Result<BatchOutput, InputError> {
        let expected = self.input_shape();
        let found = x.shape().to_vec();
        if found.len() != expected.len() + 1 || found[1..] != expected[..] {
            let mut e = vec![found.first().copied().unwrap_or(0)];
            e.extend(expected);
            return Err(InputError::Shape {
                what: "observations",
                expected: e,
                found,
            });
        }
        let n = found[0];
        let standard = x.as_standard_layout();
        let flat = standard
            .view()
            .into_shape_with_order((n, self.input_len))
            .map_err(|_| InputError::Shape {
                what: "observations",
                expected: vec![n, self.input_len],
                found: x.shape().to_vec(),
            })?
            .into_dimensionality::<Ix2>()
            .map_err(|_| InputError::Shape {
                what: "observations",
                expected: vec![n, self.input_len],
                found: x.shape().to_vec(),
            })?;
        self.forward_batch(flat)
    }

    /// The shape of one observation: [features] or [C, H, W].
    pub fn input_shape(&self) -> Vec<usize> {
        match self.input() {
            crate::format::InputSpec::Features { names, .. } => vec![names.len()],
            crate::format::InputSpec::Image {
                channels,
                height,
                width,
                ..
            } => vec![*channels, *height, *width],
        }
    }

    fn check_buffers(&self, b: &InferenceBuffers) -> Result<(), InputError> {
        let fresh = self.buffers();
        let sizes = |b: &InferenceBuffers| {
            vec![
                b.routing.len(),
                b.log_reach.len(),
                b.path.len(),
                b.input.len(),
                b.conv.len(),
                b.cols.len(),
                b.phases.len(),
            ]
        };
        if sizes(b) != sizes(&fresh) {
            return Err(InputError::Shape {
                what: "inference buffers (made by another tree's buffers())",
                expected: sizes(&fresh),
                found: sizes(b),
            });
        }
        Ok(())
    }

    /// The node's pre-sigmoid value beta * (w . h(x) + b), for an already normalised `x`.
    pub(crate) fn node_logit(
        &self,
        i: usize,
        x: &[f32],
        (conv_scratch, cols): (&mut [f32], &mut [f32]),
    ) -> f32 {
        let linear = match &self.spec.nodes[i] {
            NodeSpec::Simple { weights, bias } => dot(weights, x) + bias,
            NodeSpec::Sophisticated {
                conv,
                leaky_relu_slope,
                weights,
                bias,
            } => {
                let Some(g) = self.conv[i] else {
                    return 0.0; // unreachable: validation pairs sophisticated nodes with geometry
                };
                let out = &mut conv_scratch[..g.out_len()];
                conv2d(&g, &conv.weights, &conv.bias, x, cols, out);
                for v in out.iter_mut() {
                    *v = leaky_relu(*v, *leaky_relu_slope);
                }
                dot(weights, out) + bias
            }
        };
        self.spec.beta * linear
    }

    /// Prepares normalised state `x` for [`Self::node_logit_of`] (splits it into `b`'s phase
    /// buffer when the nodes share a convolution).
    pub(crate) fn prepare<'a>(&self, x: &'a [f32], b: &mut InferenceBuffers) -> PreparedState<'a> {
        if let Some(sc) = &self.shared_conv {
            split_phases(&sc.geometry, &Phases::of(&sc.geometry), x, &mut b.phases);
        }
        PreparedState {
            x,
            split: self.shared_conv.is_some(),
        }
    }

    /// Node `i`'s logit of a prepared state: equal to the one [`Self::forward_state`] computes
    /// (the shared convolution restricted to node `i`'s kernels, or [`Self::node_logit`]).
    pub(crate) fn node_logit_of(
        &self,
        i: usize,
        x: &PreparedState<'_>,
        b: &mut InferenceBuffers,
    ) -> f32 {
        let (Some(sc), true) = (&self.shared_conv, x.split) else {
            return self.node_logit(i, x.x, b.conv_scratch());
        };
        let NodeSpec::Sophisticated {
            leaky_relu_slope,
            weights,
            bias,
            ..
        } = &self.spec.nodes[i]
        else {
            return 0.0; // unreachable: a shared convolution means every node is sophisticated
        };
        let g = &sc.geometry;
        let (o, patch) = (g.out_channels, g.patch_len());
        let out = &mut b.conv[..g.out_len()];
        conv_all(
            g,
            &Phases::of(g),
            &sc.kernels[i * o * patch..(i + 1) * o * patch],
            &sc.bias[i * o..(i + 1) * o],
            &b.phases,
            out,
        );
        for v in out.iter_mut() {
            *v = leaky_relu(*v, *leaky_relu_slope);
        }
        self.spec.beta * (dot(weights, out) + bias)
    }

    /// Normalises `x` into `scratch` if the tree asks for it; returns the values nodes see.
    pub(crate) fn normalized<'a>(&self, x: &'a [f32], scratch: &'a mut [f32]) -> &'a [f32] {
        match &self.normalization {
            None => x,
            Some(ms) => {
                for ((s, &v), &(mean, inv_std)) in scratch.iter_mut().zip(x).zip(ms) {
                    *s = (v - mean) * inv_std;
                }
                scratch
            }
        }
    }

    fn forward_unchecked(&self, x: &[f32], b: &mut InferenceBuffers) -> StateOutput {
        let n = self.n_nodes();
        let x = self.normalized(x, &mut b.input);
        // Node logits into `routing`, then routing turns them into probabilities in place.
        match &self.simple_weights {
            Some(w) => {
                dots(x, 1, w, n, self.input_len, &mut b.routing);
                for (r, &bias) in b.routing.iter_mut().zip(&self.simple_bias) {
                    *r = self.spec.beta * (*r + bias);
                }
            }
            None => {
                let scratch = ConvScratch {
                    conv: &mut b.conv,
                    cols: &mut b.cols,
                    phases: &mut b.phases,
                };
                match &self.shared_conv {
                    Some(sc) => self.shared_conv_logits(sc, x, &mut b.routing, scratch),
                    None => self.node_logits(x, &mut b.routing, scratch),
                }
            }
        }
        self.route(b)
    }

    /// Every node's logit, one node at a time (each its own convolution).
    fn node_logits(&self, x: &[f32], routing: &mut [f32], s: ConvScratch<'_>) {
        for (i, z) in routing.iter_mut().enumerate() {
            *z = self.node_logit(i, x, (&mut *s.conv, &mut *s.cols));
        }
    }

    /// Every node's logit when all nodes share one convolution geometry: the input is split by
    /// column phase once and every node's kernels are convolved with it directly
    /// (`direct_conv`), then LeakyReLU and each node's linear layer. One fixed summation order
    /// per value, so one state and a batch give the same bits.
    ///
    /// # Shapes
    /// - `x`: [C, H, W]; `b.conv`: [n_nodes, O, H', W']; `b.phases`: [C, H + 2P, S, len]
    fn shared_conv_logits(
        &self,
        sc: &SharedConv,
        x: &[f32],
        routing: &mut [f32],
        s: ConvScratch<'_>,
    ) {
        let g = &sc.geometry;
        let layout = Phases::of(g);
        split_phases(g, &layout, x, s.phases);
        conv_all(g, &layout, &sc.kernels, &sc.bias, s.phases, s.conv);
        let len = g.out_len();
        for (i, out) in s.conv.chunks_exact_mut(len).enumerate() {
            if let NodeSpec::Sophisticated {
                leaky_relu_slope,
                weights,
                bias,
                ..
            } = &self.spec.nodes[i]
            {
                for v in out.iter_mut() {
                    *v = leaky_relu(*v, *leaky_relu_slope);
                }
                routing[i] = self.spec.beta * (dot(weights, out) + bias);
            }
        }
    }

    /// [`Self::forward_state`] through the per-node convolutions whatever the tree (the path
    /// before shared convolutions): the reference the shared path is tested and benchmarked
    /// against. Equal to `forward_state` within float rounding, not bit for bit.
    ///
    /// # Shapes
    /// - `x`: [input_len]
    pub fn forward_state_per_node(
        &self,
        x: &[f32],
        buffers: &mut InferenceBuffers,
    ) -> Result<StateOutput, InputError> {
        self.check_buffers(buffers)?;
        if x.len() != self.input_len {
            return Err(InputError::Shape {
                what: "observation",
                expected: vec![self.input_len],
                found: vec![x.len()],
            });
        }
        if self.simple_weights.is_some() {
            return Ok(self.forward_unchecked(x, buffers));
        }
        let b = buffers;
        let x = self.normalized(x, &mut b.input);
        let scratch = ConvScratch {
            conv: &mut b.conv,
            cols: &mut b.cols,
            phases: &mut b.phases,
        };
        self.node_logits(x, &mut b.routing, scratch);
        Ok(self.route(b))
    }

    /// From the node logits in `b.routing`: routing probabilities (in place), path
    /// probabilities and the rewards.
    fn route(&self, b: &mut InferenceBuffers) -> StateOutput {
        let n = self.n_nodes();
        b.log_reach[0] = 0.0;
        for i in 0..n {
            let z = b.routing[i];
            let (p, log_left, log_right) = sigmoid_and_logs(z);
            b.routing[i] = p;
            let reach = b.log_reach[i];
            b.log_reach[2 * i + 1] = reach + log_left;
            b.log_reach[2 * i + 2] = reach + log_right;
        }
        let leaves = &b.log_reach[n..];
        let mut soft = 0.0f32;
        let mut best = 0;
        for (l, (&lr, p)) in leaves.iter().zip(b.path.iter_mut()).enumerate() {
            *p = exp_nonpositive(lr);
            soft += *p * self.leaf_soft[l];
            if lr > leaves[best] {
                best = l;
            }
        }
        StateOutput {
            soft_reward: soft,
            argmax_leaf: best,
            argmax_reward: self.leaf_argmax[best],
        }
    }
}

/// One output row's patches: `cols[ox]` holds the C x K x K input values (zero outside the
/// image) that output column `ox` of output row `oy` sees, in the kernel's (c, ky, kx) order.
///
/// Each patch is a contiguous slice, so a convolution output is one [`dot`] of kernel and patch:
/// vectorised, one fixed summation order. The trainer's convolution nodes use the same patches.
///
/// # Shapes
/// - `x`: [C, H, W]; `cols`: [W', C * K * K]
pub fn patch_row(g: &ConvGeometry, x: &[f32], oy: usize, cols: &mut [f32]) {
    let (c_in, h, w) = (g.in_channels, g.in_height, g.in_width);
    let (k, s, p) = (g.kernel, g.stride, g.padding);
    let patch = c_in * k * k;
    let y0 = oy * s;
    for (ox, col) in cols.chunks_exact_mut(patch).take(g.out_width).enumerate() {
        let x0 = ox * s;
        // Kernel columns inside the image: 0 <= x0 + kx - p < w.
        let kx_lo = p.saturating_sub(x0).min(k);
        let kx_hi = k.min((w + p).saturating_sub(x0)).max(kx_lo);
        for c in 0..c_in {
            for ky in 0..k {
                let dst = &mut col[(c * k + ky) * k..][..k];
                let iy = (y0 + ky).checked_sub(p).filter(|&iy| iy < h);
                match iy {
                    Some(iy) if kx_lo < kx_hi => {
                        dst[..kx_lo].fill(0.0);
                        let src = (c * h + iy) * w + x0 + kx_lo - p;
                        dst[kx_lo..kx_hi].copy_from_slice(&x[src..src + kx_hi - kx_lo]);
                        dst[kx_hi..].fill(0.0);
                    }
                    _ => dst.fill(0.0),
                }
            }
        }
    }
}

/// 2-D convolution with zero padding (PyTorch `Conv2d` semantics), no activation: output row by
/// output row, each output a [`dot`] of the kernel with its patch (see [`patch_row`]).
///
/// # Shapes
/// - `weights`: [O, C, K, K]; `bias`: [O]; `x`: [C, H, W]; `cols`: [W', C * K * K];
///   `out`: [O, H', W']
pub(crate) fn conv2d(
    g: &ConvGeometry,
    weights: &[f32],
    bias: &[f32],
    x: &[f32],
    cols: &mut [f32],
    out: &mut [f32],
) {
    let patch = g.patch_len();
    for oy in 0..g.out_height {
        patch_row(g, x, oy, cols);
        for (o, (kernel, &b)) in weights.chunks_exact(patch).zip(bias).enumerate() {
            let row = &mut out[(o * g.out_height + oy) * g.out_width..][..g.out_width];
            for (v, col) in row.iter_mut().zip(cols.chunks_exact(patch)) {
                *v = dot(kernel, col) + b;
            }
        }
    }
}
