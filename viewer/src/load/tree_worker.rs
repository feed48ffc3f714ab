//! Large tree files are read off the main thread: a Web Worker (the `tree-worker` binary of this
//! crate, loaded by trunk) runs ddt-core's reader, with every check the command line makes, on
//! a file's bytes (not a JavaScript string: no UTF-16 copy on either side) or on a URL it
//! downloads itself, parsing nodes as they arrive (the page's first tree: see
//! [`crate::load::early_tree`]). It sends the tree back as a small JSON header plus one
//! `Float32Array` of the nodes' weights (transferred, not copied); the page only puts the
//! weights back and re-validates ([`RewardTree::from_file`], linear in the tree), in two tasks.
//! A worker that fails to start leaves the main-thread reader in charge.
//!
//! The pieces cross as [`crate::tree_wire`] writes them; [`read_bytes`] is the pure half of the
//! worker, tested natively.

use ddt_core::RewardTree;

/// Texts at least this long go to the worker (a depth-6 image tree's 0.5 MB parse is about
/// 60 ms; smaller ones parse here faster than a worker starts).
pub const WORKER_FROM_BYTES: usize = 256 << 10;

/// The tree worker's script (trunk's loader for the `tree-worker` binary), relative to the page.
pub const WORKER_LOADER: &str = "./tree-worker_loader.js";

/// A tree file's bytes as text (invalid UTF-8 replaced, as a browser's `text()` does, so the
/// reader's JSON error names the place).
pub fn text_of(bytes: Vec<u8>) -> String {
    String::from_utf8(bytes).unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned())
}

/// The format's bound on a tree file's size, checked before its bytes are read or copied.
pub fn check_tree_size(len: usize) -> Result<(), String> {
    let limit = ddt_core::format::MAX_FILE_BYTES;
    if len > limit {
        return Err(ddt_core::FormatError::TooLarge { found: len, limit }.to_string());
    }
    Ok(())
}

/// The worker's answer to a file's bytes: the tree taken apart, or the reader's message
/// (a file over the format's size bound is refused before it is copied).
pub fn read_bytes(
    len: usize,
    copy: impl FnOnce() -> Vec<u8>,
) -> Result<(String, Vec<f32>), String> {
    check_tree_size(len)?;
    RewardTree::from_json(&text_of(copy()))
        .map_err(|e| e.to_string())
        .and_then(crate::tree_wire::encode)
}

// Browser only at run time (the calls need a page or a worker); compiled everywhere, like the
// rest of the explorer's DOM code.
mod browser {
    use wasm_bindgen::prelude::*;
    use wasm_bindgen::JsCast;

    use ddt_core::RewardTree;

    /// The worker's side: each message is a tree file's bytes (a `Uint8Array`) or its URL (a
    /// string: the worker downloads it and parses while the bytes arrive); the answer is
    /// `{header, weights}` or `{error}`.
    pub fn serve() {
        let Ok(scope) = js_sys::global().dyn_into::<web_sys::DedicatedWorkerGlobalScope>() else {
            return;
        };
        let reply = scope.clone();
        let on_message =
            Closure::<dyn Fn(web_sys::MessageEvent)>::new(move |ev: web_sys::MessageEvent| {
                let data = ev.data();
                let Some(url) = data.as_string() else {
                    let bytes: js_sys::Uint8Array = data.unchecked_into();
                    return answer(
                        &reply,
                        super::read_bytes(bytes.length() as usize, || bytes.to_vec()),
                    );
                };
                let reply = reply.clone();
                wasm_bindgen_futures::spawn_local(async move {
                    answer(&reply, download(&reply, &url).await);
                });
            });
        scope.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
        on_message.forget();
        // Messages that arrive before a handler is set are dropped: the page waits for this.
        let _ = scope.post_message(&JsValue::from_str(READY));
    }

    /// Posts a read's outcome to the page (the weights transferred, not copied).
    fn answer(
        scope: &web_sys::DedicatedWorkerGlobalScope,
        read: Result<(String, Vec<f32>), String>,
    ) {
        let answer = js_sys::Object::new();
        let set = |k: &str, v: &JsValue| js_sys::Reflect::set(&answer, &JsValue::from_str(k), v);
        match read {
            Ok((header, weights)) => {
                let array = js_sys::Float32Array::from(weights.as_slice());
                let _ = set("header", &JsValue::from_str(&header));
                let _ = set("weights", &array);
                let transfer = js_sys::Array::of1(&array.buffer());
                let _ = scope.post_message_with_transfer(&answer, &transfer);
            }
            Err(e) => {
                let _ = set("error", &JsValue::from_str(&e));
                let _ = scope.post_message(&answer);
            }
        }
    }

    /// Downloads and reads a tree file, parsing its nodes as the bytes arrive
    /// ([`ddt_core::TreeStreamReader`]: the parse, about as long as the download, ends with
    /// the last byte): refused over the format's bound by its Content-Length before the body is
    /// read, else as it grows; an HTTP error is named as the page names it.
    async fn download(
        scope: &web_sys::DedicatedWorkerGlobalScope,
        url: &str,
    ) -> Result<(String, Vec<f32>), String> {
        use crate::load::fetching::{js_error as error, ok_response};
        use wasm_bindgen_futures::JsFuture;
        let response = ok_response(scope.fetch_with_str(url)).await?;
        let declared = response.headers().get("content-length").ok().flatten();
        let declared = declared.and_then(|v| v.parse().ok()).unwrap_or(0);
        super::check_tree_size(declared)?;
        let body = response.body().ok_or("the response has no body")?;
        let chunks: web_sys::ReadableStreamDefaultReader = body.get_reader().unchecked_into();
        let mut reader = ddt_core::TreeStreamReader::new(declared);
        let mut buffer = Vec::new();
        loop {
            let next = JsFuture::from(chunks.read()).await.map_err(error)?;
            let get = |k: &str| js_sys::Reflect::get(&next, &JsValue::from_str(k));
            if get("done").map_err(error)?.as_bool() != Some(false) {
                break;
            }
            let chunk: js_sys::Uint8Array = get("value").map_err(error)?.unchecked_into();
            buffer.resize(chunk.length() as usize, 0);
            chunk.copy_to(&mut buffer);
            reader.push(&buffer).map_err(|e| e.to_string())?;
        }
        reader
            .finish()
            .map_err(|e| e.to_string())
            .and_then(crate::tree_wire::encode)
    }

    /// What the worker says once it listens.
    const READY: &str = "ready";

    /// A promise of the worker's next message (or its error, as a rejection); the handlers are
    /// set at once, so a message that comes while the page does other work is kept.
    fn next_message(worker: &web_sys::Worker) -> js_sys::Promise {
        let w = worker.clone();
        js_sys::Promise::new(&mut |resolve, reject| {
            let on_message = Closure::once_into_js(move |ev: web_sys::MessageEvent| {
                let _ = resolve.call1(&JsValue::NULL, &ev.data());
            });
            let on_error = Closure::once_into_js(move |ev: web_sys::ErrorEvent| {
                let _ = reject.call1(&JsValue::NULL, &JsValue::from_str(&ev.message()));
            });
            w.set_onmessage(Some(on_message.unchecked_ref()));
            w.set_onerror(Some(on_error.unchecked_ref()));
        })
    }

    /// A tree worker starting (loading its wasm) while the page fetches the file; dropped
    /// unused, it is stopped.
    pub struct TreeWorker {
        worker: web_sys::Worker,
        ready: js_sys::Promise,
    }

    impl TreeWorker {
        /// Starts a worker; `None` where none can be started (the caller reads on the main
        /// thread).
        pub fn start() -> Option<Self> {
            let worker = web_sys::Worker::new(super::WORKER_LOADER).ok()?;
            let ready = next_message(&worker);
            Some(Self { worker, ready })
        }

        /// Reads a tree file's `bytes` (copied to the worker; the page keeps its own); `None`
        /// when the worker could not run (the caller reads on the main thread), else the tree
        /// or the reader's message.
        pub async fn read(self, bytes: &js_sys::Uint8Array) -> Option<Result<RewardTree, String>> {
            let ready = wasm_bindgen_futures::JsFuture::from(self.ready.clone()).await;
            let data = match ready {
                Ok(r) if r.as_string().as_deref() == Some(READY) => {
                    let reply = next_message(&self.worker);
                    self.worker.post_message(bytes).ok()?;
                    wasm_bindgen_futures::JsFuture::from(reply).await
                }
                _ => Err(JsValue::NULL),
            };
            // A worker that could not run (no loader, a script error) hands back to the page.
            answer_of(&data.ok()?).await
        }
    }

    /// The tree in a worker's answer (`{header, weights}`), or its `{error}`; `None` for an
    /// answer of another shape. Put back in two tasks (a deep tree's header, then its weights
    /// and validation: about 50 ms each at depth 12), so the page answers in between.
    pub async fn answer_of(data: &JsValue) -> Option<Result<RewardTree, String>> {
        let get = |k: &str| js_sys::Reflect::get(data, &JsValue::from_str(k)).ok();
        if let Some(e) = get("error").and_then(|e| e.as_string()) {
            return Some(Err(e));
        }
        let weights: js_sys::Float32Array = get("weights")?.dyn_into().ok()?;
        let header = match crate::tree_wire::read_header(&get("header")?.as_string()?) {
            Ok(h) => h,
            Err(e) => return Some(Err(e)),
        };
        crate::background::next_task().await;
        // One copy into wasm memory (a copy per node costs two calls into JavaScript each:
        // 4095 of them at depth 12).
        Some(crate::tree_wire::assemble(header, &weights.to_vec()))
    }

    impl Drop for TreeWorker {
        fn drop(&mut self) {
            self.worker.terminate();
        }
    }
}

pub use browser::{answer_of, serve, TreeWorker};

#[cfg(test)]
mod tests {
    use super::read_bytes;
    use crate::tree_wire::decode;
    use ddt_core::RewardTree;

    const CARTPOLE: &str = include_str!("../../../shared/tests/fixtures/cartpole_depth2_crl.json");

    #[test]
    fn the_worker_reads_bytes_and_bounds_them_before_copying() {
        let (header, weights) =
            read_bytes(CARTPOLE.len(), || CARTPOLE.as_bytes().to_vec()).unwrap();
        let tree = RewardTree::from_json(CARTPOLE).unwrap();
        assert_eq!(decode(&header, &weights).unwrap().to_json(), tree.to_json());
        // Over the format's bound: refused without copying the bytes.
        let e = read_bytes(ddt_core::format::MAX_FILE_BYTES + 1, || {
            unreachable!("copied")
        })
        .unwrap_err();
        assert!(e.contains("268435457"), "{e}");
        // Bytes that are not UTF-8 reach the reader as text with a replacement character, so
        // its message names the place, as for any bad JSON.
        let mut bad = CARTPOLE.as_bytes().to_vec();
        bad[0] = 0xff;
        let e = read_bytes(bad.len(), || bad.clone()).unwrap_err();
        assert!(e.contains("line 1 column 1"), "{e}");
    }
}
