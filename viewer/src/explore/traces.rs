//! Synthetic traces of the current tree over the bundled sample states (the paper's Section
//! 3.4): for every internal node, the samples nearest p(left) = 1, .75, .5, .25, 0 among those
//! that reach it. Each node is traced along its own ancestors, once per tree and sample set,
//! in the background (a node per job, [`crate::background`]) and drawn by [`TracesView`]; a
//! deep tree shows only its argmax path's nodes and the selected node.

use ddt_core::explain::TRACE_TARGETS;
use ddt_core::samples::SampleSet;
use ddt_core::RewardTree;
use leptos::prelude::*;
use ndarray::Array2;

use std::sync::Arc;

use crate::background::{Lazy, Same};
use crate::state::{AppState, TreeGeneration};

/// One node's strip: per target probability, the sample picked and its p(left).
#[derive(Debug, Clone, PartialEq)]
pub struct TraceStrip {
    /// The internal node.
    pub node: usize,
    /// How many samples reach it.
    pub reaching: usize,
    /// Per target: (sample index, p(left)), or `None` when no sample reaches the node.
    pub picks: Vec<Option<(usize, f32)>>,
}

/// Trees with more internal nodes than this show the traces of the argmax path and the
/// selected node only, each computed when first shown.
pub const ALL_TRACES_UP_TO: usize = 31;

/// `samples` as states of `tree`'s input ([N, input_len]); `None` when they do not fit it.
pub fn sample_states(tree: &RewardTree, samples: &SampleSet) -> Option<Array2<f32>> {
    let ddt_core::format::InputSpec::Image {
        channels,
        height,
        width,
        value_range,
        ..
    } = tree.input()
    else {
        return None;
    };
    if (samples.channels, samples.height, samples.width) != (*channels, *height, *width) {
        return None;
    }
    let len = samples.state_len();
    let flat: Vec<f32> = (0..samples.samples.len())
        .flat_map(|i| {
            samples
                .state(i, value_range[0], value_range[1])
                .unwrap_or_else(|| vec![0.0; len])
        })
        .collect();
    Array2::from_shape_vec((samples.samples.len(), len), flat).ok()
}

fn strip(t: &ddt_core::explain::NodeTrace) -> TraceStrip {
    TraceStrip {
        node: t.node,
        reaching: t.entries.len(),
        picks: t
            .nearest(&TRACE_TARGETS)
            .into_iter()
            .map(|e| e.map(|e| (e.state, e.p_left)))
            .collect(),
    }
}

/// The trace strips of every internal node of `tree` over `samples` (each node traced along its
/// own ancestors, as the view computes them); `None` when the samples do not fit its input.
pub fn trace_strips(tree: &RewardTree, samples: &SampleSet) -> Option<Vec<TraceStrip>> {
    let states = sample_states(tree, samples)?;
    let nodes: Vec<usize> = (0..tree.n_nodes()).collect();
    Some(trace_strips_of(tree, &states, &nodes))
}

/// The strips of `nodes` alone (each along its ancestors only: what a deep tree shows).
pub fn trace_strips_of(
    tree: &RewardTree,
    states: &Array2<f32>,
    nodes: &[usize],
) -> Vec<TraceStrip> {
    nodes
        .iter()
        .filter_map(|&i| tree.synthetic_trace(i, states.view()).ok())
        .map(|t| strip(&t))
        .collect()
}

/// Sample pictures (data URLs) by sample index, for one sample set.
type Pictures = StoredValue<(usize, std::collections::HashMap<usize, Option<String>>)>;

/// What traces are computed for: a tree and a sample set.
type TraceGeneration = (TreeGeneration, Same<SampleSet>);

/// Strips by node, made in the background (a node per job) for each tree and sample set.
type Strips = Lazy<TraceGeneration, usize, Option<TraceStrip>>;

fn keeps_traces(old: &TraceGeneration, new: &TraceGeneration) -> bool {
    TreeGeneration::keeps(&old.0, &new.0) && old.1 == new.1
}

/// The nodes whose strips are shown: all of them up to [`ALL_TRACES_UP_TO`], else the argmax
/// path's and the selected one (a memo of its own, so a stroke that keeps the path redraws no
/// trace).
fn shown_nodes(state: AppState) -> Memo<Option<Vec<usize>>> {
    Memo::new(move |_| {
        let (depth, n) = state
            .tree
            .with(|t| t.as_ref().map(|t| (t.tree.depth(), t.tree.n_nodes())))?;
        if n <= ALL_TRACES_UP_TO {
            return Some((0..n).collect());
        }
        let leaf = state
            .evaluation
            .with(|e| e.as_ref()?.as_ref().ok().map(|e| e.argmax_leaf))?;
        let mut nodes = ddt_core::explain::layout::TreeLayout::path_to_leaf(depth, leaf);
        nodes.retain(|&s| s < n);
        if let Some(i) = state.selected.get().filter(|i| !nodes.contains(i)) {
            nodes.push(i);
        }
        Some(nodes)
    })
}

/// The shown nodes' strips that exist so far (the rest are being made).
fn current_strips(state: AppState, strips: Strips) -> Memo<Option<Vec<TraceStrip>>> {
    let states = Memo::new(move |_| {
        let tree = state.tree.get()?;
        let samples = state.samples.get()?;
        let states = sample_states(&tree.tree, &samples)?;
        Some((tree.generation(), Same(samples), Same(Arc::new(states))))
    });
    let nodes = shown_nodes(state);
    Memo::new(move |_| {
        let (tree, samples, states) = states.get()?;
        let g = (tree, samples);
        let shown = nodes.get()?;
        Some(
            shown
                .into_iter()
                .filter_map(|i| {
                    let (t, x) = (g.0.tree.0.clone(), states.0.clone());
                    let job = move || trace_strips_of(&t, &x, &[i]).pop();
                    strips.fresh(&g, i, job).or_else(|| strips.previous(&i))?
                })
                .collect(),
        )
    })
}

/// One node's strip: its samples (click one to load it) and their p(left).
fn trace_row(
    state: AppState,
    samples: &std::sync::Arc<SampleSet>,
    pictures: Pictures,
    s: TraceStrip,
) -> impl IntoView {
    let cells = s
        .picks
        .iter()
        .zip(TRACE_TARGETS)
        .map(|(pick, target)| match *pick {
            Some((i, p)) => {
                let key = std::sync::Arc::as_ptr(samples) as usize;
                let url = pictures.try_update_value(|(k, urls)| {
                    if *k != key {
                        (*k, *urls) = (key, Default::default());
                    }
                    urls.entry(i).or_insert_with(|| crate::images::sample_url(samples, i)).clone()
                }).flatten();
                let label = samples.samples[i].label.clone();
                // Frame stacks: all frames, side by side, half size.
                let (w, h) = if samples.channels == 1 { (56, 56) } else {
                    (samples.channels * (samples.width + 4) / 2, samples.height / 2)
                };
                view! {
                    <figure class="trace-cell" title=format!("sample {i} ({label}), nearest p = {target}")
                        on:click=move |_| state.load_sample(i)>
                        <img src=url width=w height=h />
                        <figcaption>{format!("p {p:.2}")}</figcaption>
                    </figure>
                }
                .into_any()
            }
            None => view! { <figure class="trace-cell empty"><figcaption>"—"</figcaption></figure> }.into_any(),
        })
        .collect_view();
    view! {
        <div class="trace-row" id=format!("trace-node-{}", s.node)>
            <div class="trace-head">{format!("node {}", s.node)}<span>{format!("{} reach", s.reaching)}</span></div>
            {cells}
        </div>
    }
}

/// Every node's trace strip (a deep tree's path and selected node), with the probability under
/// each sample; click one to load it.
#[component]
pub fn TracesView() -> impl IntoView {
    let state = expect_context::<AppState>();
    let strips = current_strips(state, Strips::new(keeps_traces));
    // Sample pictures by sample, once per sample set (trace rows are redrawn as the path moves).
    let pictures: Pictures = StoredValue::new((0, Default::default()));
    move || {
        let strips = strips.get().filter(|s| !s.is_empty())?;
        let samples = state.samples.get()?;
        let rows = strips
            .into_iter()
            .map(|s| trace_row(state, &samples, pictures, s))
            .collect_view();
        Some(view! {
            <section class="traces"><h2>{format!("synthetic traces over the {} sample states (p(left) ≈ 1, .75, .5, .25, 0)", samples.samples.len())}</h2><div class="trace-grid">{rows}</div></section>
        })
    }
}
