//! A text rendering of a tree, for terminals and logs.

use std::fmt::Write;

use crate::format::{InputSpec, LeafSpec, NodeSpec};
use crate::tree::RewardTree;

impl RewardTree {
    /// The tree as indented text: a header, then every node (its kind and largest weights) and
    /// every leaf (its reward and class distribution), left branches first.
    pub fn render_text(&self) -> String {
        let mut s = String::new();
        let input = match self.input() {
            InputSpec::Features { names, .. } => format!("features [{}]", names.join(", ")),
            InputSpec::Image {
                channels,
                height,
                width,
                ..
            } => format!("image {channels}x{height}x{width}"),
        };
        let leaves = match &self.spec.leaves {
            LeafSpec::Classes { rewards, .. } => format!("CRL leaves, R = {rewards:?}"),
            LeafSpec::Interpolation { r_min, r_max, .. } => {
                format!("IL leaves, R in [{r_min}, {r_max}]")
            }
        };
        let _ = writeln!(
            s,
            "reward tree: depth {}, beta {}, {} nodes, {} leaves, {leaves}, input {input}",
            self.depth(),
            self.beta(),
            self.n_nodes(),
            self.n_leaves()
        );
        self.render_heap(&mut s, 0, "", "");
        s
    }

    fn render_heap(&self, s: &mut String, heap: usize, first: &str, rest: &str) {
        let n = self.n_nodes();
        if heap >= n {
            let l = heap - n;
            let q: Vec<String> = self.leaf_distributions()[l]
                .iter()
                .map(|q| format!("{q:.3}"))
                .collect();
            let _ = writeln!(
                s,
                "{first}leaf {l}: reward {:.4} (argmax {:.4}), Q = [{}]",
                self.leaf_rewards()[l],
                self.leaf_argmax_rewards()[l],
                q.join(", ")
            );
            return;
        }
        let _ = writeln!(s, "{first}node {heap}: {}", self.describe_node(heap));
        self.render_heap(
            s,
            2 * heap + 1,
            &format!("{rest}├─ L "),
            &format!("{rest}│    "),
        );
        self.render_heap(
            s,
            2 * heap + 2,
            &format!("{rest}└─ R "),
            &format!("{rest}     "),
        );
    }

    fn describe_node(&self, i: usize) -> String {
        match &self.spec.nodes[i] {
            NodeSpec::Simple { weights, bias } => {
                let mut order: Vec<usize> = (0..weights.len()).collect();
                order.sort_by(|&a, &b| weights[b].abs().total_cmp(&weights[a].abs()));
                let top: Vec<String> = order
                    .iter()
                    .take(3)
                    .map(|&j| format!("{} {:+.3}", self.feature_name(j), weights[j]))
                    .collect();
                format!(
                    "simple, bias {bias:+.3}, largest weights: {}",
                    top.join(", ")
                )
            }
            NodeSpec::Sophisticated { conv, bias, .. } => {
                let g = self.conv_geometry(i);
                let out = g
                    .map(|g| format!("{}x{}x{}", g.out_channels, g.out_height, g.out_width))
                    .unwrap_or_default();
                format!(
                    "sophisticated, conv {}->{} k{} s{} p{} -> {out}, LeakyReLU, linear, bias {bias:+.3}",
                    g.map(|g| g.in_channels).unwrap_or(0),
                    conv.out_channels,
                    conv.kernel,
                    conv.stride,
                    conv.padding
                )
            }
        }
    }
}
