//! Synthetic traces (the paper's Section 3.4): for each internal node, the states that reach it,
//! sorted by the probability of routing left, highest first.
//!
//! A state reaches the root; it reaches a child when every ancestor's argmax decision sends it
//! there (left when p >= 0.5, so a tie goes left like the lowest-index rule of the argmax leaf).

use ndarray::ArrayView2;

use crate::error::InputError;
use crate::tree::RewardTree;

/// The probabilities the paper shows for Atari traces: states nearest these are picked.
pub const TRACE_TARGETS: [f32; 5] = [1.0, 0.75, 0.5, 0.25, 0.0];

/// One state of a trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceEntry {
    /// Row of the state in the set passed to [`RewardTree::synthetic_traces`].
    pub state: usize,
    /// Its probability of routing left at this node.
    pub p_left: f32,
}

/// The trace of one internal node.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeTrace {
    /// The internal node.
    pub node: usize,
    /// The states that reach it, by p_left descending (ties: lower state index first).
    pub entries: Vec<TraceEntry>,
}

impl NodeTrace {
    /// `k` entries evenly spaced along the trace, first and last included (fewer if the trace
    /// is shorter than `k`).
    pub fn evenly_spaced(&self, k: usize) -> Vec<TraceEntry> {
        let n = self.entries.len();
        if k == 0 || n == 0 {
            return Vec::new();
        }
        if k >= n {
            return self.entries.clone();
        }
        if k == 1 {
            return vec![self.entries[0]];
        }
        (0..k)
            .map(|i| self.entries[i * (n - 1) / (k - 1)])
            .collect()
    }

    /// For each target probability, the entry whose p_left is nearest (ties: earlier in the
    /// trace); `None` for every target when no state reaches the node.
    pub fn nearest(&self, targets: &[f32]) -> Vec<Option<TraceEntry>> {
        targets
            .iter()
            .map(|&t| {
                self.entries
                    .iter()
                    .copied()
                    .fold(None, |best: Option<TraceEntry>, e| match best {
                        Some(b) if (b.p_left - t).abs() <= (e.p_left - t).abs() => Some(b),
                        _ => Some(e),
                    })
            })
            .collect()
    }
}

impl RewardTree {
    /// The synthetic trace of internal node `node` alone: each state is routed from the root by
    /// its ancestors' argmax decisions (p >= 0.5 goes left, as [`Self::synthetic_traces`]),
    /// evaluating only the nodes on its way, so one node of a deep tree costs its depth, not
    /// the tree. Equal to that node's entry of [`Self::synthetic_traces`]: bit for bit when
    /// the nodes share one convolution geometry (the paper's Atari trees: each node reached
    /// is one direct convolution of its kernels), else within float rounding of the logits.
    ///
    /// # Shapes
    /// - `states`: [N, input_len]
    pub fn synthetic_trace(
        &self,
        node: usize,
        states: ArrayView2<'_, f32>,
    ) -> Result<NodeTrace, InputError> {
        let (n, d) = states.dim();
        if d != self.input_len() {
            return Err(InputError::Shape {
                what: "states",
                expected: vec![n, self.input_len()],
                found: vec![n, d],
            });
        }
        if node >= self.n_nodes() {
            return Err(InputError::OutOfRange {
                what: "node",
                expected: format!("an internal node < {}", self.n_nodes()),
                found: node.to_string(),
            });
        }
        // The ancestors of `node`, root first, and the turn (left?) each takes towards it.
        let mut way = Vec::new();
        let mut i = node;
        while i > 0 {
            let parent = (i - 1) / 2;
            way.push((parent, i == 2 * parent + 1));
            i = parent;
        }
        way.reverse();
        let mut b = self.buffers();
        let mut entries = Vec::new();
        let (mut row, mut scratch) = (Vec::with_capacity(d), vec![0.0; d]);
        'states: for (s, x) in states.outer_iter().enumerate() {
            row.clear();
            row.extend(x.iter().copied());
            let xn = self.normalized(&row, &mut scratch);
            let xp = self.prepare(xn, &mut b);
            for &(a, left) in &way {
                let p = crate::math::sigmoid(self.node_logit_of(a, &xp, &mut b));
                if (p >= 0.5) != left {
                    continue 'states;
                }
            }
            let p_left = crate::math::sigmoid(self.node_logit_of(node, &xp, &mut b));
            entries.push(TraceEntry { state: s, p_left });
        }
        entries.sort_by(|a, b| b.p_left.total_cmp(&a.p_left).then(a.state.cmp(&b.state)));
        Ok(NodeTrace { node, entries })
    }

    /// The synthetic trace of every internal node over a set of states.
    ///
    /// # Shapes
    /// - `states`: [N, input_len]
    pub fn synthetic_traces(
        &self,
        states: ArrayView2<'_, f32>,
    ) -> Result<Vec<NodeTrace>, InputError> {
        let out = self.forward_batch(states)?;
        let n = self.n_nodes();
        let mut traces: Vec<NodeTrace> = (0..n)
            .map(|node| NodeTrace {
                node,
                entries: Vec::new(),
            })
            .collect();
        for (s, routing) in out.routing.outer_iter().enumerate() {
            let mut i = 0;
            while i < n {
                let p = routing[i];
                traces[i].entries.push(TraceEntry {
                    state: s,
                    p_left: p,
                });
                i = if p >= 0.5 { 2 * i + 1 } else { 2 * i + 2 };
            }
        }
        for t in &mut traces {
            t.entries
                .sort_by(|a, b| b.p_left.total_cmp(&a.p_left).then(a.state.cmp(&b.state)));
        }
        Ok(traces)
    }
}
