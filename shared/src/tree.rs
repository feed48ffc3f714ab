//! [`RewardTree`]: a validated tree, ready for inference.
//!
//! Validation runs once, in [`RewardTree::from_file`]; every method after that may rely on the
//! shapes agreeing. Sizes derived from the file (2^depth, C*H*W, convolution output sizes) are
//! computed with checked arithmetic and bounded before any buffer is allocated from them.

use crate::error::FormatError;
use crate::format::{
    check_name, Conv2dSpec, InputSpec, LeafSpec, NodeSpec, TreeFile, FORMAT_NAME, FORMAT_VERSION,
    MAX_CLASSES, MAX_CONV_OUTPUT_LEN, MAX_DEPTH, MAX_FILE_BYTES, MAX_INPUT_LEN, MAX_NAME_CHARS,
};

/// The geometry of a sophisticated node's convolution, derived from the input and its spec.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvGeometry {
    /// Input channels C.
    pub in_channels: usize,
    /// Input height H.
    pub in_height: usize,
    /// Input width W.
    pub in_width: usize,
    /// Output channels O.
    pub out_channels: usize,
    /// Kernel size K.
    pub kernel: usize,
    /// Stride S.
    pub stride: usize,
    /// Padding P.
    pub padding: usize,
    /// Output height (H + 2P - K) / S + 1.
    pub out_height: usize,
    /// Output width (W + 2P - K) / S + 1.
    pub out_width: usize,
}

impl ConvGeometry {
    /// Number of convolution outputs O * H' * W'.
    pub fn out_len(&self) -> usize {
        self.out_channels * self.out_height * self.out_width
    }

    /// Input values one output sees: C * K * K.
    pub fn patch_len(&self) -> usize {
        self.in_channels * self.kernel * self.kernel
    }
}

/// A validated reward tree. Build it with [`RewardTree::from_json`] or [`RewardTree::from_file`].
#[derive(Debug, Clone, PartialEq)]
pub struct RewardTree {
    pub(crate) spec: TreeFile,
    pub(crate) input_len: usize,
    /// Per node: the convolution geometry of a sophisticated node, `None` for a simple node.
    pub(crate) conv: Vec<Option<ConvGeometry>>,
    /// Per input value: (mean, 1/std) of its channel, when the input is normalised.
    pub(crate) normalization: Option<Vec<(f32, f32)>>,
    /// Per leaf: softmax(phi_l) . R.
    pub(crate) leaf_soft: Vec<f32>,
    /// Per leaf: the argmax reward (CRL: r at argmax Q_l; IL: the soft value).
    pub(crate) leaf_argmax: Vec<f32>,
    /// Per leaf: softmax(phi_l).
    pub(crate) leaf_distributions: Vec<Vec<f32>>,
    /// Simple-node trees: every node's weights, [n_nodes, input_len] row-major (row i is node
    /// i's), the operand of [`crate::math::dots`].
    pub(crate) simple_weights: Option<Vec<f32>>,
    /// Simple-node trees: the biases, [n_nodes].
    pub(crate) simple_bias: Vec<f32>,
    /// Sophisticated-node trees whose nodes share one convolution geometry (the paper's Atari
    /// trees): every node's kernels stacked, convolved at once with one phase-split copy of a
    /// state (`direct_conv`).
    pub(crate) shared_conv: Option<SharedConv>,
}

/// The stacked convolutions of a sophisticated-node tree whose nodes share a geometry.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SharedConv {
    /// The one geometry.
    pub(crate) geometry: ConvGeometry,
    /// [n_nodes * O, C * K * K]: node i's kernels are rows i*O .. (i+1)*O.
    pub(crate) kernels: Vec<f32>,
    /// [n_nodes * O].
    pub(crate) bias: Vec<f32>,
}

/// Which leaf kind a tree has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeafKind {
    /// CRL: a distribution over user-given reward values.
    Classes,
    /// IL: interpolation between R_min and R_max.
    Interpolation,
}

impl RewardTree {
    /// Parses and validates a tree from JSON text.
    pub fn from_json(text: &str) -> Result<Self, FormatError> {
        if text.len() > MAX_FILE_BYTES {
            return Err(FormatError::TooLarge {
                found: text.len(),
                limit: MAX_FILE_BYTES,
            });
        }
        // A file of this format and version that parses goes straight to validation (one
        // pass, without tracking the path: twice as fast on a 34 MB tree); anything else is
        // read again, header first, for the message that names the field.
        if let Ok(spec) = serde_json::from_str::<TreeFile>(text) {
            if spec.format == FORMAT_NAME && spec.version == FORMAT_VERSION {
                return Self::from_file(spec);
            }
        }
        check_header(text)?;
        let mut de = serde_json::Deserializer::from_str(text);
        let spec: TreeFile = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            FormatError::Schema {
                path,
                message: e.into_inner().to_string(),
            }
        })?;
        de.end().map_err(|e| FormatError::Schema {
            path: ".".into(),
            message: e.to_string(),
        })?;
        Self::from_file(spec)
    }

    /// Validates a parsed file. Every rule of `shared/FORMAT.md` is checked here.
    pub fn from_file(spec: TreeFile) -> Result<Self, FormatError> {
        if spec.format != FORMAT_NAME {
            return Err(FormatError::invalid(
                "format",
                format!("\"{FORMAT_NAME}\""),
                format!("{:?}", spec.format),
            ));
        }
        if spec.version != FORMAT_VERSION {
            return Err(FormatError::invalid(
                "version",
                FORMAT_VERSION.to_string(),
                spec.version,
            ));
        }
        let input_len = check_input(&spec.input)?;
        if !(1..=MAX_DEPTH).contains(&spec.depth) {
            return Err(FormatError::invalid(
                "depth",
                format!("an integer in 1..={MAX_DEPTH}"),
                spec.depth,
            ));
        }
        if !(spec.beta.is_finite() && spec.beta > 0.0) {
            return Err(FormatError::invalid(
                "beta",
                "a finite number > 0",
                spec.beta,
            ));
        }
        let n_leaves = 1usize << spec.depth;
        let n_nodes = n_leaves - 1;
        if spec.nodes.len() != n_nodes {
            return Err(FormatError::invalid(
                "nodes",
                format!(
                    "{n_nodes} nodes (2^{} - 1 for depth {})",
                    spec.depth, spec.depth
                ),
                format!("{} nodes", spec.nodes.len()),
            ));
        }
        let mut conv = Vec::with_capacity(n_nodes);
        for (i, node) in spec.nodes.iter().enumerate() {
            conv.push(check_node(i, node, &spec.input, input_len)?);
        }
        let (leaf_soft, leaf_argmax, leaf_distributions) = check_leaves(&spec.leaves, n_leaves)?;
        let normalization = match &spec.input {
            InputSpec::Image {
                normalization: Some(n),
                height,
                width,
                ..
            } => {
                let plane = height * width;
                Some(
                    (0..input_len)
                        .map(|i| {
                            let c = i / plane;
                            (n.mean[c], 1.0 / n.std[c])
                        })
                        .collect(),
                )
            }
            _ => None,
        };
        let (simple_weights, simple_bias) = simple_matrix(&spec.nodes, input_len);
        let shared_conv = shared_conv(&spec.nodes, &conv);
        Ok(Self {
            spec,
            input_len,
            conv,
            normalization,
            leaf_soft,
            leaf_argmax,
            leaf_distributions,
            simple_weights,
            simple_bias,
            shared_conv,
        })
    }

    /// Serialises to pretty JSON that [`RewardTree::from_json`] reads back to an equal tree.
    pub fn to_json(&self) -> String {
        // A TreeFile holds only strings, numbers and maps: serialisation cannot fail.
        serde_json::to_string_pretty(&self.spec).unwrap_or_default()
    }

    /// The stored file (for metadata and raw parameters).
    pub fn spec(&self) -> &TreeFile {
        &self.spec
    }

    /// The stored file, taken out of the tree (no copy of its weights).
    pub fn into_spec(self) -> TreeFile {
        self.spec
    }

    /// Free metadata of the file, mutable (the trainer records metrics here).
    pub fn metadata_mut(&mut self) -> &mut serde_json::Map<String, serde_json::Value> {
        &mut self.spec.metadata
    }

    /// Depth D.
    pub fn depth(&self) -> usize {
        self.spec.depth
    }

    /// beta.
    pub fn beta(&self) -> f32 {
        self.spec.beta
    }

    /// Number of internal nodes, 2^D - 1.
    pub fn n_nodes(&self) -> usize {
        self.spec.nodes.len()
    }

    /// Number of leaves, 2^D.
    pub fn n_leaves(&self) -> usize {
        self.leaf_soft.len()
    }

    /// Number of values in one observation.
    pub fn input_len(&self) -> usize {
        self.input_len
    }

    /// The input description.
    pub fn input(&self) -> &InputSpec {
        &self.spec.input
    }

    /// The leaf kind.
    pub fn leaf_kind(&self) -> LeafKind {
        match self.spec.leaves {
            LeafSpec::Classes { .. } => LeafKind::Classes,
            LeafSpec::Interpolation { .. } => LeafKind::Interpolation,
        }
    }

    /// The leaf reward vector: softmax(phi_l) . R for every leaf l (the soft value of each leaf).
    pub fn leaf_rewards(&self) -> &[f32] {
        &self.leaf_soft
    }

    /// The reward the argmax rule returns for each leaf (CRL: the reward value of the most
    /// likely class; IL: the same as [`RewardTree::leaf_rewards`]).
    pub fn leaf_argmax_rewards(&self) -> &[f32] {
        &self.leaf_argmax
    }

    /// softmax(phi_l) for every leaf l (length c for CRL, 2 for IL).
    pub fn leaf_distributions(&self) -> &[Vec<f32>] {
        &self.leaf_distributions
    }

    /// Smallest and largest leaf reward value a soft or argmax reward can take.
    pub fn reward_bounds(&self) -> (f32, f32) {
        match &self.spec.leaves {
            LeafSpec::Classes { rewards, .. } => rewards
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &r| {
                    (lo.min(r), hi.max(r))
                }),
            LeafSpec::Interpolation { r_min, r_max, .. } => (*r_min, *r_max),
        }
    }

    /// The convolution geometry of node `i` (`None` for a simple node or an out-of-range index).
    pub fn conv_geometry(&self, i: usize) -> Option<ConvGeometry> {
        self.conv.get(i).copied().flatten()
    }

    /// Depth of internal node `i` counted from the root (the root is 0).
    pub fn node_depth(i: usize) -> usize {
        (usize::BITS - 1 - (i + 1).leading_zeros()) as usize
    }

    /// Name of feature `j` of a feature input, or `pixel[j]` style names for images.
    pub fn feature_name(&self, j: usize) -> String {
        match &self.spec.input {
            InputSpec::Features { names, .. } => names.get(j).cloned().unwrap_or_default(),
            InputSpec::Image { height, width, .. } => {
                let plane = height * width;
                format!("c{}y{}x{}", j / plane, (j % plane) / width, j % width)
            }
        }
    }
}

/// Reads only `format` and `version` first, so a wrong file is named for what it is before the
/// schema is checked field by field.
fn check_header(text: &str) -> Result<(), FormatError> {
    #[derive(serde::Deserialize)]
    struct Header {
        format: Option<serde_json::Value>,
        version: Option<serde_json::Value>,
    }
    let header: Header = serde_json::from_str(text).map_err(|e| FormatError::Schema {
        path: ".".into(),
        message: e.to_string(),
    })?;
    match header.format {
        Some(serde_json::Value::String(s)) if s == FORMAT_NAME => {}
        Some(other) => {
            return Err(FormatError::invalid(
                "format",
                format!("\"{FORMAT_NAME}\""),
                short_json(&other),
            ))
        }
        None => {
            return Err(FormatError::invalid(
                "format",
                format!("\"{FORMAT_NAME}\""),
                "no `format` field (is this a ddt reward tree?)",
            ))
        }
    }
    match header.version {
        Some(serde_json::Value::Number(n)) if n.as_u64() == Some(u64::from(FORMAT_VERSION)) => {
            Ok(())
        }
        Some(other) => Err(FormatError::invalid(
            "version",
            format!("{FORMAT_VERSION} (the only version this reader knows)"),
            short_json(&other),
        )),
        None => Err(FormatError::invalid(
            "version",
            FORMAT_VERSION.to_string(),
            "no `version` field",
        )),
    }
}

fn short_json(v: &serde_json::Value) -> String {
    let s = v.to_string();
    if s.len() > 60 {
        let cut = (0..=60).rev().find(|&i| s.is_char_boundary(i)).unwrap_or(0);
        format!("{}...", &s[..cut])
    } else {
        s
    }
}

fn check_finite(path: impl Fn() -> String, values: &[f32]) -> Result<(), FormatError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(k) => Err(FormatError::invalid(
            format!("{}[{k}]", path()),
            "a finite number",
            values[k],
        )),
    }
}

fn check_len(
    path: impl Fn() -> String,
    what: &str,
    found: usize,
    expected: usize,
) -> Result<(), FormatError> {
    if found == expected {
        Ok(())
    } else {
        Err(FormatError::invalid(
            path(),
            format!("{expected} {what}"),
            format!("{found}"),
        ))
    }
}

impl InputSpec {
    /// Checks the input description as a tree file's `input` is checked (lengths, names,
    /// display ranges, image shape); returns the number of input values. For writers, so that
    /// training refuses at the start what export would refuse at the end.
    pub fn check(&self) -> Result<usize, FormatError> {
        check_input(self)
    }
}

fn check_input(input: &InputSpec) -> Result<usize, FormatError> {
    let len = input.len_checked().filter(|&n| n <= MAX_INPUT_LEN);
    match input {
        InputSpec::Features {
            names,
            display_ranges,
        } => {
            if names.is_empty() || names.len() > MAX_INPUT_LEN {
                return Err(FormatError::invalid(
                    "input.names",
                    format!("1..={MAX_INPUT_LEN} feature names"),
                    names.len(),
                ));
            }
            for (j, name) in names.iter().enumerate() {
                check_name(name).map_err(|found| {
                    FormatError::invalid(
                        format!("input.names[{j}]"),
                        format!("1..={MAX_NAME_CHARS} characters without control characters"),
                        found,
                    )
                })?;
            }
            if let Some(ranges) = display_ranges {
                check_len(
                    || "input.display_ranges".into(),
                    "[low, high] pairs (one per feature)",
                    ranges.len(),
                    names.len(),
                )?;
                for (j, [lo, hi]) in ranges.iter().enumerate() {
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return Err(FormatError::invalid(
                            format!("input.display_ranges[{j}]"),
                            "finite [low, high] with low < high",
                            format!("[{lo}, {hi}]"),
                        ));
                    }
                }
            }
            Ok(names.len())
        }
        InputSpec::Image {
            channels,
            height,
            width,
            value_range: [lo, hi],
            normalization,
        } => {
            for (name, v) in [("channels", channels), ("height", height), ("width", width)] {
                if *v == 0 {
                    return Err(FormatError::invalid(
                        format!("input.{name}"),
                        "an integer >= 1",
                        0,
                    ));
                }
            }
            let Some(len) = len else {
                return Err(FormatError::invalid(
                    "input",
                    format!("channels x height x width <= {MAX_INPUT_LEN}"),
                    format!("{channels} x {height} x {width}"),
                ));
            };
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(FormatError::invalid(
                    "input.value_range",
                    "finite [black, white] with black < white",
                    format!("[{lo}, {hi}]"),
                ));
            }
            if let Some(n) = normalization {
                check_len(
                    || "input.normalization.mean".into(),
                    "values (one per channel)",
                    n.mean.len(),
                    *channels,
                )?;
                check_len(
                    || "input.normalization.std".into(),
                    "values (one per channel)",
                    n.std.len(),
                    *channels,
                )?;
                check_finite(|| "input.normalization.mean".into(), &n.mean)?;
                if let Some(c) = n.std.iter().position(|s| !(s.is_finite() && *s > 0.0)) {
                    return Err(FormatError::invalid(
                        format!("input.normalization.std[{c}]"),
                        "a finite number > 0",
                        n.std[c],
                    ));
                }
            }
            Ok(len)
        }
    }
}

fn check_node(
    i: usize,
    node: &NodeSpec,
    input: &InputSpec,
    input_len: usize,
) -> Result<Option<ConvGeometry>, FormatError> {
    let at = |field: &str| format!("nodes[{i}].{field}");
    match node {
        NodeSpec::Simple { weights, bias } => {
            check_len(
                || at("weights"),
                "weights (one per input value)",
                weights.len(),
                input_len,
            )?;
            check_finite(|| at("weights"), weights)?;
            check_finite(|| at("bias"), &[*bias])
                .map_err(|_| FormatError::invalid(at("bias"), "a finite number", bias))?;
            Ok(None)
        }
        NodeSpec::Sophisticated {
            conv,
            leaky_relu_slope,
            weights,
            bias,
        } => {
            let InputSpec::Image {
                channels,
                height,
                width,
                ..
            } = input
            else {
                return Err(FormatError::invalid(
                    at("kind"),
                    "\"simple\" (sophisticated nodes need an image input)",
                    "\"sophisticated\" with a feature input",
                ));
            };
            let g = conv_geometry(&at("conv"), conv, *channels, *height, *width)?;
            let kernel_len = g
                .out_channels
                .saturating_mul(g.in_channels * g.kernel * g.kernel);
            check_len(
                || at("conv.weights"),
                "values ([out, in, k, k])",
                conv.weights.len(),
                kernel_len,
            )?;
            check_len(
                || at("conv.bias"),
                "values (one per output channel)",
                conv.bias.len(),
                g.out_channels,
            )?;
            check_finite(|| at("conv.weights"), &conv.weights)?;
            check_finite(|| at("conv.bias"), &conv.bias)?;
            if !leaky_relu_slope.is_finite() {
                return Err(FormatError::invalid(
                    at("leaky_relu_slope"),
                    "a finite number",
                    leaky_relu_slope,
                ));
            }
            check_len(
                || at("weights"),
                &format!(
                    "weights (out_channels x out_height x out_width = {} x {} x {})",
                    g.out_channels, g.out_height, g.out_width
                ),
                weights.len(),
                g.out_len(),
            )?;
            check_finite(|| at("weights"), weights)?;
            if !bias.is_finite() {
                return Err(FormatError::invalid(at("bias"), "a finite number", bias));
            }
            Ok(Some(g))
        }
    }
}

fn conv_geometry(
    at: &str,
    conv: &Conv2dSpec,
    channels: usize,
    height: usize,
    width: usize,
) -> Result<ConvGeometry, FormatError> {
    for (name, v) in [
        ("out_channels", conv.out_channels),
        ("kernel", conv.kernel),
        ("stride", conv.stride),
    ] {
        if v == 0 {
            return Err(FormatError::invalid(
                format!("{at}.{name}"),
                "an integer >= 1",
                0,
            ));
        }
    }
    let out = |size: usize| -> Option<usize> {
        let padded = size.checked_add(conv.padding.checked_mul(2)?)?;
        padded.checked_sub(conv.kernel).map(|d| d / conv.stride + 1)
    };
    let (Some(out_height), Some(out_width)) = (out(height), out(width)) else {
        return Err(FormatError::invalid(
            format!("{at}.kernel"),
            format!(
                "a kernel no larger than the padded input ({height} x {width} + 2 x {} padding)",
                conv.padding
            ),
            conv.kernel,
        ));
    };
    let out_len = conv
        .out_channels
        .checked_mul(out_height)
        .and_then(|n| n.checked_mul(out_width))
        .filter(|&n| n <= MAX_CONV_OUTPUT_LEN);
    if out_len.is_none() {
        return Err(FormatError::invalid(
            at.to_string(),
            format!("at most {MAX_CONV_OUTPUT_LEN} convolution outputs"),
            format!("{} x {out_height} x {out_width}", conv.out_channels),
        ));
    }
    // One output row of patches (W' x C x K x K) is inference's scratch.
    let patch_row = channels
        .checked_mul(conv.kernel)
        .and_then(|n| n.checked_mul(conv.kernel))
        .and_then(|n| n.checked_mul(out_width))
        .filter(|&n| n <= MAX_CONV_OUTPUT_LEN);
    if patch_row.is_none() {
        return Err(FormatError::invalid(
            format!("{at}.kernel"),
            format!("at most {MAX_CONV_OUTPUT_LEN} values in a row of patches (W' x C x K x K)"),
            format!("{out_width} x {channels} x {k} x {k}", k = conv.kernel),
        ));
    }
    Ok(ConvGeometry {
        in_channels: channels,
        in_height: height,
        in_width: width,
        out_channels: conv.out_channels,
        kernel: conv.kernel,
        stride: conv.stride,
        padding: conv.padding,
        out_height,
        out_width,
    })
}

type LeafTables = (Vec<f32>, Vec<f32>, Vec<Vec<f32>>);

fn check_leaves(leaves: &LeafSpec, n_leaves: usize) -> Result<LeafTables, FormatError> {
    let (rewards, logits): (Vec<f32>, &Vec<Vec<f32>>) = match leaves {
        LeafSpec::Classes { rewards, logits } => {
            if rewards.is_empty() || rewards.len() > MAX_CLASSES {
                return Err(FormatError::invalid(
                    "leaves.rewards",
                    format!("1..={MAX_CLASSES} reward values"),
                    rewards.len(),
                ));
            }
            check_finite(|| "leaves.rewards".into(), rewards)?;
            (rewards.clone(), logits)
        }
        LeafSpec::Interpolation {
            r_min,
            r_max,
            logits,
        } => {
            if !(r_min.is_finite() && r_max.is_finite() && r_min < r_max) {
                return Err(FormatError::invalid(
                    "leaves",
                    "finite r_min < r_max",
                    format!("r_min = {r_min}, r_max = {r_max}"),
                ));
            }
            (vec![*r_min, *r_max], logits)
        }
    };
    check_len(
        || "leaves.logits".into(),
        "logit vectors (2^depth leaves)",
        logits.len(),
        n_leaves,
    )?;
    let mut soft = Vec::with_capacity(n_leaves);
    let mut argmax = Vec::with_capacity(n_leaves);
    let mut dists = Vec::with_capacity(n_leaves);
    for (l, phi) in logits.iter().enumerate() {
        check_len(
            || format!("leaves.logits[{l}]"),
            "logits (one per reward value)",
            phi.len(),
            rewards.len(),
        )?;
        check_finite(|| format!("leaves.logits[{l}]"), phi)?;
        let q = crate::math::softmax(phi);
        let value: f32 = q.iter().zip(&rewards).map(|(q, r)| q * r).sum();
        soft.push(value);
        argmax.push(match leaves {
            LeafSpec::Classes { .. } => rewards[crate::math::argmax(&q)],
            LeafSpec::Interpolation { .. } => value,
        });
        dists.push(q);
    }
    Ok((soft, argmax, dists))
}

/// The weights of a tree whose nodes are all simple as [n_nodes, input_len] rows, and the
/// biases; `None` if any node is sophisticated.
/// The nodes' kernels stacked, when every node is sophisticated with the same geometry.
fn shared_conv(nodes: &[NodeSpec], conv: &[Option<ConvGeometry>]) -> Option<SharedConv> {
    let geometry = (*conv.first()?)?;
    let (mut kernels, mut bias) = (Vec::new(), Vec::new());
    for (node, g) in nodes.iter().zip(conv) {
        let NodeSpec::Sophisticated { conv: spec, .. } = node else {
            return None;
        };
        if *g != Some(geometry) {
            return None;
        }
        kernels.extend_from_slice(&spec.weights);
        bias.extend_from_slice(&spec.bias);
    }
    Some(SharedConv {
        geometry,
        kernels,
        bias,
    })
}

fn simple_matrix(nodes: &[NodeSpec], input_len: usize) -> (Option<Vec<f32>>, Vec<f32>) {
    let mut w = Vec::with_capacity(nodes.len() * input_len);
    let mut bias = Vec::with_capacity(nodes.len());
    for node in nodes {
        let NodeSpec::Simple { weights, bias: b } = node else {
            return (None, Vec::new());
        };
        w.extend_from_slice(weights);
        bias.push(*b);
    }
    (Some(w), bias)
}
