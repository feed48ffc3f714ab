//! The Atari panel: for trees that read 4x84x84 stacks, the current stack's four frames, the
//! bundled sample stacks of the tree's game (`www/samples/<environment>.json`) and a loader for
//! your own; for any other tree it is shown disabled with the reason.

use ddt_core::format::InputSpec;
use ddt_core::RewardTree;
use leptos::prelude::*;

use crate::images::{data_url, frames_picture};
use crate::state::AppState;

/// Channels, height and width of an Atari frame stack (frame skip 4, 84x84 grayscale).
pub const STACK_SHAPE: (usize, usize, usize) = (4, 84, 84);

/// Whether the current tree can take a frame stack; the reason when it cannot.
pub fn atari_status(input: Option<&InputSpec>) -> Result<(), String> {
    match input {
        Some(InputSpec::Image {
            channels, height, width, ..
        }) if (*channels, *height, *width) == STACK_SHAPE => Ok(()),
        Some(InputSpec::Image {
            channels, height, width, ..
        }) => Err(format!(
            "This tree reads {channels}x{height}x{width} images, not 4x84x84 Atari frame stacks: pick a Breakout or BeamRider tree."
        )),
        Some(InputSpec::Features { .. }) => Err(
            "This tree reads feature vectors, not 4x84x84 Atari frame stacks: pick a Breakout or BeamRider tree.".into(),
        ),
        None => Err("No tree is loaded.".into()),
    }
}

/// The sample file for `tree`: `samples/<environment>.json` for frame-stack trees whose
/// metadata names an environment (lower-case letters, digits and dashes only), else the MNIST
/// digits.
pub fn samples_url_for(tree: &RewardTree) -> String {
    if atari_status(Some(tree.input())).is_ok() {
        if let Some(env) = tree
            .spec()
            .metadata
            .get("environment")
            .and_then(|v| v.as_str())
        {
            let safe = !env.is_empty()
                && env
                    .bytes()
                    .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-');
            if safe {
                return format!("samples/{env}.json");
            }
        }
    }
    crate::bundled::SAMPLES_URL.to_string()
}

/// Parses a frame stack file: a JSON array of 4 * 84 * 84 numbers in the tree's value range.
pub fn parse_stack(name: &str, text: &str) -> Result<Vec<f32>, String> {
    let n = STACK_SHAPE.0 * STACK_SHAPE.1 * STACK_SHAPE.2;
    if text.len() > 8 << 20 {
        return Err(format!(
            "{name}: expected at most 8 MiB, found {} bytes",
            text.len()
        ));
    }
    let values: Vec<f32> = serde_json::from_str(text)
        .map_err(|e| format!("{name}: expected a JSON array of {n} numbers: {e}"))?;
    if values.len() != n {
        return Err(format!(
            "{name}: expected {n} values (4x84x84), found {}",
            values.len()
        ));
    }
    Ok(values)
}

/// The panel.
#[component]
pub fn AtariPanel() -> impl IntoView {
    let state = expect_context::<AppState>();
    let status = move || {
        state
            .tree
            .with(|t| atari_status(t.as_ref().map(|t| t.tree.input())))
    };
    let on_pick = move |ev: web_sys::Event| {
        let input: web_sys::HtmlInputElement = event_target(&ev);
        if let Some(file) = input.files().and_then(|f| f.get(0)) {
            let name = file.name();
            leptos::task::spawn_local(async move {
                let text = wasm_bindgen_futures::JsFuture::from(file.text())
                    .await
                    .ok()
                    .and_then(|t| t.as_string())
                    .unwrap_or_default();
                match parse_stack(&name, &text) {
                    Ok(v) => state.input.set(v),
                    Err(e) => state.error.set(Some(e)),
                }
            });
        }
        input.set_value("");
    };
    let frames = move || {
        status().ok()?;
        let t = state.tree.get()?;
        let InputSpec::Image { value_range, .. } = t.tree.input() else {
            return None;
        };
        let picture = state
            .input
            .with(|x| frames_picture(x, STACK_SHAPE, *value_range, 4));
        let url = data_url(&picture)?;
        Some(view! {
            <figure class="frames" id="atari-frames">
                <img src=url width=picture.width height=picture.height alt="the four frames of the current stack, oldest first" />
                <figcaption>"frames t-3, t-2, t-1, t (the tree reads all four)"</figcaption>
            </figure>
        })
    };
    let sample_buttons = move || {
        status().ok()?;
        let samples = state.samples.get()?;
        if (samples.channels, samples.height, samples.width) != STACK_SHAPE {
            return None;
        }
        let buttons = samples
            .samples
            .iter()
            .enumerate()
            .map(|(i, s)| {
                view! {
                    <button id=format!("stack-{i}") title=s.label.clone() on:click=move |_| state.load_sample(i)>
                        {s.label.split(',').next().unwrap_or_default().to_string()}
                    </button>
                }
            })
            .collect_view();
        Some(view! {
            <div class="samples" id="atari-samples"><span title=samples.source.clone()>"recorded stacks, by their demo's true return"</span>{buttons}</div>
        })
    };
    view! {
        <section class="atari" id="atari-panel">
            <h2>"Atari frame stack"</h2>
            {frames}
            {sample_buttons}
            {move || match status() {
                Ok(()) => view! {
                    <label class="button">"load a 4x84x84 stack (.json)…"
                        <input type="file" id="atari-file" accept=".json" on:change=on_pick /></label>
                }.into_any(),
                Err(reason) => view! {
                    <label class="button disabled">"load a 4x84x84 stack (.json)…"
                        <input type="file" id="atari-file" disabled=true /></label>
                    <p class="reason" id="atari-reason">{reason}</p>
                }.into_any(),
            }}
        </section>
    }
}
