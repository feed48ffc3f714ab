//! Pixel heatmaps: for node i and pixel j, p_i(black image with pixel j on) - p_i(black image).
//!
//! "Black" and "on" are the ends of the input's `value_range` in raw pixel space; the tree's own
//! normalisation is applied after, exactly as inference does. A simple node has the closed form
//! z_on(j) = z_blank + beta * w_j * (on_j - black_j) (normalised values). A sophisticated node is
//! evaluated exactly too, but incrementally: one pixel changes only the convolution outputs whose
//! window covers it, so z_on(j) = z_blank + beta * sum over those outputs of
//! w_out * (LeakyReLU(pre + k * d) - LeakyReLU(pre)). This equals evaluating the batch of
//! one-pixel images (tested against that), at a fraction of the cost on 84x84x4 Atari stacks.

use ndarray::Array3;

use crate::error::InputError;
use crate::format::{InputSpec, NodeSpec};
use crate::inference::conv2d;
use crate::math::{dot, leaky_relu, sigmoid};
use crate::tree::RewardTree;

/// The heatmap of one node over the (C, H, W) input.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    /// The internal node.
    pub node: usize,
    /// p(blank): the routing probability of the black image.
    pub blank_probability: f32,
    /// [C, H, W]: p(pixel on) - p(blank).
    pub values: Array3<f32>,
}

impl Heatmap {
    /// Largest |value|, for a symmetric colour scale (0 for an all-zero map).
    pub fn max_abs(&self) -> f32 {
        self.values.iter().fold(0.0f32, |m, v| m.max(v.abs()))
    }
}

impl RewardTree {
    /// The pixel heatmap of every internal node, in heap order.
    pub fn pixel_heatmaps(&self) -> Result<Vec<Heatmap>, InputError> {
        (0..self.n_nodes()).map(|i| self.pixel_heatmap(i)).collect()
    }

    /// The pixel heatmap of internal node `node`.
    ///
    /// # Shapes
    /// - returns values [C, H, W]
    pub fn pixel_heatmap(&self, node: usize) -> Result<Heatmap, InputError> {
        let InputSpec::Image {
            channels,
            height,
            width,
            value_range: [black, white],
            ..
        } = *self.input()
        else {
            return Err(InputError::NotAnImage {
                what: "pixel_heatmap",
            });
        };
        if node >= self.n_nodes() {
            return Err(InputError::OutOfRange {
                what: "node",
                expected: format!("an internal node index < {}", self.n_nodes()),
                found: node.to_string(),
            });
        }
        let n = self.input_len();
        // Normalised black and white value of every input element.
        let blank_raw = vec![black; n];
        let mut blank = vec![0.0; n];
        let blank = self.normalized(&blank_raw, &mut blank).to_vec();
        let on_raw = vec![white; n];
        let mut on = vec![0.0; n];
        let on = self.normalized(&on_raw, &mut on).to_vec();

        let (z_blank, values) = match &self.spec.nodes[node] {
            NodeSpec::Simple { weights, bias } => {
                simple_heatmap(weights, *bias, self.beta(), &blank, &on)
            }
            NodeSpec::Sophisticated { .. } => self.sophisticated_heatmap(node, &blank, &on)?,
        };
        let values = Array3::from_shape_vec((channels, height, width), values).map_err(|_| {
            InputError::Shape {
                what: "heatmap",
                expected: vec![channels, height, width],
                found: vec![n],
            }
        })?;
        Ok(Heatmap {
            node,
            blank_probability: sigmoid(z_blank),
            values,
        })
    }

    /// Sophisticated node `node`: (z of the blank image, p(pixel on) - p(blank) per element),
    /// changing only the convolution outputs whose window covers the pixel.
    fn sophisticated_heatmap(
        &self,
        node: usize,
        blank: &[f32],
        on: &[f32],
    ) -> Result<(f32, Vec<f32>), InputError> {
        let (
            NodeSpec::Sophisticated {
                conv,
                leaky_relu_slope: slope,
                weights: lin,
                bias,
            },
            Some(g),
        ) = (&self.spec.nodes[node], self.conv_geometry(node))
        else {
            return Err(InputError::OutOfRange {
                what: "node",
                expected: "a sophisticated node with convolution geometry".into(),
                found: node.to_string(),
            });
        };
        let beta = self.beta();
        let mut pre = vec![0.0f32; g.out_len()];
        let mut cols = vec![0.0f32; g.out_width * g.patch_len()];
        conv2d(&g, &conv.weights, &conv.bias, blank, &mut cols, &mut pre);
        let act: Vec<f32> = pre.iter().map(|&v| leaky_relu(v, *slope)).collect();
        let z_blank = beta * (dot(lin, &act) + bias);
        let p_blank = sigmoid(z_blank);
        let (k, s, p) = (g.kernel, g.stride, g.padding);
        let (oh, ow) = (g.out_height, g.out_width);
        let (channels, height, width) = (g.in_channels, g.in_height, g.in_width);
        // Output positions o_pos with o_pos*s + kk - p == pos for some kk in 0..k.
        let outputs_covering = |pos: usize, limit: usize| {
            (0..k).filter_map(move |kk| {
                let t = (pos + p).checked_sub(kk)?;
                (t % s == 0 && t / s < limit).then_some((kk, t / s))
            })
        };
        // Listed once per row and per column (not per pixel and output channel).
        let rows: Vec<Vec<(usize, usize)>> = (0..height)
            .map(|y| outputs_covering(y, oh).collect())
            .collect();
        let cols: Vec<Vec<(usize, usize)>> = (0..width)
            .map(|x| outputs_covering(x, ow).collect())
            .collect();
        let mut values = vec![0.0f32; blank.len()];
        for c in 0..channels {
            for (y, rows_y) in rows.iter().enumerate() {
                for (x, cols_x) in cols.iter().enumerate() {
                    let j = (c * height + y) * width + x;
                    let d = on[j] - blank[j];
                    let mut dz = 0.0f32;
                    for o in 0..g.out_channels {
                        let wbase = (o * channels + c) * k * k;
                        for &(ky, oy) in rows_y {
                            for &(kx, ox) in cols_x {
                                let q = (o * oh + oy) * ow + ox;
                                let changed = leaky_relu(
                                    pre[q] + conv.weights[wbase + ky * k + kx] * d,
                                    *slope,
                                );
                                dz += lin[q] * (changed - act[q]);
                            }
                        }
                    }
                    values[j] = sigmoid(z_blank + beta * dz) - p_blank;
                }
            }
        }
        Ok((z_blank, values))
    }
}

/// A simple node: (z of the blank image, p(pixel on) - p(blank) per element), in closed form.
fn simple_heatmap(
    weights: &[f32],
    bias: f32,
    beta: f32,
    blank: &[f32],
    on: &[f32],
) -> (f32, Vec<f32>) {
    let z_blank = beta * (dot(weights, blank) + bias);
    let p_blank = sigmoid(z_blank);
    let values = weights
        .iter()
        .zip(on.iter().zip(blank))
        .map(|(w, (on, blank))| sigmoid(z_blank + beta * w * (on - blank)) - p_blank)
        .collect();
    (z_blank, values)
}
