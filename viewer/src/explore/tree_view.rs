//! The tree as SVG: root at the top, explanation thumbnails in the nodes, edge widths by the
//! probability of reaching the child, the argmax path highlighted, rewards in the leaves. How
//! much of a deep tree is drawn is [`crate::state::navigation`]'s (whole tree or focus on the argmax
//! path, collapsed subtrees as summary boxes); the window onto it is the camera
//! ([`crate::explore::tree_camera`]). Thumbnails are made only for the nodes on screen, once per tree.

use std::collections::HashMap;

use leptos::prelude::*;

use ddt_core::explain::color::diverging;
use ddt_core::explain::layout::TreeLayout;
use ddt_core::explain::picture::{routing_map_spec, thumbnail};
use ddt_core::explain::RoutingMapSpec;
use ddt_core::RewardTree;

use crate::background::Lazy;
use crate::explore::tree_camera::{
    on_key, on_pointer_down, on_pointer_move, on_pointer_up, on_wheel,
};
use crate::images::data_url;
use crate::state::evaluation::Evaluation;
use crate::state::navigation::{drawing, summary, Camera, Drawn, Mode, Placed};
use crate::state::{AppState, LoadedTree, TreeGeneration};

/// Width of a node box in SVG units.
pub const NODE_W: f64 = 92.0;
const NODE_H: f64 = 104.0;
const THUMB: f64 = 64.0;
/// Radius of a leaf circle in SVG units.
pub const LEAF_R: f64 = 30.0;
const LEVEL_GAP: f64 = 150.0;
const MARGIN: f64 = 64.0;

/// Distance between leaf centres. From depth 4 on, the leaves are packed closer (a leaf is
/// 2 LEAF_R wide, the nodes above them are 2 leaf gaps apart) so a 16-leaf tree is drawn at about
/// 80% of its natural size in the panel instead of 50%.
pub fn leaf_gap(depth: usize) -> f64 {
    if depth >= 4 {
        2.0 * LEAF_R + 12.0
    } else {
        118.0
    }
}

/// Node thumbnails (data URL, legend) by node, made in the background as nodes come on
/// screen, once per tree; a learning tree shows its previous pictures meanwhile.
pub type Thumbnails = Lazy<TreeGeneration, usize, Option<(String, String)>>;

/// Node `i`'s thumbnail for `loaded` (or the stand-in from its predecessor while it is made).
fn node_thumbnail(thumbs: Thumbnails, loaded: &LoadedTree, i: usize) -> Option<(String, String)> {
    let tree = loaded.tree.clone();
    let job = move || {
        let t = thumbnail(&tree, i)?;
        Some((data_url(&t)?, t.legend))
    };
    thumbs
        .fresh(&loaded.generation(), i, job)
        .or_else(|| thumbs.previous(&i))
        .flatten()
}

/// Where a drawn slot sits in SVG units.
fn position(p: &Placed, col: f64) -> (f64, f64) {
    (MARGIN + p.x * col, MARGIN + p.level as f64 * LEVEL_GAP)
}

/// The SVG diagram of the current tree, live on the current input, with its controls.
#[component]
pub fn TreeView() -> impl IntoView {
    let state = expect_context::<AppState>();
    let thumbs = Thumbnails::new(TreeGeneration::keeps);
    let pointers = StoredValue::new(Vec::new());
    let diagram = move || {
        let loaded = state.tree.get()?;
        let eval = state.evaluation.get()?.ok()?;
        Some(diagram(state, thumbs, &loaded, &eval))
    };
    let detail = move || node_detail(state, thumbs);
    view! {
        <div class="tree-view">
            <TreeControls />
            <div class="tree-panel" id="tree-panel" tabindex="0"
                data-mode=move || state.navigation.with(|n| n.mode.name())
                data-expanded=move || state.navigation.with(|n| n.expanded.iter().map(usize::to_string).collect::<Vec<_>>().join(","))
                data-zoom=move || format!("{:.4}", state.camera.get().zoom)
                data-centre=move || { let c = state.camera.get().centre; format!("{:.5},{:.5}", c.0, c.1) }
                on:wheel=move |ev| on_wheel(state, ev)
                on:pointerdown=move |ev| on_pointer_down(pointers, ev)
                on:pointermove=move |ev| on_pointer_move(state, pointers, ev)
                on:pointerup=move |ev| on_pointer_up(pointers, ev)
                on:pointercancel=move |ev| on_pointer_up(pointers, ev)
                on:pointerleave=move |ev| on_pointer_up(pointers, ev)
                on:keydown=move |ev| on_key(state, ev)>
                {diagram}
            </div>
            {detail}
        </div>
    }
}

/// The mode switch, "fit", the reach threshold and the zoom.
#[component]
fn TreeControls() -> impl IntoView {
    let state = expect_context::<AppState>();
    let mode = move || state.navigation.with(|n| n.mode);
    let toggle = move |_| {
        state.navigation.update(|n| {
            n.mode = if n.mode == Mode::Focus {
                Mode::Whole
            } else {
                Mode::Focus
            };
        });
        state.camera.set(Camera::FIT);
    };
    let on_threshold = move |ev| {
        if let Ok(t) = event_target_value(&ev).parse::<f32>() {
            state.navigation.update(|n| n.threshold = t.clamp(0.0, 1.0));
        }
    };
    view! {
        <div class="tree-controls">
            <button id="mode-toggle" on:click=toggle>{move || if mode() == Mode::Focus { "show whole tree" } else { "focus on path" }}</button>
            <button id="fit" on:click=move |_| state.camera.set(Camera::FIT)>"fit"</button>
            <label title="whole-tree mode: collapse subtrees the current state reaches with less probability">"collapse below reach "
                <input type="range" id="reach-threshold" min="0" max="0.5" step="0.01"
                    prop:value=move || state.navigation.with(|n| n.threshold.to_string())
                    on:input=on_threshold /></label>
            <span class="zoom" id="zoom-level">{move || format!("zoom x{:.1}", state.camera.get().zoom)}</span>
            <span class="hint">"wheel / pinch zoom, drag pans, keys + - arrows 0"</span>
        </div>
    }
}

/// The drawn part of `tree` for `eval`, through the camera.
fn diagram(
    state: AppState,
    thumbs: Thumbnails,
    loaded: &LoadedTree,
    eval: &Evaluation,
) -> impl IntoView {
    let tree = &loaded.tree;
    let depth = tree.depth();
    let on_path = TreeLayout::path_to_leaf(depth, eval.argmax_leaf);
    let nav = state.navigation.get();
    let d = drawing(depth, &eval.reach, &on_path, &nav);
    let col = if d.placed.iter().any(|p| p.drawn == Drawn::Collapsed) {
        NODE_W + 18.0
    } else {
        leaf_gap(depth)
    };
    let width = 2.0 * MARGIN + (d.columns.max(1) - 1) as f64 * col;
    let height = 2.0 * MARGIN + (d.levels.max(1) - 1) as f64 * LEVEL_GAP;
    let camera = state.camera.get();
    let at: HashMap<usize, (f64, f64)> = d
        .placed
        .iter()
        .map(|p| (p.slot, position(p, col)))
        .collect();
    let edges = edges_view(&d.placed, &at, eval, tree.n_nodes(), &on_path);
    let map_spec = routing_map_spec(tree);
    let n = tree.n_nodes();
    let nodes = d
        .placed
        .iter()
        .filter(|p| p.drawn != Drawn::Leaf)
        .map(|p| {
            let (x, y) = at[&p.slot];
            if p.drawn == Drawn::Collapsed {
                return collapsed_view(state, tree, eval, p.slot, (x, y)).into_any();
            }
            // Thumbnails only for what is on screen (and a margin), made in later tasks.
            let href = camera
                .shows((x / width, y / height), 0.2)
                .then(|| node_thumbnail(thumbs, loaded, p.slot))
                .flatten()
                .map(|(url, _)| url);
            let expanded = nav.expanded.contains(&p.slot);
            node_view(
                state,
                (x, y),
                eval,
                &on_path,
                p.slot,
                href,
                map_spec.clone(),
                expanded,
            )
            .into_any()
        })
        .collect_view();
    let leaves = d
        .placed
        .iter()
        .filter(|p| p.drawn == Drawn::Leaf)
        .map(|p| leaf_view(tree, at[&p.slot], eval, p.slot - n))
        .collect_view();
    let (vx, vy, vw, vh) = camera.view_box(width, height);
    let view_box = format!("{vx:.2} {vy:.2} {vw:.2} {vh:.2}");
    view! {
        <svg id="tree-svg" viewBox=view_box preserveAspectRatio="xMidYMin meet"
            data-drawn=d.placed.len() data-collapsed=d.placed.iter().filter(|p| p.drawn == Drawn::Collapsed).count()>
            {edges}{nodes}{leaves}
        </svg>
    }
}

/// A collapsed subtree: its reach, leaf count and leaf reward range; a click expands it.
fn collapsed_view(
    state: AppState,
    tree: &RewardTree,
    eval: &Evaluation,
    slot: usize,
    (cx, cy): (f64, f64),
) -> impl IntoView {
    let s = summary(tree.depth(), slot, eval.reach[slot], tree.leaf_rewards());
    let (x, y) = (cx - NODE_W / 2.0, cy - NODE_H / 2.0);
    let expand = move |_| {
        state.navigation.update(|n| {
            n.expanded.insert(slot);
        })
    };
    view! {
        <g class="collapsed" data-node=slot id=format!("collapsed-{slot}") on:click=expand>
            <title>{format!("node {slot}: click to expand")}</title>
            <rect x=x y=y width=NODE_W height=NODE_H rx="8" />
            <text x=cx y=y + 20.0>{format!("node {slot} +")}</text>
            <text class="node-p" x=cx y=y + 44.0>{format!("reach {:.3}", s.reach)}</text>
            <text x=cx y=y + 66.0>{format!("{} leaves", s.leaves)}</text>
            <text x=cx y=y + 88.0>{format!("r {:.2} … {:.2}", s.rewards.0, s.rewards.1)}</text>
        </g>
    }
}

/// The edges between drawn slots, widths by the probability of reaching the child, the argmax
/// path highlighted.
fn edges_view(
    placed: &[Placed],
    at: &HashMap<usize, (f64, f64)>,
    eval: &Evaluation,
    n: usize,
    on_path: &[usize],
) -> impl IntoView {
    placed
        .iter()
        .filter(|p| p.slot > 0)
        .filter_map(|p| {
            let c = p.slot;
            let (a, b) = (at.get(&TreeLayout::parent(c)?)?, at.get(&c)?);
            let reach = f64::from(eval.reach[c]);
            let class = if on_path.contains(&c) {
                "edge argmax"
            } else {
                "edge"
            };
            let y1 = a.1 + NODE_H / 2.0;
            let y2 = b.1 - if c >= n { LEAF_R } else { NODE_H / 2.0 };
            let width = format!("{:.2}", 1.0 + 11.0 * reach);
            Some(view! { <line class=class x1=a.0 y1=y1 x2=b.0 y2=y2 stroke-width=width /> })
        })
        .collect_view()
}

/// Internal node `i`: its thumbnail (a click on a 2-D routing map sets the input to that
/// point), the current input's marker on the map, and p(left).
#[allow(clippy::too_many_arguments)] // one node's drawing inputs, all from the diagram
fn node_view(
    state: AppState,
    (px, py): (f64, f64),
    eval: &Evaluation,
    on_path: &[usize],
    i: usize,
    href: Option<String>,
    map_spec: Option<RoutingMapSpec>,
    expanded: bool,
) -> impl IntoView {
    let (x, y) = (px - NODE_W / 2.0, py - NODE_H / 2.0);
    let p = eval.routing[i];
    let click_spec = map_spec.clone();
    let on_map_click = move |ev: web_sys::MouseEvent| {
        let Some(s) = click_spec.as_ref() else { return };
        let Some(el) = ev
            .target()
            .and_then(|t| wasm_bindgen::JsCast::dyn_into::<web_sys::Element>(t).ok())
        else {
            return;
        };
        let r = el.get_bounding_client_rect();
        if r.width() <= 0.0 || r.height() <= 0.0 {
            return;
        }
        let fx = ((f64::from(ev.client_x()) - r.left()) / r.width()).clamp(0.0, 1.0) as f32;
        let fy = ((f64::from(ev.client_y()) - r.top()) / r.height()).clamp(0.0, 1.0) as f32;
        let x = s.x_range[0] + fx * (s.x_range[1] - s.x_range[0]);
        let y = s.y_range[1] - fy * (s.y_range[1] - s.y_range[0]);
        state.input.update(|v| {
            if let Some(e) = v.get_mut(s.x_feature) {
                *e = x;
            }
            if let Some(e) = v.get_mut(s.y_feature) {
                *e = y;
            }
        });
    };
    let marker = map_spec.as_ref().and_then(|s| {
        let v = state.input.get();
        let fx = (f64::from(v.get(s.x_feature).copied()?) - f64::from(s.x_range[0]))
            / f64::from(s.x_range[1] - s.x_range[0]);
        let fy = (f64::from(v.get(s.y_feature).copied()?) - f64::from(s.y_range[0]))
            / f64::from(s.y_range[1] - s.y_range[0]);
        let (mx, my) = (
            x + (NODE_W - THUMB) / 2.0 + fx.clamp(0.0, 1.0) * THUMB,
            y + 6.0 + (1.0 - fy.clamp(0.0, 1.0)) * THUMB,
        );
        Some(view! { <circle class="map-marker" cx=mx cy=my r="3" /> })
    });
    let class = if on_path.contains(&i) {
        "node argmax"
    } else {
        "node"
    };
    let (tx, ty) = (x + (NODE_W - THUMB) / 2.0, y + 6.0);
    let (label_y, p_y) = (y + NODE_H - 20.0, y + NODE_H - 6.0);
    let p_id = format!("p-left-{i}");
    let p_text = format!("p(L) {p:.3}");
    view! {
        <g class=class data-node=i on:click=move |_| state.selected.set(Some(i))>
            <rect x=x y=y width=NODE_W height=NODE_H rx="8" />
            {href.map(|h| view! { <image href=h x=tx y=ty width=THUMB height=THUMB preserveAspectRatio="none" style="image-rendering: pixelated" id=format!("map-{i}") on:click=on_map_click /> })}
            {marker}
            <text class="node-label" x=px y=label_y>{format!("node {i}")}</text>
            <text class="node-p" id=p_id x=px y=p_y>{p_text}</text>
            {expanded.then(|| view! {
                <g class="collapse-button" id=format!("collapse-{i}") on:click=move |ev: web_sys::MouseEvent| {
                    ev.stop_propagation();
                    state.navigation.update(|n| { n.expanded.remove(&i); });
                }>
                    <title>"collapse this subtree"</title>
                    <circle cx=x + NODE_W - 4.0 cy=y + 4.0 r="9" /><text x=x + NODE_W - 4.0 y=y + 8.0>"−"</text>
                </g>
            })}
        </g>
    }
}

/// Leaf `l`: its reward coloured on the tree's reward range, its path probability, and for CRL
/// leaves the class distribution Q as small bars.
fn leaf_view(
    tree: &RewardTree,
    (px, py): (f64, f64),
    eval: &Evaluation,
    l: usize,
) -> impl IntoView {
    let (lo, hi) = tree.reward_bounds();
    let mid = (lo + hi) / 2.0;
    let half = ((hi - lo) / 2.0).max(1e-6);
    let pt = ddt_core::explain::layout::Point { x: px, y: py };
    let reward = tree.leaf_rewards()[l];
    let fill = diverging(f64::from(reward - mid), f64::from(half)).hex();
    let class = if l == eval.argmax_leaf {
        "leaf argmax"
    } else {
        "leaf"
    };
    let (reward_y, p_y) = (pt.y + 5.0, pt.y + LEAF_R + 16.0);
    let p_text = format!("P {:.3}", eval.path[l]);
    let class_rewards = match &tree.spec().leaves {
        ddt_core::format::LeafSpec::Classes { rewards, .. } => rewards.clone(),
        ddt_core::format::LeafSpec::Interpolation { .. } => Vec::new(),
    };
    let classes = (tree.leaf_kind() == ddt_core::LeafKind::Classes).then(|| {
        let q = tree.leaf_distributions()[l].clone();
        let values: Vec<String> = class_rewards.iter().zip(&q).map(|(r, p)| format!("R={r}: {p:.3}")).collect();
        let bw = 2.0 * LEAF_R / q.len().max(1) as f64;
        let bars = q.iter().enumerate().map(|(k, &p)| {
            let hgt = 18.0 * f64::from(p);
            let bx = pt.x - LEAF_R + k as f64 * bw;
            let by = p_y + 24.0 - hgt;
            view! { <rect class="leaf-q" x=bx y=by width=(bw - 1.0).max(1.0) height=hgt /> }
        }).collect_view();
        view! { <g class="leaf-classes" id=format!("leaf-q-{l}")><title>{values.join(", ")}</title>{bars}</g> }
    });
    view! {
        <g class=class data-leaf=l>
            <circle cx=pt.x cy=pt.y r=LEAF_R fill=fill />
            <text class="leaf-reward" x=pt.x y=reward_y>{format!("{reward:.2}")}</text>
            <text class="leaf-p" x=pt.x y=p_y>{p_text}</text>
            {classes}
        </g>
    }
}

/// The selected node's explanation, enlarged, with its legend.
fn node_detail(state: AppState, thumbs: Thumbnails) -> Option<impl IntoView> {
    let i = state.selected.get()?;
    let loaded = state.tree.get()?;
    let (url, legend) = node_thumbnail(thumbs, &loaded, i)?;
    Some(view! {
        <div class="detail" id="node-detail">
            <div class="detail-head"><b>{format!("node {i}")}</b>
                <button on:click=move |_| state.selected.set(None)>"close"</button></div>
            <img src=url width="280" height="280" style="image-rendering: pixelated" />
            <div class="legend">{legend}</div>
        </div>
    })
}
