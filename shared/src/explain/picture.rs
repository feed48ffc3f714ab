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
        InputSpec::Image { height, width, .. } => {
            let Ok(maps) = tree.pixel_heatmaps() else {
                return Vec::new();
            };
            maps.iter()
                .map(|h| {
                    // Channels summed, so a frame stack shows where any frame matters.
                    let plane: Vec<f32> = (0..height * width)
                        .map(|j| h.values.iter().skip(j).step_by(height * width).sum())
                        .collect();
                    let max = plane.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                    Thumbnail {
                        width: *width,
                        height: *height,
                        rgba: to_rgba(
                            plane
                                .iter()
                                .map(|&v| diverging(f64::from(v), f64::from(max))),
                        ),
                        legend: format!("p(pixel on) - p(black): red +{max:.3}, blue -{max:.3}"),
                    }
                })
                .collect()
        }
        InputSpec::Features { names, .. } if names.len() == 2 => {
            let Some(spec) = routing_map_spec(tree) else {
                return Vec::new();
            };
            let Ok(maps) = tree.routing_maps(&spec) else {
                return Vec::new();
            };
            maps.iter()
                .map(|m| Thumbnail {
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
                })
                .collect()
        }
        InputSpec::Features { .. } => Vec::new(),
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
}
