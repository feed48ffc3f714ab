//! What the page and the tree worker share to download files: JavaScript errors as text, and a
//! response checked for its HTTP status (named the same way wherever the download ran).

use wasm_bindgen::{JsCast, JsValue};
use wasm_bindgen_futures::JsFuture;

/// A JavaScript exception or rejection as text.
pub fn js_error(e: JsValue) -> String {
    e.as_string()
        .or_else(|| js_sys::JSON::stringify(&e).ok().and_then(|s| s.as_string()))
        .unwrap_or_else(|| "unknown JavaScript error".into())
}

/// The response a `fetch` promise gives, or why there is none (an HTTP status that is not OK
/// included: "HTTP 404 Not Found").
pub async fn ok_response(fetch: js_sys::Promise) -> Result<web_sys::Response, String> {
    let response = JsFuture::from(fetch).await.map_err(js_error)?;
    let response: web_sys::Response = response.dyn_into().map_err(js_error)?;
    if !response.ok() {
        return Err(format!(
            "HTTP {} {}",
            response.status(),
            response.status_text()
        ));
    }
    Ok(response)
}
