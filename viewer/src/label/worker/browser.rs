//! Both ends of the label worker: [`serve`] runs in the worker, [`LabelWorker`] is the page's
//! handle on it.

use std::cell::{Cell, RefCell};
use std::path::Path;
use std::rc::Rc;

use ddt_learn::dataset::file::parse_dataset;
use ddt_learn::dataset::human::{HumanLabel, LabellingInfo};
use ddt_learn::dataset::PreferenceDataset;
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use web_sys::{DedicatedWorkerGlobalScope, MessageEvent};

use crate::label::schedule::{Shown, WORKER};
use crate::label::training::{LiveTrainer, TrainerStatus, TreeChoice};
use crate::label::wire::{Reply, Request, WireStatus};

/// The worker's pool and trainer.
struct Training {
    pool: PreferenceDataset,
    trainer: LiveTrainer,
    scheduled: bool,
    shown: Shown,
    longest_step_ms: f64,
}

type Shared = Rc<RefCell<Option<Training>>>;

fn post(scope: &DedicatedWorkerGlobalScope, reply: &Reply) {
    let Ok(v) = serde_wasm_bindgen::to_value(reply) else {
        return;
    };
    if let Reply::Tree { weights, .. } = reply {
        let array = js_sys::Float32Array::from(weights.as_slice());
        let _ = js_sys::Reflect::set(&v, &JsValue::from_str("weights"), &array);
        let _ = scope.post_message_with_transfer(&v, &js_sys::Array::of1(&array.buffer()));
        return;
    }
    let _ = scope.post_message(&v);
}

fn error(scope: &DedicatedWorkerGlobalScope, message: String) {
    post(scope, &Reply::Error { message });
}

/// The worker's entry point: answers [`Request`]s until the page ends it.
pub fn serve() {
    let Ok(scope) = js_sys::global().dyn_into::<DedicatedWorkerGlobalScope>() else {
        return;
    };
    let state: Shared = Rc::new(RefCell::new(None));
    let (s, sc) = (state.clone(), scope.clone());
    let on_message = Closure::<dyn Fn(MessageEvent)>::new(move |ev: MessageEvent| {
        handle(&sc, &s, &ev.data());
    });
    scope.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
    on_message.forget();
    post(&scope, &Reply::Ready);
}

fn handle(scope: &DedicatedWorkerGlobalScope, state: &Shared, data: &JsValue) {
    let request: Request = match serde_wasm_bindgen::from_value(data.clone()) {
        Ok(r) => r,
        Err(e) => return error(scope, format!("label worker: {e}")),
    };
    match request {
        Request::Open { name, tree } => {
            let bytes = js_sys::Reflect::get(data, &JsValue::from_str("bytes"))
                .ok()
                .and_then(|b| b.dyn_into::<js_sys::Uint8Array>().ok())
                .map(|b| b.to_vec())
                .unwrap_or_default();
            let opened = parse_dataset(Path::new(&name), &bytes)
                .and_then(|pool| Ok((LiveTrainer::for_pool_with(&pool, tree)?, pool)));
            match opened {
                Ok((trainer, pool)) => {
                    *state.borrow_mut() = Some(Training {
                        pool,
                        trainer,
                        scheduled: false,
                        shown: Shown::default(),
                        longest_step_ms: 0.0,
                    });
                }
                Err(e) => error(scope, e.to_string()),
            }
        }
        Request::Model { tree } => {
            let mut guard = state.borrow_mut();
            let Some(t) = guard.as_mut() else {
                return error(scope, "label worker: no pool opened".into());
            };
            match LiveTrainer::for_pool_with(&t.pool, tree) {
                Ok(trainer) => {
                    t.trainer = trainer;
                    t.shown.restart();
                }
                Err(e) => error(scope, e.to_string()),
            }
        }
        Request::Labels { labels, info } => {
            let result = match state.borrow_mut().as_mut() {
                Some(t) => t.trainer.labels_changed(&t.pool, &labels, &info),
                None => return error(scope, "label worker: no pool opened".into()),
            };
            match result {
                Ok(()) => schedule(scope, state),
                Err(e) => error(scope, format!("training: {e}")),
            }
        }
    }
}

fn schedule(scope: &DedicatedWorkerGlobalScope, state: &Shared) {
    match state.borrow_mut().as_mut() {
        Some(t) if !t.scheduled => t.scheduled = true,
        _ => return,
    }
    let (sc, st) = (scope.clone(), state.clone());
    let slice = Closure::once_into_js(move || training_slice(&sc, &st));
    let _ = scope.set_timeout_with_callback_and_timeout_and_arguments_0(
        slice.unchecked_ref(),
        WORKER.rest_ms,
    );
}

/// Trains for [`WORKER`]'s slice (then the queue gets a look: new answers restart training),
/// posts what [`Shown`] says to show, and goes on while there is work.
fn training_slice(scope: &DedicatedWorkerGlobalScope, state: &Shared) {
    let (reply, running) = {
        let mut guard = state.borrow_mut();
        let Some(t) = guard.as_mut() else { return };
        t.scheduled = false;
        let deadline = js_sys::Date::now() + WORKER.slice_ms;
        let (mut last, mut step) = (js_sys::Date::now(), 0.0f64);
        let changed = t.trainer.work(|| {
            let now = js_sys::Date::now();
            step = step.max(now - last);
            last = now;
            now < deadline
        });
        t.longest_step_ms = t.longest_step_ms.max(step);
        let reply = match changed {
            Err(e) => Some(Reply::Error {
                message: format!("training: {e}"),
            }),
            Ok(_) => next_reply(t, step),
        };
        (reply, t.trainer.is_running())
    };
    if let Some(r) = reply {
        post(scope, &r);
    }
    if running {
        schedule(scope, state);
    }
}

/// What [`Shown`] says to show after a slice whose longest step took `step` ms, as a reply.
fn next_reply(t: &mut Training, step: f64) -> Option<Reply> {
    let wire = |s: &TrainerStatus, longest_step_ms| WireStatus {
        labels: s.labels,
        epochs: s.epochs,
        running: s.running,
        agreement: s.agreement,
        live: s.live,
        longest_step_ms,
    };
    let (_, tree, status) = t.shown.next(&t.trainer, step, js_sys::Date::now());
    let status = wire(&status?, t.longest_step_ms);
    match tree.and_then(|tree| crate::tree_wire::encode(tree).ok()) {
        Some((header, weights)) => Some(Reply::Tree {
            header,
            weights,
            status,
        }),
        None => Some(Reply::Status { status }),
    }
}

/// The message's transferred `weights` field, taken out of it.
fn take_weights(data: &JsValue) -> Vec<f32> {
    let key = JsValue::from_str("weights");
    let weights = js_sys::Reflect::get(data, &key)
        .ok()
        .and_then(|w| w.dyn_into::<js_sys::Float32Array>().ok())
        .map(|w| w.to_vec())
        .unwrap_or_default();
    if let Some(object) = data.dyn_ref::<js_sys::Object>() {
        let _ = js_sys::Reflect::delete_property(object, &key);
    }
    weights
}

/// A tree reply with its weights put back.
fn with_weights(reply: Reply, weights: Vec<f32>) -> Reply {
    match reply {
        Reply::Tree { header, status, .. } => Reply::Tree {
            header,
            weights,
            status,
        },
        other => other,
    }
}

/// Messages (with what they transfer) waiting for the worker to be ready.
type Queue = Rc<RefCell<Vec<(JsValue, Option<js_sys::Array>)>>>;

/// The page's handle on a label worker; messages wait until it says it is ready.
pub struct LabelWorker {
    worker: web_sys::Worker,
    ready: Rc<Cell<bool>>,
    queue: Queue,
}

impl LabelWorker {
    /// Starts the worker; its replies go to `on_reply`. `None` where no worker starts.
    pub fn start(on_reply: impl Fn(Reply) + 'static) -> Option<Self> {
        let worker = web_sys::Worker::new("./label-worker_loader.js").ok()?;
        let ready = Rc::new(Cell::new(false));
        let queue: Queue = Rc::default();
        let (w, r, q) = (worker.clone(), ready.clone(), queue.clone());
        let on_reply = Rc::new(on_reply);
        let reply = on_reply.clone();
        let on_message = Closure::<dyn Fn(MessageEvent)>::new(move |ev: MessageEvent| {
            // The weights leave the message before serde reads it (it cannot skip typed arrays).
            let data = ev.data();
            let weights = take_weights(&data);
            match serde_wasm_bindgen::from_value::<Reply>(data).map(|r| with_weights(r, weights)) {
                Ok(Reply::Ready) => {
                    r.set(true);
                    for (m, transfer) in q.borrow_mut().drain(..) {
                        let _ = match transfer {
                            Some(t) => w.post_message_with_transfer(&m, &t),
                            None => w.post_message(&m),
                        };
                    }
                }
                Ok(other) => reply(other),
                Err(e) => reply(Reply::Error {
                    message: format!("label worker: {e}"),
                }),
            }
        });
        worker.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
        on_message.forget();
        let on_error =
            Closure::<dyn Fn(web_sys::ErrorEvent)>::new(move |ev: web_sys::ErrorEvent| {
                on_reply(Reply::Error {
                    message: format!("label worker: {}", ev.message()),
                });
            });
        worker.set_onerror(Some(on_error.as_ref().unchecked_ref()));
        on_error.forget();
        Some(Self {
            worker,
            ready,
            queue,
        })
    }

    fn send(&self, message: JsValue, transfer: Option<js_sys::Array>) {
        if !self.ready.get() {
            return self.queue.borrow_mut().push((message, transfer));
        }
        let _ = match transfer {
            Some(t) => self.worker.post_message_with_transfer(&message, &t),
            None => self.worker.post_message(&message),
        };
    }

    /// Sends the pool (a copy of its bytes, transferred) and the tree to train.
    pub fn open(&self, name: &str, bytes: &[u8], tree: TreeChoice) {
        let request = Request::Open {
            name: name.into(),
            tree,
        };
        let Ok(message) = serde_wasm_bindgen::to_value(&request) else {
            return;
        };
        let array = js_sys::Uint8Array::from(bytes);
        let _ = js_sys::Reflect::set(&message, &JsValue::from_str("bytes"), &array);
        self.send(message, Some(js_sys::Array::of1(&array.buffer())));
    }

    /// Starts over with `tree` on the open pool.
    pub fn model(&self, tree: TreeChoice) {
        if let Ok(message) = serde_wasm_bindgen::to_value(&Request::Model { tree }) {
            self.send(message, None);
        }
    }

    /// Sends the answers so far.
    pub fn labels(&self, labels: &[HumanLabel], info: &LabellingInfo) {
        let request = Request::Labels {
            labels: labels.to_vec(),
            info: info.clone(),
        };
        if let Ok(message) = serde_wasm_bindgen::to_value(&request) {
            self.send(message, None);
        }
    }
}

impl Drop for LabelWorker {
    fn drop(&mut self) {
        self.worker.terminate();
    }
}
