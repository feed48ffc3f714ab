//! One snippet of the pair on screen, drawn so a person can judge it: CartPole as the cart and
//! pole over the track, played at the environment's 50 steps per second; one-channel images
//! (MNIST gridworld states) as a strip of digits; frame stacks (Atari) as a clip of each stack's
//! newest frame; other features as one line per feature. Under it, once a tree exists, the
//! tree's soft reward per state and the snippet's sum.

use std::sync::Arc;

use ddt_core::RewardTree;
use ddt_learn::dataset::PreferenceDataset;
use leptos::prelude::*;
use wasm_bindgen::{Clamped, JsCast};

use crate::background::Same;
use crate::images::{data_url, frames_picture};
use crate::label::cartpole_drawing::cartpole_shapes;
use crate::label::state::{LabelState, Pool};

/// Which snippet of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Shown on the left.
    Left,
    /// Shown on the right.
    Right,
}

/// How a pool's snippets are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SnippetLook {
    /// Cart and pole, from these observation values.
    CartPole {
        /// Cart position's index in an observation.
        x: usize,
        /// Pole angle's index.
        theta: usize,
    },
    /// One-channel images side by side.
    Strip {
        /// Image height.
        height: usize,
        /// Image width.
        width: usize,
    },
    /// Frame stacks played as a clip of their newest frame.
    Clip {
        /// Frames per stack.
        channels: usize,
        /// Frame height.
        height: usize,
        /// Frame width.
        width: usize,
    },
    /// Anything else: a line per feature.
    Lines,
}

/// How `pool`'s snippets are drawn (CartPole by its feature names, images by their shape).
pub fn snippet_look(pool: &PreferenceDataset) -> SnippetLook {
    let names = &pool.meta.feature_names;
    let at = |n: &str| names.iter().position(|f| f == n);
    if let (Some(x), Some(theta)) = (at("cart_position"), at("pole_angle")) {
        return SnippetLook::CartPole { x, theta };
    }
    match pool.observations.shape[..] {
        [1, height, width] => SnippetLook::Strip { height, width },
        [channels, height, width] => SnippetLook::Clip {
            channels,
            height,
            width,
        },
        _ => SnippetLook::Lines,
    }
}

/// SVG polyline points of `values` over a `width` x `height` box, scaled to [lo, hi] (a flat
/// series is drawn across the middle).
pub fn line_points(values: &[f32], [lo, hi]: [f32; 2], width: f64, height: f64) -> String {
    let n = values.len().max(2) - 1;
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let t = if hi > lo {
                f64::from((v - lo) / (hi - lo))
            } else {
                0.5
            };
            let x = width * i as f64 / n as f64;
            let y = height * (1.0 - t.clamp(0.0, 1.0));
            format!("{x:.1},{y:.1}")
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// The snippet's states as the tree reads them (rows of the model's features).
fn feature_rows(pool: &Pool, snippet: usize) -> ndarray::Array2<f32> {
    let steps = pool.dataset.snippet_steps(snippet);
    let k = pool.features.len();
    let mut out = ndarray::Array2::zeros((steps.len(), k));
    for (i, &r) in steps.iter().enumerate() {
        let row = pool.dataset.observations.row(r);
        for (o, &j) in out.row_mut(i).iter_mut().zip(&pool.features) {
            *o = row[j];
        }
    }
    out
}

/// The soft reward of observation row `row` of the pool.
fn row_reward(tree: &RewardTree, pool: &Pool, row: usize) -> Option<f32> {
    let values = pool.dataset.observations.row(row);
    let x: Vec<f32> = pool.features.iter().map(|&j| values[j]).collect();
    tree.soft_reward(&x, &mut tree.buffers()).ok()
}

/// The tree's soft reward of each state of `snippet`, made in the background a state per job: `None` until every state has
/// a value under `tree`, or else under one earlier tree (a line never mixes two trees).
fn rewards_later(
    ls: LabelState,
    tree: &Arc<RewardTree>,
    pool: &Arc<Pool>,
    snippet: usize,
) -> Option<Vec<f32>> {
    let g = (Same(tree.clone()), Same(pool.clone()));
    let steps = pool.dataset.snippet_steps(snippet);
    let fresh: Vec<Option<f32>> = steps
        .iter()
        .map(|&r| {
            let (t, p) = (tree.clone(), pool.clone());
            ls.training
                .state_rewards
                .fresh(&g, r, move || row_reward(&t, &p, r))
                .flatten()
        })
        .collect();
    if let Some(r) = fresh.into_iter().collect::<Option<Vec<_>>>() {
        return Some(r);
    }
    steps
        .iter()
        .map(|r| ls.training.state_rewards.previous(r).flatten())
        .collect()
}

fn context_2d(c: &web_sys::HtmlCanvasElement) -> Option<web_sys::CanvasRenderingContext2d> {
    c.get_context("2d").ok()??.dyn_into().ok()
}

/// Paints state (x, theta) on `c`.
fn paint_cartpole(c: &web_sys::HtmlCanvasElement, x: f64, theta: f64) {
    let Some(ctx) = context_2d(c) else { return };
    let (w, h) = (f64::from(c.width()), f64::from(c.height()));
    let s = cartpole_shapes(x, theta, w, h);
    ctx.set_fill_style_str(if s.past_limits { "#fff4f0" } else { "#ffffff" });
    ctx.fill_rect(0.0, 0.0, w, h);
    let line = |from: (f64, f64), to: (f64, f64), colour: &str, width: f64| {
        ctx.begin_path();
        ctx.set_stroke_style_str(colour);
        ctx.set_line_width(width);
        ctx.move_to(from.0, from.1);
        ctx.line_to(to.0, to.1);
        ctx.stroke();
    };
    line(s.track.0, s.track.1, "#555", 2.0);
    for lx in s.limits {
        line(
            (lx, s.track.0 .1 - 12.0),
            (lx, s.track.0 .1 + 12.0),
            "#c0392b",
            2.0,
        );
    }
    for end in s.angle_lines {
        line(s.pivot, end, "#bbb", 1.0);
    }
    let ((cx, cy), cw, ch) = s.cart;
    ctx.set_fill_style_str(if s.off_picture { "#c0392b" } else { "#34495e" });
    ctx.fill_rect(cx, cy, cw, ch);
    line(s.pivot, s.pole_end, "#d68910", 6.0);
}

/// Paints frame `f` of a (C, H, W) stack `values` (in [0, 1]) on `c`, scaled to fit.
fn paint_frame(c: &web_sys::HtmlCanvasElement, values: &[f32], (h, w): (usize, usize), f: usize) {
    let Some(ctx) = context_2d(c) else { return };
    let frame = &values[f * h * w..(f + 1) * h * w];
    let rgba: Vec<u8> = frame
        .iter()
        .flat_map(|v| {
            let g = (v * 255.0).clamp(0.0, 255.0) as u8;
            [g, g, g, 255]
        })
        .collect();
    if let Ok(data) =
        web_sys::ImageData::new_with_u8_clamped_array_and_sh(Clamped(&rgba), w as u32, h as u32)
    {
        let _ = ctx.put_image_data(&data, 0.0, 0.0);
    }
}

/// The snippet index of `side` in the pair on screen.
fn side_snippet(ls: LabelState, side: Side) -> Option<(std::sync::Arc<Pool>, usize)> {
    let pool = ls.pool.get()?;
    let shown = ls.session.with(|s| s.as_ref().and_then(|s| s.current))?;
    let (l, r) = shown.sides(&pool.dataset);
    Some((pool, if side == Side::Left { l } else { r }))
}

/// The drawing of one snippet (canvas clips, or a strip picture).
#[component]
fn SnippetPicture(side: Side) -> impl IntoView {
    let ls = expect_context::<LabelState>();
    let canvas = NodeRef::<leptos::html::Canvas>::new();
    Effect::new(move |_| {
        let frame = ls.playback.frame.get();
        let Some((pool, snippet)) = side_snippet(ls, side) else {
            return;
        };
        let Some(c) = canvas.get() else { return };
        let steps = pool.dataset.snippet_steps(snippet);
        let step = steps[(frame.max(0.0) as usize) % steps.len()];
        let row = pool.dataset.observations.row(step);
        match snippet_look(&pool.dataset) {
            SnippetLook::CartPole { x, theta } => {
                paint_cartpole(&c, f64::from(row[x]), f64::from(row[theta]));
            }
            SnippetLook::Clip {
                channels,
                height,
                width,
            } => {
                paint_frame(&c, &row, (height, width), channels - 1);
            }
            _ => {}
        }
    });
    move || {
        let (pool, snippet) = side_snippet(ls, side)?;
        let look = snippet_look(&pool.dataset);
        Some(match look {
            SnippetLook::CartPole { .. } => {
                view! { <canvas class="clip" node_ref=canvas width="480" height="200"></canvas> }.into_any()
            }
            SnippetLook::Clip { height, width, .. } => {
                view! { <canvas class="clip pixelated" node_ref=canvas width=width height=height></canvas> }.into_any()
            }
            SnippetLook::Strip { height, width } => {
                let mut values = Vec::new();
                pool.dataset.extend_snippet(snippet, &mut values);
                let n = pool.dataset.snippets[snippet].len;
                let url = data_url(&frames_picture(&values, (n, height, width), [0.0, 1.0], 4));
                view! { <img class="strip pixelated" src=url alt="the snippet's states, left to right" /> }.into_any()
            }
            SnippetLook::Lines => {
                let rows = feature_rows(&pool, snippet);
                let lines = rows.columns().into_iter().map(|c| {
                    let v: Vec<f32> = c.to_vec();
                    let lo = v.iter().copied().fold(f32::INFINITY, f32::min);
                    let hi = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    view! { <polyline points=line_points(&v, [lo, hi], 300.0, 40.0) /> }
                }).collect_view();
                view! { <svg class="feature-lines" viewBox="0 0 300 40">{lines}</svg> }.into_any()
            }
        })
    }
}

/// One side of the pair: the picture and, once a tree exists, its reward line and sum.
#[component]
pub fn SnippetView(
    /// Which side of the pair.
    side: Side,
) -> impl IntoView {
    let ls = expect_context::<LabelState>();
    let rewards = move || {
        let tree = ls.training.tree.get()?;
        let (pool, snippet) = side_snippet(ls, side)?;
        let r = rewards_later(ls, &tree, &pool, snippet)?;
        let leaves = tree.leaf_rewards();
        let lo = leaves.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = leaves.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let sum: f32 = r.iter().sum();
        let id = if side == Side::Left {
            "left-sum"
        } else {
            "right-sum"
        };
        Some(view! {
            <div class="snippet-reward">
                <svg viewBox="0 0 300 30" class="reward-line"><polyline points=line_points(&r, [lo, hi], 300.0, 30.0) /></svg>
                <span>"summed soft reward "<b id=id>{format!("{sum:.3}")}</b></span>
            </div>
        })
    };
    let title = if side == Side::Left {
        "left (← key)"
    } else {
        "right (→ key)"
    };
    view! {
        <div class="snippet">
            <h3>{title}</h3>
            <SnippetPicture side=side />
            {rewards}
        </div>
    }
}
