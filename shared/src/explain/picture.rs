//! Explanation pictures as RGBA images: one per internal node, the pixel heatmap for image
//! inputs or the 2-D routing map for two-feature inputs. The CLI writes them as PNG files, the
//! explorer as data URLs; both draw the same pixels.

use crate::explain::color::{diverging, probability, Rgb};
use crate::explain::RoutingMapSpec;
use crate::format::InputSpec;
use crate::tree::RewardTree;

/// One thumbnail per internal node: the pixel heatmap for image inputs, the 2-D routing map for
/// two-feature inputs; empty otherwise. Each is an RGBA image, `width` x `height`.
#[derive(Debug, Clone, PartialEq)]
pub struct Thumbnail {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// RGBA bytes, row-major, top row first.
    pub rgba: Vec<u8>,
    /// What the colours mean.
    pub legend: String,
}

/// Grid size of 2-D routing-map thumbnails.
pub const MAP_GRID: usize = 48;

fn to_rgba(colours: impl Iterator<Item = Rgb>) -> Vec<u8> {
    colours.flat_map(|c| [c.0, c.1, c.2, 255]).collect()
}

/// The thumbnails of every node (pure: no DOM).
pub fn thumbnails(tree: &RewardTree) -> Vec<Thumbnail> {
    match tree.input() {
        InputSpec::Image { .. } => (0..tree.n_nodes())
            .map_while(|i| thumbnail(tree, i))
            .collect(),
        InputSpec::Features { names, .. } if names.len() == 2 => {
            let Some(spec) = routing_map_spec(tree) else {
                return Vec::new();
            };
            let Ok(maps) = tree.routing_maps(&spec) else {
                return Vec::new();
            };
            maps.iter()
                .map(|m| routing_thumbnail(&spec, m, names))
                .collect()
        }
        InputSpec::Features { .. } => (0..tree.n_nodes())
            .filter_map(|i| thumbnail(tree, i))
            .collect(),
    }
}

/// The thumbnail of internal node `node` alone (what a view of a deep tree draws for the
/// nodes on screen): for images and weight bars it costs one node's work; for two-feature
/// routing maps the whole grid is evaluated once per call.
pub fn thumbnail(tree: &RewardTree, node: usize) -> Option<Thumbnail> {
    if node >= tree.n_nodes() {
        return None;
    }
    match tree.input() {
        InputSpec::Image { height, width, .. } => {
            let h = tree.pixel_heatmap(node).ok()?;
            // Channels summed, so a frame stack shows where any frame matters.
            let plane: Vec<f32> = h
                .values
                .sum_axis(ndarray::Axis(0))
                .iter()
                .copied()
                .collect();
            let max = plane.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            Some(Thumbnail {
                width: *width,
                height: *height,
                rgba: to_rgba(
                    plane
                        .iter()
                        .map(|&v| diverging(f64::from(v), f64::from(max))),
                ),
                legend: format!("p(pixel on) - p(black): red +{max:.3}, blue -{max:.3}"),
            })
        }
        InputSpec::Features { names, .. } if names.len() == 2 => {
            let spec = routing_map_spec(tree)?;
            let maps = tree.routing_maps(&spec).ok()?;
            Some(routing_thumbnail(&spec, maps.get(node)?, names))
        }
        InputSpec::Features { names, .. } => match tree.spec().nodes.get(node)? {
            crate::format::NodeSpec::Simple { weights, .. } => Some(weight_bars(weights, names)),
            crate::format::NodeSpec::Sophisticated { .. } => None,
        },
    }
}

/// A routing map as a thumbnail: p(left) over the grid, high y at the top.
fn routing_thumbnail(
    spec: &RoutingMapSpec,
    m: &crate::explain::RoutingMap,
    names: &[String],
) -> Thumbnail {
    Thumbnail {
        width: spec.nx,
        height: spec.ny,
        // Row 0 of the map is the low end of y: flip so high y is at the top.
        rgba: to_rgba(
            (0..spec.ny)
                .rev()
                .flat_map(|iy| (0..spec.nx).map(move |ix| (iy, ix)))
                .map(|(iy, ix)| probability(f64::from(m.values[[iy, ix]]))),
        ),
        legend: format!(
            "p(left) over {} (across) and {} (up): orange 1, teal 0",
            names[0], names[1]
        ),
    }
}

/// Size of weight bar-chart thumbnails.
pub const BARS_SIZE: usize = 64;

/// A node's weights as a bar chart (feature trees other than two features): one bar per
/// feature left to right, up and red for positive, down and blue for negative, scaled to the
/// largest |w| (features beyond 64 share columns: the largest |w| of each column is drawn).
pub fn weight_bars(weights: &[f32], names: &[String]) -> Thumbnail {
    let n = weights.len().max(1);
    let s = BARS_SIZE;
    let max = weights.iter().fold(0.0f32, |m, w| m.max(w.abs()));
    let mut rgba = vec![255u8; s * s * 4];
    let mid = s / 2;
    let bar_w = (s / n).max(1);
    for col in 0..s {
        // The features this column shows (one when n <= 64, a range otherwise).
        let (lo, hi) = if n <= s {
            (col / bar_w, col / bar_w + 1)
        } else {
            (col * n / s, ((col + 1) * n).div_ceil(s).min(n))
        };
        if lo >= weights.len() || (bar_w >= 3 && col % bar_w == bar_w - 1) {
            continue; // past the last feature, or the gap between two bars
        }
        let Some(&w) = weights[lo..hi.min(weights.len())]
            .iter()
            .max_by(|a, b| a.abs().total_cmp(&b.abs()))
        else {
            continue;
        };
        let len = if max > 0.0 {
            (w.abs() / max * (mid - 2) as f32).round() as usize
        } else {
            0
        };
        let c = diverging(f64::from(w), f64::from(max.max(1e-12)));
        let rows = if w >= 0.0 {
            mid - len..mid
        } else {
            mid + 1..mid + 1 + len
        };
        for r in rows {
            let i = (r * s + col) * 4;
            rgba[i..i + 4].copy_from_slice(&[c.0, c.1, c.2, 255]);
        }
    }
    for col in 0..s {
        let i = (mid * s + col) * 4;
        rgba[i..i + 4].copy_from_slice(&[150, 150, 150, 255]);
    }
    let shown: Vec<&str> = names.iter().take(8).map(String::as_str).collect();
    Thumbnail {
        width: s,
        height: s,
        rgba,
        legend: format!(
            "weights, one bar per feature ({}{}): red up +, blue down -, largest |w| = {max:.3}",
            shown.join(", "),
            if names.len() > 8 { ", ..." } else { "" }
        ),
    }
}

/// The plane of a two-feature tree's routing maps: its display ranges, or [-1, 1].
pub fn routing_map_spec(tree: &RewardTree) -> Option<RoutingMapSpec> {
    let InputSpec::Features {
        names,
        display_ranges,
    } = tree.input()
    else {
        return None;
    };
    if names.len() != 2 {
        return None;
    }
    let range = |j: usize| display_ranges.as_ref().map(|r| r[j]).unwrap_or([-1.0, 1.0]);
    Some(RoutingMapSpec {
        x_feature: 0,
        y_feature: 1,
        x_range: range(0),
        y_range: range(1),
        nx: MAP_GRID,
        ny: MAP_GRID,
        base: vec![0.0; 2],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thumbnails_follow_the_input_kind() {
        let cartpole = RewardTree::from_json(include_str!(
            "../../tests/fixtures/cartpole_depth2_crl.json"
        ))
        .unwrap();
        let t = thumbnails(&cartpole);
        assert_eq!(t.len(), 3);
        assert_eq!(t[0].rgba.len(), MAP_GRID * MAP_GRID * 4);
        // Node 0 routes on pole angle only (z = 10 theta): the top row (theta high) is orange
        // (p near 1), the bottom row teal (p near 0), whatever the cart position.
        let top_left = &t[0].rgba[..3];
        let bottom_right = &t[0].rgba[t[0].rgba.len() - 4..][..3];
        assert!(
            top_left[0] > 200 && bottom_right[1] > 120,
            "{top_left:?} {bottom_right:?}"
        );
        let image = RewardTree::from_json(include_str!(
            "../../tests/fixtures/image_depth1_il_normalized.json"
        ))
        .unwrap();
        let t = thumbnails(&image);
        assert_eq!((t.len(), t[0].width, t[0].height), (1, 2, 2));
        // Pixel 0 has the largest positive effect (0.593): full red.
        assert_eq!(&t[0].rgba[..4], &[178, 24, 43, 255]);
    }

    #[test]
    fn a_frame_stack_thumbnail_sums_the_channels_pixel_by_pixel() {
        let tree = RewardTree::from_json(include_str!(
            "../../tests/fixtures/image_depth1_sophisticated.json"
        ))
        .unwrap();
        let h = tree.pixel_heatmap(0).unwrap();
        let t = thumbnail(&tree, 0).unwrap();
        assert_eq!((t.width, t.height), (3, 3));
        let plane: Vec<f32> = (0..9)
            .map(|j| h.values[[0, j / 3, j % 3]] + h.values[[1, j / 3, j % 3]])
            .collect();
        let max = plane.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(max > 0.0);
        for (j, v) in plane.iter().enumerate() {
            let c = diverging(f64::from(*v), f64::from(max));
            assert_eq!(&t.rgba[4 * j..4 * j + 3], &[c.0, c.1, c.2], "pixel {j}");
        }
    }
}

#[cfg(test)]
mod bar_tests {
    use super::*;

    #[test]
    fn bars_go_up_for_positive_and_down_for_negative_weights() {
        // Four features, 16 columns each; the largest |w| (2.0) spans 30 pixels.
        let t = weight_bars(
            &[2.0, -1.0, 0.0, 0.5],
            &["a".into(), "b".into(), "c".into(), "d".into()],
        );
        let px = |r: usize, c: usize| &t.rgba[(r * BARS_SIZE + c) * 4..(r * BARS_SIZE + c) * 4 + 3];
        let white = [255, 255, 255];
        assert_ne!(
            px(2, 0),
            white,
            "the top of feature 0's bar (30 px above row 32)"
        );
        assert_eq!(px(1, 0), white);
        assert_ne!(px(33 + 14, 16), white, "feature 1: 15 px below the axis");
        assert_eq!(px(33 + 15, 16), white);
        assert_eq!(
            px(31, 16),
            white,
            "nothing above the axis for a negative weight"
        );
        assert_eq!(px(31, 32), white, "feature 2 is zero");
        assert_ne!(px(31, 48), white);
        assert!(px(2, 0)[0] > px(2, 0)[2], "positive is red");
        assert!(px(40, 16)[2] > px(40, 16)[0], "negative is blue");
        assert!(t.legend.contains("a, b, c, d") && t.legend.contains("2.000"));
    }
}
