//! Zoom and pan of the tree panel: the wheel zooms about the cursor, a drag pans, two pointers
//! pinch, and the keyboard (+ / - zoom, arrows pan, 0 or f fits) when the panel has focus. The
//! maths is [`crate::state::navigation::Camera`]'s; this file only turns events into its calls.

use leptos::prelude::*;
use wasm_bindgen::JsCast;

use crate::state::navigation::Camera;
use crate::state::AppState;

/// The pointers down on the panel: (id, x, y) in client pixels.
pub type Pointers = StoredValue<Vec<(i32, f64, f64)>>;

/// The panel element's client rectangle (left, top, width, height), from an event on it.
fn panel_rect(ev: &web_sys::Event) -> Option<(f64, f64, f64, f64)> {
    let el: web_sys::Element = ev.current_target()?.dyn_into().ok()?;
    let r = el.get_bounding_client_rect();
    (r.width() > 0.0 && r.height() > 0.0).then(|| (r.left(), r.top(), r.width(), r.height()))
}

/// Wheel: zoom about the cursor (one notch of 100 pixels = x1.25).
pub fn on_wheel(state: AppState, ev: web_sys::WheelEvent) {
    let Some((left, top, w, h)) = panel_rect(&ev) else {
        return;
    };
    ev.prevent_default();
    let factor = 1.25f64.powf(-ev.delta_y() / 100.0);
    let at = (
        (f64::from(ev.client_x()) - left) / w,
        (f64::from(ev.client_y()) - top) / h,
    );
    state.camera.update(|c| *c = c.zoomed(factor, at));
}

/// A pointer goes down: remembered for dragging and pinching.
pub fn on_pointer_down(pointers: Pointers, ev: web_sys::PointerEvent) {
    pointers.update_value(|p| {
        p.retain(|(id, _, _)| *id != ev.pointer_id());
        p.push((
            ev.pointer_id(),
            f64::from(ev.client_x()),
            f64::from(ev.client_y()),
        ));
    });
}

/// A pointer moves: one pointer pans, two pinch-zoom about their midpoint.
pub fn on_pointer_move(state: AppState, pointers: Pointers, ev: web_sys::PointerEvent) {
    let Some((left, top, w, h)) = panel_rect(&ev) else {
        return;
    };
    let (id, x, y) = (
        ev.pointer_id(),
        f64::from(ev.client_x()),
        f64::from(ev.client_y()),
    );
    let before = pointers.get_value();
    let Some(k) = before.iter().position(|p| p.0 == id) else {
        return;
    };
    let (_, x0, y0) = before[k];
    pointers.update_value(|p| p[k] = (id, x, y));
    match before.len() {
        1 => state
            .camera
            .update(|c| *c = c.panned(((x - x0) / w, (y - y0) / h))),
        2 => {
            let (_, ox, oy) = before[1 - k];
            let d0 = ((x0 - ox).powi(2) + (y0 - oy).powi(2)).sqrt();
            let d1 = ((x - ox).powi(2) + (y - oy).powi(2)).sqrt();
            if d0 > 1.0 {
                let at = (((x + ox) / 2.0 - left) / w, ((y + oy) / 2.0 - top) / h);
                state.camera.update(|c| *c = c.zoomed(d1 / d0, at));
            }
        }
        _ => {}
    }
}

/// A pointer goes up or is cancelled.
pub fn on_pointer_up(pointers: Pointers, ev: web_sys::PointerEvent) {
    pointers.update_value(|p| p.retain(|(id, _, _)| *id != ev.pointer_id()));
}

/// Keys on the focused panel: + / - zoom about the centre, arrows pan a tenth, 0 or f fits.
pub fn on_key(state: AppState, ev: web_sys::KeyboardEvent) {
    let step = 0.1;
    let change: Option<Box<dyn Fn(Camera) -> Camera>> = match ev.key().as_str() {
        "+" | "=" => Some(Box::new(|c: Camera| c.zoomed(1.25, (0.5, 0.5)))),
        "-" | "_" => Some(Box::new(|c: Camera| c.zoomed(0.8, (0.5, 0.5)))),
        "ArrowLeft" => Some(Box::new(move |c: Camera| c.panned((step, 0.0)))),
        "ArrowRight" => Some(Box::new(move |c: Camera| c.panned((-step, 0.0)))),
        "ArrowUp" => Some(Box::new(move |c: Camera| c.panned((0.0, step)))),
        "ArrowDown" => Some(Box::new(move |c: Camera| c.panned((0.0, -step)))),
        "0" | "f" => Some(Box::new(|_| Camera::FIT)),
        _ => None,
    };
    if let Some(f) = change {
        ev.prevent_default();
        state.camera.update(|c| *c = f(*c));
    }
}
