//! Editing the input: sliders (and presets) for feature vectors, a draw pad for images.

use leptos::prelude::*;
use wasm_bindgen::{Clamped, JsCast};

use ddt_core::format::InputSpec;

use crate::explore::brush::{stroke, Brush};
use crate::state::AppState;

/// CartPole presets over (cart position, pole angle in radians).
pub const CARTPOLE_PRESETS: [(&str, [f32; 2]); 3] = [
    ("upright", [0.0, 0.0]),
    ("falling", [0.0, 0.35]),
    ("off the track", [3.2, 0.0]),
];

/// The input editor for the current tree.
#[component]
pub fn InputPanel() -> impl IntoView {
    let state = expect_context::<AppState>();
    move || {
        let loaded = state.tree.get()?;
        Some(match loaded.tree.input().clone() {
            InputSpec::Features { names, display_ranges } => {
                let is_cartpole = names == ["cart_position", "pole_angle"];
                let sliders = names
                    .iter()
                    .enumerate()
                    .map(|(j, name)| {
                        let [lo, hi] = display_ranges.as_ref().map(|r| r[j]).unwrap_or([-1.0, 1.0]);
                        let value = move || state.input.with(|v| v.get(j).copied().unwrap_or(0.0));
                        let id = format!("feature-{j}");
                        view! {
                            <label class="slider">
                                <span>{name.clone()}</span>
                                <input type="range" id=id min=lo max=hi step="any"
                                    prop:value=move || value().to_string()
                                    on:input=move |ev| {
                                        if let Ok(v) = event_target_value(&ev).parse::<f32>() {
                                            state.input.update(|x| if let Some(s) = x.get_mut(j) { *s = v });
                                        }
                                    } />
                                <span class="num">{move || format!("{:+.3}", value())}</span>
                            </label>
                        }
                    })
                    .collect_view();
                let presets = is_cartpole.then(|| {
                    CARTPOLE_PRESETS
                        .iter()
                        .map(|(name, v)| {
                            let v = *v;
                            view! { <button on:click=move |_| state.input.set(v.to_vec())>{*name}</button> }
                        })
                        .collect_view()
                });
                let probe = is_cartpole.then_some(move || {
                    let x = f64::from(state.input.with(|v| v.first().copied().unwrap_or(0.0)));
                    let probes = state
                        .tree
                        .with(|t| t.as_ref().and_then(|t| crate::explore::edge_probe::cartpole_probes(&t.tree, x)))?;
                    let lines = probes.iter().map(|p| view! { <li>{p.line()}</li> }).collect_view();
                    Some(view! {
                        <div class="probe" id="edge-probe">
                            <h3>"preferred pole angle"</h3>
                            <ul>{lines}</ul>
                            <p class="hint">"The argmax of the soft reward over ±12° at the track's edges and at the current cart position. Holding the pole tilted means accelerating towards the tilt, so at an edge this says, before any RL, whether a policy trained on this reward is pulled back onto the track or pushed off it."</p>
                        </div>
                    })
                });
                view! { <div class="features"><h2>"input"</h2>{sliders}<div class="presets">{presets}</div>{probe}</div> }.into_any()
            }
            InputSpec::Image { channels: 1, height, width, value_range, .. } => {
                view! { <DrawPad width=width height=height white=value_range[1] /> }.into_any()
            }
            InputSpec::Image { channels, height, width, .. } => view! {
                <div class="features"><h2>"input"</h2>
                    <p>{format!("This tree reads {channels}x{height}x{width} frame stacks (the draw pad edits single-channel images): pick a recorded stack or load your own below. It starts on a black stack.")}</p></div>
            }
            .into_any(),
        })
    }
}

/// A draw pad for a single-channel image: mouse, touch and pen through pointer events.
#[component]
pub fn DrawPad(
    /// Image width in pixels.
    width: usize,
    /// Image height in pixels.
    height: usize,
    /// The value of a fully painted pixel.
    white: f32,
) -> impl IntoView {
    let state = expect_context::<AppState>();
    let canvas = NodeRef::<leptos::html::Canvas>::new();
    let radius = RwSignal::new(1.4f32);
    let erase = RwSignal::new(false);
    let last = RwSignal::new(None::<(f32, f32)>);
    // Redraw the canvas whenever the input changes.
    Effect::new(move |_| {
        let img = state.input.get();
        let Some(c) = canvas.get() else { return };
        let Some(ctx) = c
            .get_context("2d")
            .ok()
            .flatten()
            .and_then(|c| c.dyn_into::<web_sys::CanvasRenderingContext2d>().ok())
        else {
            return;
        };
        let rgba: Vec<u8> = img
            .iter()
            .flat_map(|v| {
                let g = (v / white * 255.0).clamp(0.0, 255.0) as u8;
                [g, g, g, 255]
            })
            .collect();
        if rgba.len() == width * height * 4 {
            if let Ok(data) = web_sys::ImageData::new_with_u8_clamped_array_and_sh(
                Clamped(&rgba),
                width as u32,
                height as u32,
            ) {
                let _ = ctx.put_image_data(&data, 0.0, 0.0);
            }
        }
    });
    let to_pixels = move |ev: &web_sys::PointerEvent| {
        let c = canvas.get()?;
        let rect = c.get_bounding_client_rect();
        let x = (f64::from(ev.client_x()) - rect.left()) / rect.width() * width as f64;
        let y = (f64::from(ev.client_y()) - rect.top()) / rect.height() * height as f64;
        Some((x as f32, y as f32))
    };
    let paint = move |ev: web_sys::PointerEvent| {
        let Some(p) = to_pixels(&ev) else { return };
        let from = last.get_untracked().unwrap_or(p);
        let brush = Brush {
            radius: radius.get_untracked(),
            erase: erase.get_untracked(),
        };
        state.input.update(|img| {
            // Brush intensities are in [0, 1]; scale to the tree's white value.
            let mut unit: Vec<f32> = img.iter().map(|v| v / white).collect();
            if stroke(&mut unit, width, height, from, p, brush) {
                for (d, u) in img.iter_mut().zip(unit) {
                    *d = u * white;
                }
            }
        });
        last.set(Some(p));
    };
    view! {
        <div class="drawpad"><h2>"draw"</h2>
            <canvas id="draw-pad" node_ref=canvas width=width height=height
                on:pointerdown=move |ev| { last.set(None); if let Some(t) = ev.target().and_then(|t| t.dyn_into::<web_sys::Element>().ok()) { let _ = t.set_pointer_capture(ev.pointer_id()); } paint(ev) }
                on:pointermove=move |ev| if ev.buttons() & 1 == 1 { paint(ev) }
                on:pointerup=move |_| last.set(None) />
            <div class="tools">
                <label>"brush " <input type="range" min="0.5" max="3" step="0.1" prop:value=move || radius.get().to_string()
                    on:input=move |ev| if let Ok(v) = event_target_value(&ev).parse() { radius.set(v) } /></label>
                <label><input type="checkbox" prop:checked=move || erase.get() on:change=move |ev| erase.set(event_target_checked(&ev)) />" eraser"</label>
                <button id="clear-pad" on:click=move |_| state.input.update(|img| img.iter_mut().for_each(|v| *v = 0.0))>"clear"</button>
            </div>
            <SampleDigits width=width height=height />
        </div>
    }
}

/// Buttons that load the bundled sample digits (each click on a digit takes its next sample).
#[component]
fn SampleDigits(width: usize, height: usize) -> impl IntoView {
    let state = expect_context::<AppState>();
    let next = StoredValue::new([0usize; 10]);
    move || {
        let samples = state.samples.get()?;
        if (samples.channels, samples.height, samples.width) != (1, height, width) {
            return None;
        }
        let buttons = (0..10)
            .map(|d| {
                let label = d.to_string();
                let of_digit: Vec<usize> = samples
                    .samples
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| s.label == label)
                    .map(|(i, _)| i)
                    .collect();
                let count = of_digit.len();
                view! {
                    <button id=format!("sample-{d}") disabled=count == 0 title=format!("{count} held-out MNIST digits")
                        on:click=move |_| {
                            let k = next.with_value(|n| n[d]);
                            if let Some(&i) = of_digit.get(k % count.max(1)) { state.load_sample(i); }
                            next.update_value(|n| n[d] = k + 1);
                        }>{label}</button>
                }
            })
            .collect_view();
        Some(view! { <div class="samples"><span>"sample digits"</span>{buttons}</div> })
    }
}
