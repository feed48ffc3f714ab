//! Getting tree files into the page: the URL hash (`#tree=...`, a shared view), `?tree=`, the
//! bundled default, the file picker and drops; the bundled sample digits; and keeping the hash
//! in step with the view.

use leptos::prelude::*;
use leptos::task::spawn_local;
use wasm_bindgen_futures::JsFuture;

use crate::bundled::{DEFAULT_TREE_URL, SAMPLES_URL};
use crate::load::early_tree::EarlyTree;
use crate::load::fetching::{js_error, ok_response};
use crate::load::tree_worker::{check_tree_size, text_of, TreeWorker, WORKER_FROM_BYTES};
use crate::state::url_state::ViewState;
use crate::state::AppState;

/// Fetches a text file relative to the page.
pub async fn fetch_text(url: &str) -> Result<String, String> {
    fetch_js_text(url)
        .await?
        .as_string()
        .ok_or_else(|| "the response is not text".into())
}

/// The response to a GET of `url` (relative to the page), or why there is none (an HTTP
/// status that is not OK included).
async fn fetch_ok(url: &str) -> Result<web_sys::Response, String> {
    let window = web_sys::window().ok_or("no window")?;
    ok_response(window.fetch_with_str(url)).await
}

/// Fetches a text file relative to the page as a JavaScript string (not copied into wasm).
async fn fetch_js_text(url: &str) -> Result<wasm_bindgen::JsValue, String> {
    let response = fetch_ok(url).await?;
    JsFuture::from(response.text().map_err(js_error)?)
        .await
        .map_err(js_error)
}

/// Fetches a binary file relative to the page; refuses one over `most` bytes (by its
/// Content-Length when the server sends one, before reading it).
pub async fn fetch_bytes(url: &str, most: f64) -> Result<Vec<u8>, String> {
    let response = fetch_ok(url).await?;
    let too_big = |n: f64| format!("expected at most {most} bytes, found {n}");
    let declared = response.headers().get("content-length").ok().flatten();
    if let Some(n) = declared.and_then(|v| v.parse::<f64>().ok()) {
        if n > most {
            return Err(too_big(n));
        }
    }
    let buffer = JsFuture::from(response.array_buffer().map_err(js_error)?)
        .await
        .map_err(js_error)?;
    let bytes = js_sys::Uint8Array::new(&buffer);
    if f64::from(bytes.length()) > most {
        return Err(too_big(f64::from(bytes.length())));
    }
    Ok(bytes.to_vec())
}

/// Reads a picked or dropped file's bytes; refuses one over `most` bytes before reading it.
pub async fn file_bytes(file: &web_sys::File, most: f64) -> Result<Vec<u8>, String> {
    if file.size() > most {
        return Err(format!(
            "expected at most {most} bytes, found {}",
            file.size()
        ));
    }
    let buffer = JsFuture::from(file.array_buffer())
        .await
        .map_err(js_error)?;
    Ok(js_sys::Uint8Array::new(&buffer).to_vec())
}

/// Reads a tree file's bytes (a JavaScript array, not yet copied into wasm) into the page: a
/// large one in the tree worker (`worker`, if one was started while the file downloaded), with
/// a progress line, a small one (or any when no worker runs) here.
async fn read_tree_bytes(
    state: AppState,
    name: String,
    url: Option<String>,
    bytes: js_sys::Uint8Array,
    worker: Option<TreeWorker>,
) {
    let len = bytes.length() as usize;
    if len < WORKER_FROM_BYTES {
        drop(worker);
    } else {
        state.loading.set(Some(format!(
            "reading {name} ({:.1} MB) in a background thread…",
            len as f64 / 1e6
        )));
        let result = match worker.or_else(TreeWorker::start) {
            Some(w) => w.read(&bytes).await,
            None => None,
        };
        // Installed (and drawn) in a task of its own, after the put-back's.
        crate::background::next_task().await;
        state.loading.set(None);
        match result {
            Some(Ok(tree)) => return state.install(&name, url.as_deref(), tree),
            Some(Err(e)) => return state.error.set(Some(format!("{name}: {e}"))),
            None => {}
        }
    }
    state.load_text(&name, url.as_deref(), &text_of(bytes.to_vec()));
}

/// The `tree` query parameter of the page URL, if any.
pub fn tree_param() -> Option<String> {
    query_param("tree")
}

/// A query parameter of the page URL, if any.
pub fn query_param(name: &str) -> Option<String> {
    let search = web_sys::window()?.location().search().ok()?;
    web_sys::UrlSearchParams::new_with_str(&search)
        .ok()?
        .get(name)
}

/// Loads the view in the URL hash, else `?tree=URL`, else the bundled default tree (none with
/// `?loop=`, whose rounds bring theirs); and the bundled sample digits.
pub fn load_initial_tree(state: AppState) {
    let hash = web_sys::window()
        .and_then(|w| w.location().hash().ok())
        .unwrap_or_default();
    let view = ViewState::from_hash(&hash);
    if query_param("loop").is_some() {
        // A loop's rounds bring their own trees (crate::explore::loop_panel).
        spawn_local(load_samples(state, SAMPLES_URL.to_string()));
        keep_hash_in_step(state);
        keep_samples_in_step(state);
        return;
    }
    let url = view
        .tree
        .clone()
        .or_else(tree_param)
        .unwrap_or_else(|| DEFAULT_TREE_URL.to_string());
    state.pending.set(Some(ViewState {
        tree: Some(url.clone()),
        ..view
    }));
    let early = EarlyTree::take(&url);
    spawn_local(async move {
        // The tree downloads (and, started early by the page, is read) while the samples load;
        // it is installed after them, so a hash that names a sample-drawn input finds them (a
        // missing sample file only hides the sample buttons and traces).
        let samples = load_samples(state, SAMPLES_URL.to_string());
        if let Some(early) = early {
            state
                .loading
                .set(Some(format!("reading {url} in a background thread…")));
            let (read, ()) = futures::future::join(early.read(), samples).await;
            // Installed (and drawn) in a task of its own, after the put-back's.
            crate::background::next_task().await;
            state.loading.set(None);
            match read {
                Some(Ok(tree)) => state.install(&url, Some(&url), tree),
                Some(Err(e)) => state.error.set(Some(format!("{url}: {e}"))),
                None => load_url(state, url),
            }
            return;
        }
        let (fetched, ()) = futures::future::join(fetch_tree(&url), samples).await;
        read_fetched(state, url, fetched).await;
    });
    keep_hash_in_step(state);
    keep_samples_in_step(state);
}

/// Fetches a sample set; a missing or invalid file leaves no samples (the buttons and traces
/// that need them are hidden).
async fn load_samples(state: AppState, url: String) {
    let set = match fetch_text(&url).await {
        Ok(text) => ddt_core::samples::SampleSet::from_json(&text).ok(),
        Err(_) => None,
    };
    state.samples.set(set.map(std::sync::Arc::new));
    state.samples_url.set(Some(url));
    state.samples_arrived();
}

/// Fetches the samples that fit the current tree when it changes (an Atari tree's recorded
/// stacks, the MNIST digits otherwise).
fn keep_samples_in_step(state: AppState) {
    Effect::new(move |_| {
        let Some(wanted) = state.tree.with(|t| {
            t.as_ref()
                .map(|t| crate::explore::atari::samples_url_for(&t.tree))
        }) else {
            return;
        };
        if state.samples_url.get_untracked().as_deref() != Some(wanted.as_str()) {
            spawn_local(load_samples(state, wanted));
        }
    });
}

/// Writes the view into the URL hash (history.replaceState, at most every 250 ms: browsers
/// throttle it, and a stroke changes the input on every pointer event).
fn keep_hash_in_step(state: AppState) {
    let scheduled = StoredValue::new(false);
    Effect::new(move |_| {
        // Track the view's signals.
        state.tree.track();
        state.input.track();
        state.selected.track();
        state.navigation.track();
        state.camera.track();
        if scheduled.get_value() {
            return;
        }
        scheduled.set_value(true);
        set_timeout(
            move || {
                scheduled.set_value(false);
                if state.tree.with_untracked(Option::is_none) {
                    return;
                }
                let hash = format!("#{}", untrack(|| state.view_state()).to_hash());
                let Some(window) = web_sys::window() else {
                    return;
                };
                if window.location().hash().ok().as_deref() == Some(hash.as_str()) {
                    return;
                }
                if let Ok(history) = window.history() {
                    let _ = history.replace_state_with_url(
                        &wasm_bindgen::JsValue::NULL,
                        "",
                        Some(&hash),
                    );
                }
            },
            std::time::Duration::from_millis(250),
        );
    });
}

/// A tree file downloaded, with its tree worker when the server said it is large or did not
/// say (started as the headers arrive, so it loads while the body downloads; dropped unused
/// when the file turns out small).
type Fetched = Result<(js_sys::Uint8Array, Option<TreeWorker>), String>;

async fn fetch_tree(url: &str) -> Fetched {
    let response = fetch_ok(url).await?;
    let declared = response.headers().get("content-length").ok().flatten();
    let declared = declared.and_then(|v| v.parse::<usize>().ok());
    // Refused before the body is read (a file that does not say is bounded in the worker).
    check_tree_size(declared.unwrap_or(0))?;
    let large = declared.is_none_or(|n| n >= WORKER_FROM_BYTES);
    let worker = large.then(TreeWorker::start).flatten();
    let buffer = JsFuture::from(response.array_buffer().map_err(js_error)?)
        .await
        .map_err(js_error)?;
    Ok((js_sys::Uint8Array::new(&buffer), worker))
}

/// Reads a downloaded tree; a failure shows the message and keeps the current tree.
async fn read_fetched(state: AppState, url: String, fetched: Fetched) {
    match fetched {
        Ok((bytes, worker)) => read_tree_bytes(state, url.clone(), Some(url), bytes, worker).await,
        Err(e) => state.error.set(Some(format!("{url}: {e}"))),
    }
}

/// Fetches and loads a tree; a failure shows the message and keeps the current tree.
pub fn load_url(state: AppState, url: String) {
    spawn_local(async move {
        let fetched = fetch_tree(&url).await;
        read_fetched(state, url, fetched).await;
    });
}

fn load_file(state: AppState, file: web_sys::File) {
    let name = file.name();
    spawn_local(async move {
        if let Err(e) = check_tree_size(file.size() as usize) {
            return state.error.set(Some(format!("{name}: {e}")));
        }
        let worker = (file.size() >= WORKER_FROM_BYTES as f64)
            .then(TreeWorker::start)
            .flatten();
        match JsFuture::from(file.array_buffer()).await {
            Ok(buffer) => {
                let bytes = js_sys::Uint8Array::new(&buffer);
                read_tree_bytes(state, name, None, bytes, worker).await;
            }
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
