//! The first tree's early start. Left to the explorer, a shared view's or `?tree=`'s file would
//! start downloading only once the explorer's wasm has loaded and mounted (about 120 ms in),
//! be read only once the tree worker had loaded after it, and be parsed only once all its bytes
//! were in; at depth 12 (34 MB), Chromium on this machine takes 250-660 ms to deliver them and
//! the parse about as long again. `www/index.html`'s inline script therefore starts the tree
//! worker as the page is parsed and sends it the URL: the worker downloads the file on its own
//! thread and parses its nodes as the bytes arrive ([`crate::load::tree_worker`]'s protocol: "ready",
//! then the URL, then `{header, weights}` or `{error}`), and the script leaves
//! `window.ddtEarlyTree = {url, answer, cancel}`. The explorer decides which tree to show as
//! before (the hash, `?tree=`, the default) and takes the answer only for that same URL, else
//! cancels it; `answer` is `null` when the worker could not run, and the explorer then reads
//! the file itself. Errors (an HTTP status, a file over the format's bound, the reader's
//! message) are the same either way.

use ddt_core::RewardTree;
use js_sys::Reflect;
use wasm_bindgen::{JsCast, JsValue};
use wasm_bindgen_futures::JsFuture;

/// The page script's early read of one URL.
pub struct EarlyTree {
    answer: js_sys::Promise,
}

const KEY: &str = "ddtEarlyTree";

impl EarlyTree {
    /// The early read of `url`, if the page's script started one for that URL (taken: a later
    /// call finds none). A read of another URL is cancelled.
    pub fn take(url: &str) -> Option<Self> {
        let window = web_sys::window()?;
        let key = JsValue::from_str(KEY);
        let early = Reflect::get(&window, &key).ok()?;
        let _ = Reflect::delete_property(&window, &key);
        let get = |k: &str| Reflect::get(&early, &JsValue::from_str(k)).ok();
        let answer: js_sys::Promise = get("answer")?.dyn_into().ok()?;
        if get("url")?.as_string().as_deref() != Some(url) {
            if let Some(cancel) = get("cancel").and_then(|c| c.dyn_into::<js_sys::Function>().ok())
            {
                let _ = cancel.call0(&early);
            }
            return None;
        }
        Some(Self { answer })
    }

    /// The tree or the reader's message; `None` when the script did not read it (the caller
    /// reads the file itself).
    pub async fn read(self) -> Option<Result<RewardTree, String>> {
        let data = JsFuture::from(self.answer).await.ok()?;
        if data.is_null() || data.is_undefined() {
            return None;
        }
        crate::load::tree_worker::answer_of(&data).await
    }
}

#[cfg(test)]
mod tests {
    /// The page's script, as trunk copies it into the built page.
    const INDEX_HTML: &str = include_str!("../../../www/index.html");

    #[test]
    fn the_page_script_starts_the_worker_as_the_explorer_does() {
        let loader = format!(
            "new Worker(\"{}\")",
            crate::load::tree_worker::WORKER_LOADER
        );
        assert!(
            INDEX_HTML.contains(&loader),
            "www/index.html lacks {loader:?}"
        );
        assert!(
            INDEX_HTML.contains("!== \"ready\""),
            "the worker's ready message"
        );
        assert!(INDEX_HTML.contains(&format!("window.{}", super::KEY)));
    }
}
