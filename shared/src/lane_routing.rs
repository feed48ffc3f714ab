//! Routing of [`LANES`] states at once, for batches of simple-node trees: after the blocked
//! kernel has computed every w . x, each node's sigmoid and log-sigmoids and each leaf's path
//! probability run over eight states side by side, so the compiler turns them into SIMD. The
//! per-lane arithmetic is exactly [`RewardTree`]'s one-state routing (the same functions, the
//! same order of operations), so a batch still gives the bits of one state at a time.

use crate::math::{exp_nonpositive, sigmoid_and_logs};
use crate::tree::RewardTree;

/// States routed side by side.
pub(crate) const LANES: usize = 8;

/// One lane group's scratch, sized for one tree.
pub(crate) struct LaneBuffers {
    /// Per internal node: beta (w . x + b), then p(left).
    routing: Vec<[f32; LANES]>,
    /// Per heap position: log P of reaching it.
    log_reach: Vec<[f32; LANES]>,
    /// Per leaf: P_l.
    path: Vec<[f32; LANES]>,
    soft_reward: [f32; LANES],
    argmax_leaf: [usize; LANES],
}

impl LaneBuffers {
    pub(crate) fn new(tree: &RewardTree) -> Self {
        let n = tree.n_nodes();
        Self {
            routing: vec![[0.0; LANES]; n],
            log_reach: vec![[0.0; LANES]; 2 * n + 1],
            path: vec![[0.0; LANES]; n + 1],
            soft_reward: [0.0; LANES],
            argmax_leaf: [0; LANES],
        }
    }

    /// State `lane`'s p(left) at every node, into `out`.
    pub(crate) fn routing_of(&self, lane: usize, out: &mut [f32]) {
        for (v, node) in out.iter_mut().zip(&self.routing) {
            *v = node[lane];
        }
    }

    /// State `lane`'s path probability of every leaf, into `out`.
    pub(crate) fn path_of(&self, lane: usize, out: &mut [f32]) {
        for (v, leaf) in out.iter_mut().zip(&self.path) {
            *v = leaf[lane];
        }
    }

    /// State `lane`'s soft reward and argmax leaf.
    pub(crate) fn output(&self, lane: usize) -> (f32, usize) {
        (self.soft_reward[lane], self.argmax_leaf[lane])
    }
}

impl RewardTree {
    /// Routes [`LANES`] states given their w . x (`dots`: one row of n_nodes values per
    /// state, as [`crate::math::dots`] writes them) into `b`.
    ///
    /// # Shapes
    /// - `dots`: [LANES, n_nodes]
    pub(crate) fn route_lanes(&self, dots: &[f32], b: &mut LaneBuffers) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked on the line above), the only requirement of
            // calling a function compiled for it.
            #[allow(unsafe_code)]
            unsafe {
                route_lanes_avx2(self, dots, b)
            };
            return;
        }
        route_lanes_body(self, dots, b);
    }
}

/// [`RewardTree::route_lanes`] compiled for AVX2: eight lanes per instruction instead of SSE2's
/// four. The same IEEE operations in the same order (Rust never fuses a multiply and an add),
/// so the same bits as the portable build.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn route_lanes_avx2(tree: &RewardTree, dots: &[f32], b: &mut LaneBuffers) {
    route_lanes_body(tree, dots, b);
}

#[inline(always)]
fn route_lanes_body(tree: &RewardTree, dots: &[f32], b: &mut LaneBuffers) {
    let n = tree.n_nodes();
    let beta = tree.spec.beta;
    for (lane, row) in dots.chunks_exact(n).take(LANES).enumerate() {
        for ((z, &v), &bias) in b.routing.iter_mut().zip(row).zip(&tree.simple_bias) {
            z[lane] = beta * (v + bias);
        }
    }
    b.log_reach[0] = [0.0; LANES];
    for i in 0..n {
        let (reach, z) = (b.log_reach[i], b.routing[i]);
        let (mut p, mut left, mut right) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
        for lane in 0..LANES {
            let (pl, log_left, log_right) = sigmoid_and_logs(z[lane]);
            p[lane] = pl;
            left[lane] = reach[lane] + log_left;
            right[lane] = reach[lane] + log_right;
        }
        b.routing[i] = p;
        b.log_reach[2 * i + 1] = left;
        b.log_reach[2 * i + 2] = right;
    }
    let mut soft = [0.0f32; LANES];
    for (l, (reach, path)) in b.log_reach[n..].iter().zip(&mut b.path).enumerate() {
        let value = tree.leaf_soft[l];
        let p: [f32; LANES] = std::array::from_fn(|lane| exp_nonpositive(reach[lane]));
        for lane in 0..LANES {
            soft[lane] += p[lane] * value;
        }
        *path = p;
    }
    // The argmax in its own loop of selects (so it vectorises too). Strictly greater: ties go
    // to the lower leaf, as one state at a time.
    let (mut best, mut best_log) = ([0u32; LANES], b.log_reach[n]);
    for (l, reach) in (0u32..).zip(&b.log_reach[n..]) {
        for lane in 0..LANES {
            let better = reach[lane] > best_log[lane];
            best[lane] = if better { l } else { best[lane] };
            best_log[lane] = if better { reach[lane] } else { best_log[lane] };
        }
    }
    b.soft_reward = soft;
    b.argmax_leaf = best.map(|l| l as usize);
}
