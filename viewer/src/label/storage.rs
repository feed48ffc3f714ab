//! Where a labelling session lives between page loads (the browser's localStorage, one entry per
//! pool fingerprint) and how files leave the page (a download of bytes).
//!
//! A session crosses into JavaScript as the worker's messages do, through serde-wasm-bindgen
//! (its JSON-compatible form: plain objects and arrays, `null` for absent values), and is
//! stored as that value's JSON text: localStorage holds strings, and it is written before the
//! next key is handled (synchronously, unlike IndexedDB).

use serde::Serialize;
use wasm_bindgen::{JsCast, JsValue};

use crate::label::session::LabelSession;

/// The storage key of the session over the pool with `fingerprint`.
pub fn storage_key(fingerprint: &str) -> String {
    format!("ddt-label-session:{fingerprint}")
}

fn storage() -> Option<web_sys::Storage> {
    web_sys::window()?.local_storage().ok()?
}

/// The stored session over the pool with `fingerprint`, if any parses.
pub fn load(fingerprint: &str) -> Option<LabelSession> {
    let text = storage()?.get_item(&storage_key(fingerprint)).ok()??;
    let value = js_sys::JSON::parse(&text).ok()?;
    serde_wasm_bindgen::from_value(value).ok()
}

/// Stores `session`; the message when the browser refuses (storage full or disabled).
pub fn save(session: &LabelSession) -> Result<(), String> {
    let value: JsValue = session
        .serialize(&serde_wasm_bindgen::Serializer::json_compatible())
        .map_err(|e| e.to_string())?;
    let text: String = js_sys::JSON::stringify(&value)
        .map_err(|_| "the session does not turn into JSON")?
        .into();
    storage()
        .ok_or("this browser keeps no local storage")?
        .set_item(&storage_key(&session.fingerprint), &text)
        .map_err(|_| "the browser refused to store the labels (storage full?)".to_string())
}

/// Forgets the session over the pool with `fingerprint`.
pub fn clear(fingerprint: &str) {
    if let Some(s) = storage() {
        let _ = s.remove_item(&storage_key(fingerprint));
    }
}

/// Offers `bytes` as a download named `name`.
pub fn download(name: &str, bytes: &[u8], mime: &str) -> Result<(), String> {
    let array = js_sys::Uint8Array::from(bytes);
    let parts = js_sys::Array::of1(&array);
    let options = web_sys::BlobPropertyBag::new();
    options.set_type(mime);
    let blob = web_sys::Blob::new_with_u8_array_sequence_and_options(&parts, &options)
        .map_err(|_| "could not make the file")?;
    let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(|_| "no object URL")?;
    let document = web_sys::window()
        .and_then(|w| w.document())
        .ok_or("no document")?;
    let a: web_sys::HtmlAnchorElement = document
        .create_element("a")
        .map_err(|_| "no anchor")?
        .dyn_into()
        .map_err(|_| "no anchor")?;
    a.set_href(&url);
    a.set_download(name);
    a.click();
    // The download reads the URL after this task; free it a while later.
    leptos::prelude::set_timeout(
        move || {
            let _ = web_sys::Url::revoke_object_url(&url);
        },
        std::time::Duration::from_secs(30),
    );
    Ok(())
}
