//! The tree as SVG: root at the top, explanation thumbnails in the nodes, edge widths by the
//! probability of reaching the child, the argmax path highlighted, rewards in the leaves.

use leptos::prelude::*;

use ddt_core::explain::color::diverging;
use ddt_core::explain::layout::TreeLayout;
use ddt_core::explain::picture::routing_map_spec;
use ddt_core::explain::RoutingMapSpec;
use ddt_core::RewardTree;

use crate::evaluation::Evaluation;
use crate::images::data_url;
use crate::state::AppState;

/// Width of a node box in SVG units.
pub const NODE_W: f64 = 92.0;
const NODE_H: f64 = 104.0;
const THUMB: f64 = 64.0;
/// Radius of a leaf circle in SVG units.
pub const LEAF_R: f64 = 30.0;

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

/// The SVG diagram of the current tree, live on the current input.
#[component]
pub fn TreeView() -> impl IntoView {
    let state = expect_context::<AppState>();
    // Data URLs depend only on the tree (memoised thumbnails), never on the input.
    let urls = Memo::new(move |_| {
        state
            .thumbnails
            .with(|ts| ts.iter().map(data_url).collect::<Vec<_>>())
    });
    let diagram = move || {
        let loaded = state.tree.get()?;
        let tree = loaded.tree.clone();
        let eval = state.evaluation.get()?.ok()?;
        let depth = tree.depth();
        let layout = TreeLayout::new(depth, leaf_gap(depth), 150.0, 64.0);
        let on_path = TreeLayout::path_to_leaf(depth, eval.argmax_leaf);
        let urls = urls.get();
        let map_spec = routing_map_spec(&tree);
        let edges = edges_view(&layout, &eval, tree.n_nodes(), &on_path);
        let nodes = (0..tree.n_nodes())
            .map(|i| {
                let href = urls.get(i).cloned().flatten();
                node_view(state, &layout, &eval, &on_path, i, href, map_spec.clone())
            })
            .collect_view();
        let leaves = (0..tree.n_leaves())
            .map(|l| leaf_view(&tree, &layout, &eval, l))
            .collect_view();
        let view_box = format!("0 0 {} {}", layout.width, layout.height);
        Some(view! {
            <svg id="tree-svg" viewBox=view_box preserveAspectRatio="xMidYMin meet">
                {edges}{nodes}{leaves}
            </svg>
        })
    };
    let detail = move || node_detail(state, urls);
    view! { <div class="tree-view">{diagram}{detail}</div> }
}

/// The edges, widths by the probability of reaching the child, the argmax path highlighted.
fn edges_view(
    layout: &TreeLayout,
    eval: &Evaluation,
    n: usize,
    on_path: &[usize],
) -> impl IntoView {
    (1..layout.points.len())
        .map(|c| {
            let p = TreeLayout::parent(c).unwrap_or(0);
            let (a, b) = (layout.points[p], layout.points[c]);
            let reach = f64::from(eval.reach[c]);
            let class = if on_path.contains(&c) {
                "edge argmax"
            } else {
                "edge"
            };
            let y1 = a.y + NODE_H / 2.0;
            let y2 = b.y - if c >= n { LEAF_R } else { NODE_H / 2.0 };
            let width = format!("{:.2}", 1.0 + 11.0 * reach);
            view! { <line class=class x1=a.x y1=y1 x2=b.x y2=y2 stroke-width=width /> }
        })
        .collect_view()
}

/// Internal node `i`: its thumbnail (a click on a 2-D routing map sets the input to that
/// point), the current input's marker on the map, and p(left).
fn node_view(
    state: AppState,
    layout: &TreeLayout,
    eval: &Evaluation,
    on_path: &[usize],
    i: usize,
    href: Option<String>,
    map_spec: Option<RoutingMapSpec>,
) -> impl IntoView {
    let pt = layout.points[i];
    let (x, y) = (pt.x - NODE_W / 2.0, pt.y - NODE_H / 2.0);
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
            <text class="node-label" x=pt.x y=label_y>{format!("node {i}")}</text>
            <text class="node-p" id=p_id x=pt.x y=p_y>{p_text}</text>
        </g>
    }
}

/// Leaf `l`: its reward coloured on the tree's reward range, its path probability, and for CRL
/// leaves the class distribution Q as small bars.
fn leaf_view(tree: &RewardTree, layout: &TreeLayout, eval: &Evaluation, l: usize) -> impl IntoView {
    let (lo, hi) = tree.reward_bounds();
    let mid = (lo + hi) / 2.0;
    let half = ((hi - lo) / 2.0).max(1e-6);
    let pt = layout.points[tree.n_nodes() + l];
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
fn node_detail(state: AppState, urls: Memo<Vec<Option<String>>>) -> Option<impl IntoView> {
    let i = state.selected.get()?;
    let url = urls.with(|u| u.get(i).cloned().flatten())?;
    let legend = state
        .thumbnails
        .with(|t| t.get(i).map(|t| t.legend.clone()))?;
    Some(view! {
        <div class="detail" id="node-detail">
            <div class="detail-head"><b>{format!("node {i}")}</b>
                <button on:click=move |_| state.selected.set(None)>"close"</button></div>
            <img src=url width="280" height="280" style="image-rendering: pixelated" />
            <div class="legend">{legend}</div>
        </div>
    })
}
