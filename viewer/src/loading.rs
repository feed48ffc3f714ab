//! Getting tree files into the page: a URL (`?tree=`, default bundled), the file picker, drops.

use leptos::prelude::*;
use leptos::task::spawn_local;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::JsFuture;

use crate::state::AppState;
use crate::DEFAULT_TREE_URL;

fn js_error(e: wasm_bindgen::JsValue) -> String {
    e.as_string()
        .or_else(|| js_sys::JSON::stringify(&e).ok().and_then(|s| s.as_string()))
        .unwrap_or_else(|| "unknown JavaScript error".into())
}

/// Fetches a text file relative to the page.
pub async fn fetch_text(url: &str) -> Result<String, String> {
    let window = web_sys::window().ok_or("no window")?;
    let response = JsFuture::from(window.fetch_with_str(url))
        .await
        .map_err(js_error)?;
    let response: web_sys::Response = response.dyn_into().map_err(js_error)?;
    if !response.ok() {
        return Err(format!(
            "HTTP {} {}",
            response.status(),
            response.status_text()
        ));
    }
    let text = JsFuture::from(response.text().map_err(js_error)?)
        .await
        .map_err(js_error)?;
    text.as_string()
        .ok_or_else(|| "the response is not text".into())
}

/// The `tree` query parameter of the page URL, if any.
pub fn tree_param() -> Option<String> {
    let search = web_sys::window()?.location().search().ok()?;
    web_sys::UrlSearchParams::new_with_str(&search)
        .ok()?
        .get("tree")
}

/// Loads `?tree=URL`, or the bundled default tree.
pub fn load_initial_tree(state: AppState) {
    load_url(
        state,
        tree_param().unwrap_or_else(|| DEFAULT_TREE_URL.to_string()),
    );
}

/// Fetches and loads a tree; a failure shows the message and keeps the current tree.
pub fn load_url(state: AppState, url: String) {
    spawn_local(async move {
        match fetch_text(&url).await {
            Ok(text) => state.load_text(&url, &text),
            Err(e) => state.error.set(Some(format!("{url}: {e}"))),
        }
    });
}

fn load_file(state: AppState, file: web_sys::File) {
    let name = file.name();
    spawn_local(async move {
        match JsFuture::from(file.text()).await {
            Ok(text) => state.load_text(&name, &text.as_string().unwrap_or_default()),
            Err(e) => state.error.set(Some(format!("{name}: {}", js_error(e)))),
        }
    });
}

/// Handles the file picker's `change` event.
pub fn load_picked(state: AppState, ev: &web_sys::Event) {
    let input: web_sys::HtmlInputElement = event_target(ev);
    if let Some(file) = input.files().and_then(|f| f.get(0)) {
        load_file(state, file);
    }
    input.set_value("");
}

/// Handles a file dropped on the page.
pub fn load_dropped(state: AppState, ev: &web_sys::DragEvent) {
    if let Some(file) = ev
        .data_transfer()
        .and_then(|d| d.files())
        .and_then(|f| f.get(0))
    {
        load_file(state, file);
    }
}
