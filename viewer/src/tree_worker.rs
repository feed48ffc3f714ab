//! Large tree files are read off the main thread: a Web Worker (the `tree-worker` binary of this
//! crate, loaded by trunk; started while the file downloads) runs ddt-core's reader on the
//! file's bytes (not a JavaScript string: no UTF-16 copy on either side), with every check the
//! command line makes, and sends the tree back as a small JSON header plus one `Float32Array` of the nodes'
//! weights (transferred, not copied); the page only puts the weights back and re-validates
//! ([`RewardTree::from_file`], linear in the tree). Parsing 34 MB of JSON is what the page no
//! longer waits on; a worker that fails to start leaves the main-thread reader in charge.
//!
//! [`encode`], [`decode`] and [`read_bytes`] are the pure halves, tested natively.

use ddt_core::format::{NodeSpec, TreeFile};
use ddt_core::RewardTree;
use serde::{Deserialize, Serialize};

/// Texts at least this long go to the worker (a depth-6 image tree's 0.5 MB parse is about
/// 60 ms; smaller ones parse here faster than a worker starts).
pub const WORKER_FROM_BYTES: usize = 256 << 10;

/// A tree with its nodes' weight vectors taken out (empty), and how many each had.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// The tree, its node weights emptied.
    pub spec: TreeFile,
    /// Per node: its weights' length in the flat weights.
    pub counts: Vec<usize>,
}

/// `tree` as (header JSON, the nodes' weights one after another).
pub fn encode(tree: &RewardTree) -> Result<(String, Vec<f32>), String> {
    let mut spec = tree.spec().clone();
    let mut weights = Vec::new();
    let mut counts = Vec::with_capacity(spec.nodes.len());
    for node in &mut spec.nodes {
        let w = match node {
            NodeSpec::Simple { weights, .. } | NodeSpec::Sophisticated { weights, .. } => weights,
        };
        counts.push(w.len());
        weights.append(w);
    }
    let header = serde_json::to_string(&Header { spec, counts }).map_err(|e| e.to_string())?;
    Ok((header, weights))
}

/// The tree [`encode`] took apart, validated again as any tree file.
pub fn decode(header: &str, weights: &[f32]) -> Result<RewardTree, String> {
    decode_with(header, weights.len(), |r| weights[r].to_vec())
}

/// [`decode`] with `len` weights that `take(range)` copies out (the browser copies each node's
/// straight from the transferred `Float32Array`: one copy of the weights, not two).
pub fn decode_with(
    header: &str,
    len: usize,
    take: impl Fn(std::ops::Range<usize>) -> Vec<f32>,
) -> Result<RewardTree, String> {
    let Header { mut spec, counts } =
        serde_json::from_str(header).map_err(|e| format!("tree worker header: {e}"))?;
    if counts.len() != spec.nodes.len() || counts.iter().sum::<usize>() != len {
        return Err(format!(
            "tree worker: {} weight counts summing to {} for {} nodes and {len} weights",
            counts.len(),
            counts.iter().sum::<usize>(),
            spec.nodes.len(),
        ));
    }
    let mut at = 0;
    for (node, &n) in spec.nodes.iter_mut().zip(&counts) {
        let w = match node {
            NodeSpec::Simple { weights, .. } | NodeSpec::Sophisticated { weights, .. } => weights,
        };
        *w = take(at..at + n);
        at += n;
    }
    RewardTree::from_file(spec).map_err(|e| e.to_string())
}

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
        .and_then(|t| encode(&t))
}

// Browser only at run time (the calls need a page or a worker); compiled everywhere, like the
// rest of the explorer's DOM code.
mod browser {
    use wasm_bindgen::prelude::*;
    use wasm_bindgen::JsCast;

    use ddt_core::RewardTree;

    /// The worker's side: each message is a tree file's bytes (a `Uint8Array`); the answer is
    /// `{header, weights}` or `{error}`.
    pub fn serve() {
        let Ok(scope) = js_sys::global().dyn_into::<web_sys::DedicatedWorkerGlobalScope>() else {
            return;
        };
        let reply = scope.clone();
        let on_message =
            Closure::<dyn Fn(web_sys::MessageEvent)>::new(move |ev: web_sys::MessageEvent| {
                let bytes: js_sys::Uint8Array = ev.data().unchecked_into();
                let answer = js_sys::Object::new();
                let set =
                    |k: &str, v: &JsValue| js_sys::Reflect::set(&answer, &JsValue::from_str(k), v);
                match super::read_bytes(bytes.length() as usize, || bytes.to_vec()) {
                    Ok((header, weights)) => {
                        let array = js_sys::Float32Array::from(weights.as_slice());
                        let _ = set("header", &JsValue::from_str(&header));
                        let _ = set("weights", &array);
                        let transfer = js_sys::Array::of1(&array.buffer());
                        let _ = reply.post_message_with_transfer(&answer, &transfer);
                    }
                    Err(e) => {
                        let _ = set("error", &JsValue::from_str(&e));
                        let _ = reply.post_message(&answer);
                    }
                }
            });
        scope.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
        on_message.forget();
        // Messages that arrive before a handler is set are dropped: the page waits for this.
        let _ = scope.post_message(&JsValue::from_str(READY));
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
            let worker = web_sys::Worker::new("./tree-worker_loader.js").ok()?;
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
            let data = data.ok()?;
            let get = |k: &str| js_sys::Reflect::get(&data, &JsValue::from_str(k)).ok();
            if let Some(e) = get("error").and_then(|e| e.as_string()) {
                return Some(Err(e));
            }
            let header = get("header")?.as_string()?;
            let weights: js_sys::Float32Array = get("weights")?.dyn_into().ok()?;
            Some(super::decode_with(
                &header,
                weights.length() as usize,
                |r| weights.subarray(r.start as u32, r.end as u32).to_vec(),
            ))
        }
    }

    impl Drop for TreeWorker {
        fn drop(&mut self) {
            self.worker.terminate();
        }
    }
}

pub use browser::{serve, TreeWorker};

#[cfg(test)]
mod tests {
    use super::{decode, encode, read_bytes};
    use ddt_core::RewardTree;

    const CARTPOLE: &str = include_str!("../../shared/tests/fixtures/cartpole_depth2_crl.json");
    const CONV: &str = include_str!("../../shared/tests/fixtures/image_depth1_sophisticated.json");

    #[test]
    fn a_tree_taken_apart_and_put_back_is_the_same_tree() {
        for text in [CARTPOLE, CONV] {
            let tree = RewardTree::from_json(text).unwrap();
            let (header, weights) = encode(&tree).unwrap();
            let back = decode(&header, &weights).unwrap();
            assert_eq!(back.to_json(), tree.to_json());
        }
    }

    #[test]
    fn a_header_that_does_not_fit_its_weights_is_refused() {
        let tree = RewardTree::from_json(CARTPOLE).unwrap();
        let (header, weights) = encode(&tree).unwrap();
        let e = decode(&header, &weights[1..]).unwrap_err();
        assert!(e.contains("weight counts"), "{e}");
        // Weights the reader would refuse are refused again (the page re-validates).
        let mut bad = weights.clone();
        bad[0] = f32::NAN;
        assert!(decode(&header, &bad).is_err());
        assert!(decode("{", &weights)
            .unwrap_err()
            .contains("tree worker header"));
    }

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
