//! Synthetic traces of the current tree over the bundled sample states (the paper's Section
//! 3.4): for every internal node, the samples nearest p(left) = 1, .75, .5, .25, 0 among those
//! that reach it. Pure: computed once per tree and sample set, drawn by [`TracesView`].

use ddt_core::explain::TRACE_TARGETS;
use ddt_core::samples::SampleSet;
use ddt_core::RewardTree;
use leptos::prelude::*;
use ndarray::Array2;

use crate::state::AppState;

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

/// The trace strips of `tree` over `samples`; `None` when the samples do not fit its input.
pub fn trace_strips(tree: &RewardTree, samples: &SampleSet) -> Option<Vec<TraceStrip>> {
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
    let states = Array2::from_shape_vec((samples.samples.len(), len), flat).ok()?;
    let traces = tree.synthetic_traces(states.view()).ok()?;
    Some(
        traces
            .iter()
            .map(|t| TraceStrip {
                node: t.node,
                reaching: t.entries.len(),
                picks: t
                    .nearest(&TRACE_TARGETS)
                    .into_iter()
                    .map(|e| e.map(|e| (e.state, e.p_left)))
                    .collect(),
            })
            .collect(),
    )
}

/// Every node's trace strip, with the probability under each sample; click one to load it.
#[component]
pub fn TracesView() -> impl IntoView {
    let state = expect_context::<AppState>();
    let strips = Memo::new(move |_| {
        let tree = state.tree.get()?;
        let samples = state.samples.get()?;
        trace_strips(&tree.tree, &samples)
    });
    move || {
        let strips = strips.get()?;
        let samples = state.samples.get()?;
        let rows = strips
            .into_iter()
            .map(|s| {
                let cells = s
                    .picks
                    .iter()
                    .zip(TRACE_TARGETS)
                    .map(|(pick, target)| match *pick {
                        Some((i, p)) => {
                            let url = crate::images::sample_url(&samples, i);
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
            })
            .collect_view();
        Some(view! {
            <section class="traces"><h2>{format!("synthetic traces over the {} sample states (p(left) ≈ 1, .75, .5, .25, 0)", samples.samples.len())}</h2><div class="trace-grid">{rows}</div></section>
        })
    }
}
