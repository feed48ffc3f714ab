//! # ddt-viewer: the explorer
//!
//! A leptos CSR app that runs a reward tree live, in the browser, on `ddt-core` compiled to wasm
//! (the same code as the command line). Load a tree (bundled example, `?tree=URL`, file picker
//! or drag and drop), set the input (sliders for feature vectors, a draw pad for images), and
//! watch every node's routing probability, the path, the chosen leaf and the soft and argmax
//! rewards change.
//!
//! Layout: [`state`] holds the signals; [`loading`] gets trees in and keeps the URL hash
//! ([`url_state`]) in step; [`tree_view`] draws the SVG tree, as much of it as [`navigation`]
//! says (focus mode, collapsed subtrees, zoom and pan); [`input_panel`] and [`atari`] edit
//! the input; [`traces`] shows each node's synthetic trace over the sample states; thumbnails,
//! traces and the label tab's snippet rewards are made in pieces between frames
//! ([`background`]), so a tree that changes every quarter second never blocks the page; pure logic
//! ([`brush`], [`evaluation`], [`url_state`], [`traces::trace_strips`]; the colour scales, thumbnails and tree layout
//! live in `ddt_core::explain`, shared with the CLI's figures) is tested natively. `main.rs` only mounts [`App`].
//!
//! The label tab ([`label_view`], `?label=URL`): a person labels a pool's pairs
//! ([`label_session`], [`snippet_view`], [`cartpole_drawing`]), the session persists
//! ([`label_storage`]), and a tree learns from the answers in a Web Worker ([`label_worker`];
//! in slices between frames where none starts) ([`label_training`], on ddt-learn, the code
//! `ddt-train` trains with; [`label_actions`]).

pub mod atari;
pub mod background;
pub mod brush;
pub mod cartpole_drawing;
pub mod early_tree;
pub mod edge_probe;
pub mod evaluation;
pub mod fetching;
pub mod images;
pub mod input_panel;
pub mod label_actions;
pub mod label_session;
pub mod label_state;
pub mod label_storage;
pub mod label_training;
pub mod label_view;
pub mod label_worker;
pub mod loading;
pub mod navigation;
pub mod snippet_view;
pub mod state;
pub mod traces;
pub mod tree_camera;
pub mod tree_view;
pub mod tree_worker;
pub mod url_state;

use leptos::prelude::*;

use crate::state::AppState;

/// The tree bundled with the page and loaded when no `?tree=` is given.
pub const DEFAULT_TREE_URL: &str = "trees/default.json";

/// Sample MNIST digits bundled with the page (`ddt-train data samples`).
pub const SAMPLES_URL: &str = "samples/mnist-digits.json";

/// The example trees bundled under `www/trees/` (trained by `scripts/bundle-trees.sh`, the Atari
/// ones on real emulator recordings by `scripts/bundle-atari.sh`, the T-REX CNN's distilled
/// tree by `scripts/distill-atari.sh`).
pub const BUNDLED_TREES: [(&str, &str); 10] = [
    ("MNIST 0-3 (depth 2, IL)", "trees/mnist-0-3.json"),
    ("MNIST 0-9 (depth 4, IL)", "trees/mnist-0-9.json"),
    ("MNIST 0/1 (depth 1, IL)", "trees/mnist-0-1.json"),
    (
        "CartPole (depth 2, CRL; data seed 0: leans inwards at the edge)",
        "trees/cartpole.json",
    ),
    (
        "CartPole (data seed 1: leans outwards at the edge)",
        "trees/cartpole-data1.json",
    ),
    (
        "Breakout (depth 2, conv nodes, penalty)",
        "trees/atari-breakout.json",
    ),
    (
        "Breakout (no penalty)",
        "trees/atari-breakout-nopenalty.json",
    ),
    (
        "Breakout (distilled from the T-REX CNN)",
        "trees/atari-breakout-trex.json",
    ),
    (
        "BeamRider (depth 2, conv nodes, penalty)",
        "trees/atari-beamrider.json",
    ),
    (
        "BeamRider (no penalty)",
        "trees/atari-beamrider-nopenalty.json",
    ),
];

/// The whole explorer.
#[component]
pub fn App() -> impl IntoView {
    let state = AppState::new();
    provide_context(state);
    let labels = label_state::LabelState::new();
    provide_context(labels);
    loading::load_initial_tree(state);
    if let Some(url) = loading::query_param("label") {
        labels.active.set(true);
        label_actions::open_url(labels, state, url);
    }

    let rewards = move || {
        state.evaluation.get().map(|e| match e {
            Ok(e) => view! {
                <div class="rewards">
                    <div class="reward"><span class="label">"soft reward"</span>
                        <span class="value" id="soft-reward">{format!("{:.4}", e.soft_reward)}</span></div>
                    <div class="reward"><span class="label">"argmax reward"</span>
                        <span class="value" id="argmax-reward">{format!("{:.4}", e.argmax_reward)}</span>
                        <span class="sub">{format!("leaf {}", e.argmax_leaf)}</span></div>
                </div>
            }
            .into_any(),
            Err(msg) => view! { <div class="error">{msg}</div> }.into_any(),
        })
    };

    view! {
        <main id="ddt-app"
            on:dragover=move |ev: web_sys::DragEvent| ev.prevent_default()
            on:drop=move |ev: web_sys::DragEvent| { ev.prevent_default(); loading::load_dropped(state, &ev); }>
            <header>
                <h1>"ddt explorer"</h1>
                <nav class="tabs">
                    <button id="tab-explore" class:active=move || !labels.active.get() on:click=move |_| labels.active.set(false)>"explore"</button>
                    <button id="tab-label" class:active=move || labels.active.get() on:click=move |_| labels.active.set(true)>"label"</button>
                </nav>
                <span class="tree-name" id="tree-name">{move || state.tree.get().map(|t| t.name.clone()).unwrap_or_else(|| "no tree loaded".into())}</span>
                <select id="bundled-trees" on:change=move |ev| {
                    let url = event_target_value(&ev);
                    if !url.is_empty() { loading::load_url(state, url); }
                }>
                    <option value="">"example trees…"</option>
                    {BUNDLED_TREES.iter().map(|(name, url)| view! { <option value=*url>{*name}</option> }).collect_view()}
                </select>
                <label class="button">"open tree file…"
                    <input type="file" id="tree-file" accept=".json,application/json"
                        on:change=move |ev| loading::load_picked(state, &ev) />
                </label>
            </header>
            {move || state.error.get().map(|e| view! { <div class="error" id="load-error">{e}</div> })}
            {move || state.loading.get().map(|m| view! { <div class="loading" id="loading">{m}</div> })}
            {move || labels.active.get().then(|| view! { <label_view::LabelView /> })}
            <section class="summary">{rewards}</section>
            <div class="panels">
                <section class="input"><input_panel::InputPanel /><atari::AtariPanel /></section>
                <section class="tree"><tree_view::TreeView /></section>
            </div>
            <traces::TracesView />
            <footer><TextTree /></footer>
        </main>
    }
}

/// Trees with more internal nodes than this show their text form only on request.
pub const TEXT_TREE_UP_TO: usize = 31;

/// The tree as text (`ddt-train inspect`'s rendering): shown for small trees; for deep ones
/// (thousands of lines) made only when its section is opened.
#[component]
fn TextTree() -> impl IntoView {
    let state = expect_context::<AppState>();
    let open = RwSignal::new(false);
    move || {
        let t = state.tree.get()?;
        let n = t.tree.n_nodes();
        if n <= TEXT_TREE_UP_TO {
            return Some(view! { <pre class="text-tree">{t.tree.render_text()}</pre> }.into_any());
        }
        let text = move || {
            open.get()
                .then(|| view! { <pre class="text-tree">{t.tree.render_text()}</pre> })
        };
        Some(
            view! {
                <details class="text-tree-deep" on:toggle=move |ev| {
                    let el: web_sys::HtmlDetailsElement = event_target(&ev);
                    open.set(el.open());
                }>
                    <summary>{format!("the tree as text ({n} nodes)")}</summary>
                    {text}
                </details>
            }
            .into_any(),
        )
    }
}
