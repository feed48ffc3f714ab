//! # ddt-viewer: the explorer
//!
//! A leptos CSR app that runs a reward tree live, in the browser, on `ddt-core` compiled to wasm
//! (the same code as the command line). Load a tree (bundled example, `?tree=URL`, file picker
//! or drag and drop), set the input (sliders for feature vectors, a draw pad for images), and
//! watch every node's routing probability, the path, the chosen leaf and the soft and argmax
//! rewards change.
//!
//! Rooms by feature, as the data flows: [`load`] gets trees in (bundled examples, `?tree=URL`,
//! the file picker, drag and drop; large files read by a worker) and keeps the URL hash in step;
//! [`explore`] draws the tree live and edits the input it runs on; [`label`] is the label tab,
//! where a person labels a pool's pairs and a tree learns from the answers. Shared by them:
//! [`state`] (the explorer's signals), [`background`] (work made in pieces between frames, so a
//! tree that changes every quarter second never blocks the page), [`images`] (thumbnails and
//! frame stacks as pictures) and [`tree_wire`] (a tree as it crosses from a worker). Pure logic
//! is tested natively (the colour scales, thumbnails and tree layout live in
//! `ddt_core::explain`, shared with the CLI's figures); `main.rs` only mounts [`App`].

pub mod background;
pub mod bundled;
pub mod explore;
pub mod images;
pub mod label;
pub mod load;
pub mod loop_rounds;
pub mod state;
pub mod tree_wire;

use leptos::prelude::*;

use crate::state::AppState;

/// The whole explorer.
#[component]
pub fn App() -> impl IntoView {
    let state = AppState::new();
    provide_context(state);
    let labels = label::state::LabelState::new();
    provide_context(labels);
    let loops = explore::loop_panel::LoopRounds::new();
    provide_context(loops);
    load::loading::load_initial_tree(state);
    if let Some(url) = load::loading::query_param("loop") {
        explore::loop_panel::open(state, loops, url);
    }
    if let Some(url) = load::loading::query_param("label") {
        labels.active.set(true);
        crate::label::actions::open_url(labels, state, url);
    } else if let Some(invite) = load::loading::query_param("invite") {
        labels.active.set(true);
        crate::label::service_batches::start(labels, state, invite);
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
            on:drop=move |ev: web_sys::DragEvent| { ev.prevent_default(); load::loading::load_dropped(state, &ev); }>
            <header>
                <h1>"ddt explorer"</h1>
                <nav class="tabs">
                    <button id="tab-explore" class:active=move || !labels.active.get() on:click=move |_| labels.active.set(false)>"explore"</button>
                    <button id="tab-label" class:active=move || labels.active.get() on:click=move |_| labels.active.set(true)>"label"</button>
                </nav>
                <span class="tree-name" id="tree-name">{move || state.tree.get().map(|t| t.name.clone()).unwrap_or_else(|| "no tree loaded".into())}</span>
                <select id="bundled-trees" on:change=move |ev| {
                    let url = event_target_value(&ev);
                    if !url.is_empty() { load::loading::load_url(state, url); }
                }>
                    <option value="">"example trees…"</option>
                    {bundled::BUNDLED_TREES.iter().map(|(name, url)| view! { <option value=*url>{*name}</option> }).collect_view()}
                </select>
                <label class="button">"open tree file…"
                    <input type="file" id="tree-file" accept=".json,application/json"
                        on:change=move |ev| load::loading::load_picked(state, &ev) />
                </label>
            </header>
            {move || state.error.get().map(|e| view! { <div class="error" id="load-error">{e}</div> })}
            {move || state.loading.get().map(|m| view! { <div class="loading" id="loading">{m}</div> })}
            {move || labels.active.get().then(|| view! { <label::view::LabelView /> })}
            <explore::loop_panel::LoopPanel />
            <section class="summary">{rewards}</section>
            <div class="panels">
                <section class="input"><explore::input_panel::InputPanel /><explore::atari::AtariPanel /></section>
                <section class="tree"><explore::tree_view::TreeView /></section>
            </div>
            <explore::traces::TracesView />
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
