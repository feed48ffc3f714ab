//! `ddt-train explain`: the figures a person looks at to judge a reward tree.
//!
//! - `tree.svg`: the tree, root at the top, each internal node with its explanation picture
//!   (pixel heatmap or 2-D routing map, `ddt_core::explain::picture`), each leaf with its reward;
//! - `node-<i>.png`: each picture, enlarged;
//! - `tree.txt`: the text rendering;
//! - with a dataset: `leaf-usage.txt` (dead leaves flagged) and `trace-node-<i>.png` strips of
//!   synthetic traces for image inputs (states nearest p = 1, .75, .5, .25, 0);
//! - for two-feature inputs, `routing-variation.txt`: how much each node's routing changes along
//!   each feature inside a region (CartPole: inside the track and the angle limit).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use ddt_core::explain::color::diverging;
use ddt_core::explain::layout::TreeLayout;
use ddt_core::explain::picture::{routing_map_spec, thumbnails, Thumbnail};
use ddt_core::explain::{RoutingMapSpec, TRACE_TARGETS};
use ddt_core::format::InputSpec;
use ddt_core::RewardTree;

use crate::error::TrainerError;
use crate::escape::xml;
use crate::plot::draw_label;
pub use crate::plot::png_bytes;
use ddt_learn::dataset::PreferenceDataset;
use ddt_learn::train_config::model_features;

/// Nearest-neighbour enlargement by `k`.
pub fn enlarge(t: &Thumbnail, k: usize) -> Thumbnail {
    let (w, h) = (t.width * k, t.height * k);
    let mut rgba = vec![0; w * h * 4];
    for y in 0..h {
        for x in 0..w {
            let s = ((y / k) * t.width + x / k) * 4;
            rgba[(y * w + x) * 4..][..4].copy_from_slice(&t.rgba[s..s + 4]);
        }
    }
    Thumbnail {
        width: w,
        height: h,
        rgba,
        legend: t.legend.clone(),
    }
}

/// The tree as a standalone SVG with embedded pictures.
pub fn tree_svg(
    tree: &RewardTree,
    pictures: &[Thumbnail],
    title: &str,
) -> Result<String, TrainerError> {
    let (node_w, node_h, thumb, leaf_r) = (120.0, 150.0, 104.0, 34.0);
    let layout = TreeLayout::new(tree.depth(), 140.0, 200.0, 90.0);
    let n = tree.n_nodes();
    let (lo, hi) = tree.reward_bounds();
    let (mid, half) = ((lo + hi) / 2.0, ((hi - lo) / 2.0).max(1e-6));
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w} {h}" width="{w}" height="{h}" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/><text x="12" y="24" font-size="16">{title}</text><g transform="translate(0, 30)">"#,
        w = layout.width.max(640.0),
        h = layout.height + 70.0,
        title = xml(title)
    );
    for c in 1..layout.points.len() {
        let p = TreeLayout::parent(c).unwrap_or(0);
        let (a, b) = (layout.points[p], layout.points[c]);
        let side = if c % 2 == 1 { "L" } else { "R" };
        let y2 = b.y - if c >= n { leaf_r } else { node_h / 2.0 };
        let _ = write!(
            s,
            r##"<line x1="{}" y1="{}" x2="{}" y2="{y2}" stroke="#9aa4ae" stroke-width="2"/><text x="{}" y="{}" font-size="12" fill="#6a737d">{side}</text>"##,
            a.x,
            a.y + node_h / 2.0,
            b.x,
            (a.x + b.x) / 2.0 + 6.0,
            (a.y + node_h / 2.0 + y2) / 2.0
        );
    }
    for i in 0..n {
        let pt = layout.points[i];
        let (x, y) = (pt.x - node_w / 2.0, pt.y - node_h / 2.0);
        let _ = write!(
            s,
            r##"<rect x="{x}" y="{y}" width="{node_w}" height="{node_h}" rx="8" fill="white" stroke="#d8dde3" stroke-width="1.5"/>"##
        );
        if let Some(t) = pictures.get(i) {
            let png = png_bytes(t.width, t.height, &t.rgba)?;
            let _ = write!(
                s,
                r#"<image x="{}" y="{}" width="{thumb}" height="{thumb}" preserveAspectRatio="none" style="image-rendering:pixelated" href="data:image/png;base64,{}"/>"#,
                x + (node_w - thumb) / 2.0,
                y + 8.0,
                base64::engine::general_purpose::STANDARD.encode(&png)
            );
        }
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" font-size="13" text-anchor="middle">node {i}</text>"#,
            pt.x,
            y + node_h - 14.0
        );
    }
    for l in 0..tree.n_leaves() {
        let pt = layout.points[n + l];
        let r = tree.leaf_rewards()[l];
        let fill = diverging(f64::from(r - mid), f64::from(half)).hex();
        let _ = write!(
            s,
            r##"<circle cx="{}" cy="{}" r="{leaf_r}" fill="{fill}" stroke="#d8dde3"/><text x="{}" y="{}" font-size="15" font-weight="bold" text-anchor="middle">{r:.2}</text><text x="{}" y="{}" font-size="11" text-anchor="middle" fill="#6a737d">leaf {l}</text>"##,
            pt.x,
            pt.y,
            pt.x,
            pt.y + 5.0,
            pt.x,
            pt.y + leaf_r + 16.0
        );
    }
    if let Some(t) = pictures.first() {
        let _ = write!(
            s,
            r##"<text x="12" y="{}" font-size="12" fill="#6a737d">{}</text>"##,
            layout.height + 28.0,
            xml(&t.legend)
        );
    }
    s.push_str("</g></svg>");
    Ok(s)
}

/// How much node i's p(left) changes along each axis of a routing map: the mean over rows of
/// (max - min along x) and the mean over columns of (max - min along y).
pub fn routing_variation(
    tree: &RewardTree,
    spec: &RoutingMapSpec,
) -> Result<Vec<(f32, f32)>, TrainerError> {
    let maps = tree
        .routing_maps(spec)
        .map_err(|e| TrainerError::input("routing map", "a valid grid", e))?;
    Ok(maps
        .iter()
        .map(|m| {
            let v = &m.values;
            let range = |it: &mut dyn Iterator<Item = f32>| {
                let (lo, hi) = it.fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), x| {
                    (a.min(x), b.max(x))
                });
                hi - lo
            };
            let along_x = (0..spec.ny)
                .map(|iy| range(&mut (0..spec.nx).map(|ix| v[[iy, ix]])))
                .sum::<f32>()
                / spec.ny as f32;
            let along_y = (0..spec.nx)
                .map(|ix| range(&mut (0..spec.ny).map(|iy| v[[iy, ix]])))
                .sum::<f32>()
                / spec.nx as f32;
            (along_x, along_y)
        })
        .collect())
}

/// Bound on the f32 states `explain` holds for leaf usage and traces.
const EXPLAIN_STATE_BYTES: usize = 256 << 20;

fn write(path: &Path, bytes: &[u8]) -> Result<(), TrainerError> {
    ddt_core::io::write_atomic(path, bytes).map_err(TrainerError::io(path))
}

/// The files `explain` writes, into one directory, in order.
struct Written<'a> {
    dir: &'a Path,
    files: Vec<PathBuf>,
}

impl Written<'_> {
    fn put(&mut self, name: &str, bytes: &[u8]) -> Result<(), TrainerError> {
        let p = self.dir.join(name);
        write(&p, bytes)?;
        self.files.push(p);
        Ok(())
    }
}

/// Writes every figure of `tree` into `out_dir`; returns the files written.
pub fn explain(
    tree: &RewardTree,
    dataset: Option<&PreferenceDataset>,
    out_dir: &Path,
    title: &str,
) -> Result<Vec<PathBuf>, TrainerError> {
    std::fs::create_dir_all(out_dir).map_err(TrainerError::io(out_dir))?;
    let mut out = Written {
        dir: out_dir,
        files: Vec::new(),
    };
    out.put("tree.txt", tree.render_text().as_bytes())?;
    let pictures = thumbnails(tree);
    out.put("tree.svg", tree_svg(tree, &pictures, title)?.as_bytes())?;
    for (i, t) in pictures.iter().enumerate() {
        let k = (280 / t.width.max(1)).max(1);
        let big = enlarge(t, k);
        out.put(
            &format!("node-{i}.png"),
            &png_bytes(big.width, big.height, &big.rgba)?,
        )?;
    }
    if let Some(spec) = routing_map_spec(tree) {
        routing_texts(tree, &spec, &mut out)?;
    }
    if let Some(d) = dataset {
        let states = sample_states(d)?;
        out.put("leaf-usage.txt", leaf_usage_text(tree, &states)?.as_bytes())?;
        trace_figures(tree, &states.states, &mut out)?;
    }
    Ok(out.files)
}

/// `routing-variation.txt` for two-feature trees, and `edge-probe.txt` for CartPole.
fn routing_texts(
    tree: &RewardTree,
    spec: &RoutingMapSpec,
    out: &mut Written<'_>,
) -> Result<(), TrainerError> {
    // Inside the region where the true CartPole reward is 1 when the features are
    // (cart position, pole angle); the display ranges otherwise.
    let cartpole = matches!(tree.input(), InputSpec::Features { names, .. } if names == &["cart_position", "pole_angle"]);
    let region = if cartpole {
        RoutingMapSpec {
            x_range: [-2.4, 2.4],
            y_range: [-0.2094, 0.2094],
            ..spec.clone()
        }
    } else {
        spec.clone()
    };
    let mut text = format!(
        "Mean change of p(left) across the grid, along each feature ({} in [{}, {}], {} in [{}, {}]):\n",
        tree.feature_name(0), region.x_range[0], region.x_range[1], tree.feature_name(1), region.y_range[0], region.y_range[1]
    );
    for (i, (ax, ay)) in routing_variation(tree, &region)?.iter().enumerate() {
        let _ = writeln!(
            text,
            "node {i}: along {} {ax:.3}, along {} {ay:.3}",
            tree.feature_name(0),
            tree.feature_name(1)
        );
    }
    out.put("routing-variation.txt", text.as_bytes())?;
    if cartpole {
        let probe = crate::rl::reward_probe::probe_text(tree, &[-2.4, -1.2, 0.0, 1.2, 2.4])?;
        out.put("edge-probe.txt", probe.as_bytes())?;
    }
    Ok(())
}

/// The dataset states `explain` looks at: the model's features of evenly spread observations.
struct SampledStates {
    states: ndarray::Array2<f32>,
    /// Observations in the dataset.
    total: usize,
}

/// At most 20,000 states and 256 MB of f32 (Atari stacks are 113 KB each), spread evenly over
/// the dataset: demonstrations are stored in order of return.
fn sample_states(d: &PreferenceDataset) -> Result<SampledStates, TrainerError> {
    let features = model_features(d);
    let total = d.observations.len();
    let n = total
        .min(20_000)
        .min((EXPLAIN_STATE_BYTES / (4 * features.len().max(1))).max(1));
    let mut flat = Vec::with_capacity(n * features.len());
    let mut buf = vec![0.0; d.observations.row_len()];
    for k in 0..n {
        d.observations.row_into(k * total / n, &mut buf);
        flat.extend(features.iter().map(|&j| buf[j]));
    }
    let states = ndarray::Array2::from_shape_vec((n, features.len()), flat)
        .map_err(|e| TrainerError::input("states", "a matrix", e))?;
    Ok(SampledStates { states, total })
}

fn observations_error(e: ddt_core::InputError) -> TrainerError {
    TrainerError::input("dataset observations", "the tree's input", e)
}

/// `leaf-usage.txt`: how often each leaf is the argmax leaf, dead leaves flagged.
fn leaf_usage_text(tree: &RewardTree, sampled: &SampledStates) -> Result<String, TrainerError> {
    let usage = tree
        .leaf_usage(sampled.states.view())
        .map_err(observations_error)?;
    let (n, total) = (sampled.states.nrows(), sampled.total);
    let mut text = format!(
        "Leaf usage over {} observations of the dataset{}:\n",
        usage.states,
        if n < total {
            format!(" (every {:.1}th of {total})", total as f64 / n as f64)
        } else {
            String::new()
        }
    );
    for l in 0..tree.n_leaves() {
        let _ = writeln!(
            text,
            "leaf {l}: argmax for {:.1}% of states, mean path probability {:.3}{}",
            100.0 * usage.argmax_fraction(l),
            usage.mean_path_probability[l],
            if usage.argmax_count[l] == 0 {
                "  DEAD (never the argmax leaf)"
            } else {
                ""
            }
        );
    }
    Ok(text)
}

/// `trace-node-<i>.png` and `.txt` for image inputs: the states nearest each target p(left).
fn trace_figures(
    tree: &RewardTree,
    states: &ndarray::Array2<f32>,
    out: &mut Written<'_>,
) -> Result<(), TrainerError> {
    let InputSpec::Image {
        channels,
        height,
        width,
        ..
    } = *tree.input()
    else {
        return Ok(());
    };
    let traces = tree
        .synthetic_traces(states.view())
        .map_err(observations_error)?;
    for t in &traces {
        let picks: Vec<_> = t.nearest(&TRACE_TARGETS).into_iter().flatten().collect();
        if picks.is_empty() {
            continue;
        }
        let rows: Vec<usize> = picks.iter().map(|e| e.state).collect();
        let probs: Vec<String> = picks.iter().map(|e| format!("{:.3}", e.p_left)).collect();
        let labels: Vec<String> = probs.iter().map(|p| format!("p={p}")).collect();
        let (w, h, rgba) = trace_strip(states.view(), &rows, (channels, height, width), &labels)?;
        out.put(
            &format!("trace-node-{}.png", t.node),
            &png_bytes(w, h, &rgba)?,
        )?;
        let text = format!(
            "states nearest p(left) = 1, .75, .5, .25, 0 (of {} reaching node {}): p = {}\n",
            t.entries.len(),
            t.node,
            probs.join(", ")
        );
        out.put(&format!("trace-node-{}.txt", t.node), text.as_bytes())?;
    }
    Ok(())
}

/// Height of the label band under each row of a trace strip: a 14-pixel font placed 6 pixels
/// under the image (its tallest glyphs reach 2 above that), and room for descenders.
const LABEL_BAND: usize = LABEL_SIZE as usize + 8;
const LABEL_SIZE: u32 = 14;

/// The picked states of a trace as one image: for single-channel inputs the states side by side
/// (ink dark on white, 4x), for stacks one row per state with its channels (frames) left to right
/// as the emulator shows them. `labels[i]` (the state's p(left)) is written under state i's
/// image (single channel) or under its row (stacks). Returns (width, height, RGBA).
pub fn trace_strip(
    states: ndarray::ArrayView2<'_, f32>,
    rows: &[usize],
    (channels, height, width): (usize, usize, usize),
    labels: &[String],
) -> Result<(usize, usize, Vec<u8>), TrainerError> {
    let k = (112 / height.max(1)).max(1);
    let gap = 6;
    let (cw, ch) = (width * k, height * k);
    // Grid: single-channel -> 1 row of states; stacks -> a row per state, a column per channel.
    let (cols, grid_rows) = if channels == 1 {
        (rows.len(), 1)
    } else {
        (channels, rows.len())
    };
    let band = if labels.is_empty() { 0 } else { LABEL_BAND };
    let row_height = ch + band + gap;
    let (w, h) = (cols * (cw + gap), grid_rows * row_height);
    let mut rgba = vec![255u8; w * h * 4];
    for (slot, &state) in rows.iter().enumerate() {
        let (gx, gy) = if channels == 1 { (slot, 0) } else { (0, slot) };
        for c in 0..channels {
            let gx = if channels == 1 { gx } else { c };
            for y in 0..ch {
                for x in 0..cw {
                    let v = states[[state, c * height * width + (y / k) * width + x / k]]
                        .clamp(0.0, 1.0);
                    let g = if channels == 1 {
                        255.0 * (1.0 - v)
                    } else {
                        255.0 * v
                    } as u8;
                    let py = gy * row_height + y;
                    let px = gx * (cw + gap) + x;
                    rgba[(py * w + px) * 4..][..3].copy_from_slice(&[g, g, g]);
                }
            }
        }
        if let Some(label) = labels.get(slot) {
            let top = gy * row_height + ch + 6;
            draw_label(
                &mut rgba,
                (w, h),
                (gx * (cw + gap) + 2, top),
                label,
                LABEL_SIZE,
            )?;
        }
    }
    Ok((w, h, rgba))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trace_strips_lay_out_states_and_frames() {
        // Two states of a 2-channel 2x2 input (k = 56): a row per state, a column per channel.
        let states = ndarray::array![[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5], [0.0; 8]];
        let (w, h, rgba) = trace_strip(states.view(), &[0, 1], (2, 2, 2), &[]).unwrap();
        assert_eq!((w, h), (2 * (112 + 6), 2 * (112 + 6)));
        let at = |x: usize, y: usize| rgba[(y * w + x) * 4];
        assert_eq!(
            at(0, 0),
            255,
            "state 0, frame 0, pixel (0, 0) = 1.0 shown white"
        );
        assert_eq!(at(60, 0), 0, "pixel (1, 0) = 0");
        assert_eq!(at(118 + 60, 60), 127, "frame 1, pixel (1, 1) = 0.5");
        assert_eq!(at(0, 118), 0, "state 1 is black");
        // Single channel: states side by side, ink dark.
        let one = ndarray::array![[1.0, 0.0, 0.0, 0.0]];
        let (w1, h1, px) = trace_strip(one.view(), &[0], (1, 2, 2), &[]).unwrap();
        assert_eq!((w1, h1), (118, 118));
        assert_eq!(px[0], 0);
    }

    #[test]
    fn trace_strip_labels_go_in_a_band_under_each_state() {
        // Two 2x2 states side by side (k = 56, 112-pixel images, a 6-pixel gap), labelled: the
        // band adds 14 + 8 rows, and each label's ink lies in the band under its own state.
        let two = ndarray::array![[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]];
        let labels = ["p=1.000".to_string(), "p=0.5".to_string()];
        let (w, h, rgba) = trace_strip(two.view(), &[0, 1], (1, 2, 2), &labels).unwrap();
        assert_eq!((w, h), (2 * 118, 112 + 22 + 6));
        let ink: Vec<(usize, usize)> = rgba
            .chunks_exact(4)
            .enumerate()
            .filter(|(_, p)| p[0] < 0x80)
            .map(|(i, _)| (i % w, i / w))
            .collect();
        assert!(!ink.is_empty());
        assert!(
            ink.iter().all(|&(_, y)| (112 + 2..112 + 22).contains(&y)),
            "ink only in the band, at least 2 rows under the images"
        );
        let under = |x0: usize, x1: usize| ink.iter().filter(|(x, _)| (x0..x1).contains(x)).count();
        assert!(
            under(2, 112) > 20 && under(120, 230) > 20,
            "each state has its label"
        );
        assert_eq!(
            under(112, 120),
            0,
            "labels start 2 pixels into their own column"
        );
    }

    #[test]
    fn enlarge_repeats_pixels() {
        let t = Thumbnail {
            width: 2,
            height: 1,
            rgba: vec![1, 2, 3, 4, 5, 6, 7, 8],
            legend: String::new(),
        };
        let b = enlarge(&t, 2);
        assert_eq!((b.width, b.height), (4, 2));
        assert_eq!(
            &b.rgba[..16],
            &[1, 2, 3, 4, 1, 2, 3, 4, 5, 6, 7, 8, 5, 6, 7, 8]
        );
    }
}
