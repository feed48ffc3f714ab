//! Work that would block the page, done in pieces between frames: a value per key (a node's
//! thumbnail, a snippet state's reward) for one generation (one tree), computed in later tasks
//! of the page right after a frame is drawn, at most [`PIECE_MS`] per frame for all stores
//! together ([`FrameBudget`]): several stores whose pieces ran back to back, each in its own
//! task, once held a frame for 50-80 ms (Chromium draws between tasks only when it chooses).
//! Until a key's value exists, the value it had under an earlier generation stays readable (a
//! tree that learns keeps showing its previous pictures instead of blanks).
//!
//! [`LazyStore`] and [`FrameBudget`] are the bookkeeping (plain data, tested natively); [`Lazy`]
//! runs it on the page.

use std::collections::{HashMap, HashSet, VecDeque};
use std::hash::Hash;
use std::sync::Arc;

use leptos::prelude::*;
use wasm_bindgen::{closure::Closure, JsCast, JsValue};

/// Milliseconds of background work per frame, all stores together (a job that has started
/// finishes, so a frame's pieces can run a job's length over it).
pub const PIECE_MS: f64 = 10.0;

/// The background work done since a frame was drawn, so that all stores together stay within
/// [`PIECE_MS`] per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameBudget {
    /// The frame's timestamp (`requestAnimationFrame`'s, the same for every callback of one
    /// frame).
    frame: f64,
    used: f64,
}

impl Default for FrameBudget {
    fn default() -> Self {
        Self {
            frame: f64::NEG_INFINITY,
            used: 0.0,
        }
    }
}

impl FrameBudget {
    /// Milliseconds left for work after the frame stamped `frame` (a new frame starts with
    /// [`PIECE_MS`]).
    pub fn left(&mut self, frame: f64) -> f64 {
        if frame != self.frame {
            *self = Self { frame, used: 0.0 };
        }
        (PIECE_MS - self.used).max(0.0)
    }

    /// Counts `ms` of work against the current frame.
    pub fn spend(&mut self, ms: f64) {
        self.used += ms;
    }
}

thread_local! {
    static BUDGET: std::cell::Cell<FrameBudget> = std::cell::Cell::new(FrameBudget::default());
}

/// Resolves with the timestamp of the next frame, in its `requestAnimationFrame` callback
/// (at once, with `now_ms()`, where there is no window).
pub async fn next_frame() -> f64 {
    let promise = js_sys::Promise::new(&mut |resolve, _| {
        let on_time = resolve.clone();
        let on_frame = Closure::once_into_js(move |t: f64| {
            let _ = on_time.call1(&JsValue::NULL, &JsValue::from_f64(t));
        });
        let asked = web_sys::window()
            .and_then(|w| w.request_animation_frame(on_frame.unchecked_ref()).ok());
        if asked.is_none() {
            let _ = resolve.call1(&JsValue::NULL, &JsValue::from_f64(now_ms()));
        }
    });
    wasm_bindgen_futures::JsFuture::from(promise)
        .await
        .ok()
        .and_then(|t| t.as_f64())
        .unwrap_or_else(now_ms)
}

/// Waits until a frame has been drawn and some of its [`PIECE_MS`] is left; returns the
/// milliseconds left. The work runs in a task after the frame's drawing, not in its callback.
async fn piece_slot() -> f64 {
    loop {
        let frame = next_frame().await;
        next_task().await;
        let left = BUDGET.with(|b| {
            let mut budget = b.get();
            let left = budget.left(frame);
            b.set(budget);
            left
        });
        if left > 0.0 {
            return left;
        }
    }
}

/// Counts `ms` of background work against the current frame.
fn spend(ms: f64) {
    BUDGET.with(|b| {
        let mut budget = b.get();
        budget.spend(ms);
        b.set(budget);
    });
}

/// `performance.now()`, ms.
pub fn now_ms() -> f64 {
    web_sys::window()
        .and_then(|w| w.performance())
        .map_or(0.0, |p| p.now())
}

/// Resolves in a later task of the page (a message to itself: unlike a zero timeout, not
/// clamped to 4 ms when chained), so the browser may draw a frame first.
pub async fn next_task() {
    let promise = js_sys::Promise::new(&mut |resolve, _| {
        let Ok(channel) = web_sys::MessageChannel::new() else {
            let _ = resolve.call0(&JsValue::NULL);
            return;
        };
        let port = channel.port1();
        let on_message = Closure::once_into_js(move || {
            let _ = resolve.call0(&JsValue::NULL);
        });
        port.set_onmessage(Some(on_message.unchecked_ref()));
        let _ = channel.port2().post_message(&JsValue::NULL);
    });
    let _ = wasm_bindgen_futures::JsFuture::from(promise).await;
}

/// A generation compared by identity: the same `Arc`, not an equal value (the store holds the
/// `Arc`, so a later one cannot reuse its address).
#[derive(Debug)]
pub struct Same<T>(pub Arc<T>);

impl<T> Clone for Same<T> {
    fn clone(&self) -> Self {
        Self(self.0.clone())
    }
}

impl<T> PartialEq for Same<T> {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// A job that computes one key's value.
pub type Job<V> = Box<dyn FnOnce() -> V>;

/// Values by key for the current generation, the latest values of earlier ones, and the
/// queue of keys still to compute.
pub struct LazyStore<G, K, V> {
    generation: Option<G>,
    fresh: HashMap<K, V>,
    previous: HashMap<K, V>,
    queued: HashSet<K>,
    queue: VecDeque<(K, Job<V>)>,
    /// Whether the values of an older generation may stand in for a newer one's.
    keeps: fn(&G, &G) -> bool,
}

impl<G: PartialEq + Clone, K: Hash + Eq + Clone, V: Clone> LazyStore<G, K, V> {
    /// An empty store; `keeps(old, new)` says whether `old`'s values may stand in for `new`'s
    /// until those are computed (for example: a tree of the same shape).
    pub fn new(keeps: fn(&G, &G) -> bool) -> Self {
        Self {
            generation: None,
            fresh: HashMap::new(),
            previous: HashMap::new(),
            queued: HashSet::new(),
            queue: VecDeque::new(),
            keeps,
        }
    }

    /// Makes `g` the current generation: its values start empty, the queue is dropped, and
    /// the older values stay as stand-ins when [`Self::new`]'s rule allows.
    fn switch_to(&mut self, g: &G) {
        if self.generation.as_ref() == Some(g) {
            return;
        }
        let keep = self
            .generation
            .as_ref()
            .is_some_and(|old| (self.keeps)(old, g));
        if keep {
            self.previous.extend(self.fresh.drain());
        } else {
            self.previous.clear();
            self.fresh.clear();
        }
        self.queue.clear();
        self.queued.clear();
        self.generation = Some(g.clone());
    }

    /// `key`'s value under `g`; when it has none, `job` is queued (once per key) and `None`
    /// returned. Returns whether a job was queued, too.
    pub fn fresh_or_queue(
        &mut self,
        g: &G,
        key: K,
        job: impl FnOnce() -> V + 'static,
    ) -> (Option<V>, bool) {
        self.switch_to(g);
        if let Some(v) = self.fresh.get(&key) {
            return (Some(v.clone()), false);
        }
        if !self.queued.insert(key.clone()) {
            return (None, false);
        }
        self.queue.push_back((key, Box::new(job)));
        (None, true)
    }

    /// The latest value `key` had under an earlier generation that may stand in for this one.
    pub fn previous(&self, key: &K) -> Option<V> {
        self.previous.get(key).cloned()
    }

    /// The next job of the current generation, with its key.
    pub fn next_job(&mut self) -> Option<(G, K, Job<V>)> {
        let (key, job) = self.queue.pop_front()?;
        Some((self.generation.clone()?, key, job))
    }

    /// Stores a job's value, unless the generation changed while it ran.
    pub fn finish(&mut self, g: &G, key: K, value: V) {
        if self.generation.as_ref() == Some(g) {
            self.queued.remove(&key);
            self.fresh.insert(key, value);
        }
    }

    /// Jobs waiting.
    pub fn pending(&self) -> usize {
        self.queue.len()
    }
}

/// A [`LazyStore`] on the page: reading a missing value queues its job, and the jobs run in
/// pieces after drawn frames (at most [`PIECE_MS`] per frame, all stores together); every
/// finished piece bumps a signal that the readers track, so they draw again.
pub struct Lazy<G: 'static, K: 'static, V: 'static> {
    store: StoredValue<LazyStore<G, K, V>, LocalStorage>,
    running: StoredValue<bool>,
    filled: RwSignal<u64>,
}

impl<G, K, V> Clone for Lazy<G, K, V> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<G, K, V> Copy for Lazy<G, K, V> {}

impl<G, K, V> Lazy<G, K, V>
where
    G: PartialEq + Clone + 'static,
    K: Hash + Eq + Clone + 'static,
    V: Clone + 'static,
{
    /// See [`LazyStore::new`].
    pub fn new(keeps: fn(&G, &G) -> bool) -> Self {
        Self {
            store: StoredValue::new_local(LazyStore::new(keeps)),
            running: StoredValue::new(false),
            filled: RwSignal::new(0),
        }
    }

    /// `key`'s value under `g`, or `None` while `job` waits its turn (the caller is redrawn
    /// when values arrive).
    pub fn fresh(&self, g: &G, key: K, job: impl FnOnce() -> V + 'static) -> Option<V> {
        self.filled.track();
        let (value, queued) = self
            .store
            .try_update_value(|s| s.fresh_or_queue(g, key, job))
            .unwrap_or((None, false));
        if queued && !self.running.get_value() {
            self.running.set_value(true);
            leptos::task::spawn_local(self.run());
        }
        value
    }

    /// See [`LazyStore::previous`].
    pub fn previous(&self, key: &K) -> Option<V> {
        self.store.with_value(|s| s.previous(key))
    }

    /// Runs the queued jobs, a piece after each drawn frame within what is left of its
    /// [`PIECE_MS`], until none is left.
    async fn run(self) {
        loop {
            let budget = piece_slot().await;
            let start = now_ms();
            let mut done = 0;
            while let Some((g, key, job)) = self.store.try_update_value(|s| s.next_job()).flatten()
            {
                let value = job();
                self.store.update_value(|s| s.finish(&g, key, value));
                done += 1;
                if now_ms() - start >= budget {
                    break;
                }
            }
            spend(now_ms() - start);
            if done > 0 {
                self.filled.update(|n| *n += 1);
            }
            if self.store.with_value(LazyStore::pending) == 0 {
                self.running.set_value(false);
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same_parity(a: &u32, b: &u32) -> bool {
        a % 2 == b % 2
    }

    #[test]
    fn the_frame_budget_is_shared_and_starts_again_with_each_frame() {
        let mut b = FrameBudget::default();
        assert_eq!(b.left(16.0), PIECE_MS);
        b.spend(6.0);
        assert_eq!(
            b.left(16.0),
            PIECE_MS - 6.0,
            "a second store sees the first's work"
        );
        b.spend(7.0);
        assert_eq!(b.left(16.0), 0.0, "over budget: wait for the next frame");
        assert_eq!(b.left(32.7), PIECE_MS, "the next frame starts afresh");
    }

    #[test]
    fn a_key_is_queued_once_and_its_value_kept_for_its_generation() {
        let mut s = LazyStore::<u32, usize, String>::new(same_parity);
        assert_eq!(s.fresh_or_queue(&1, 7, || "a".into()), (None, true));
        assert_eq!(s.fresh_or_queue(&1, 7, || "b".into()), (None, false));
        let (g, k, job) = s.next_job().unwrap();
        assert!(s.next_job().is_none(), "the second request queued nothing");
        s.finish(&g, k, job());
        assert_eq!(
            s.fresh_or_queue(&1, 7, || "c".into()),
            (Some("a".into()), false)
        );
    }

    #[test]
    fn a_new_generation_recomputes_and_keeps_older_values_only_when_allowed() {
        let mut s = LazyStore::<u32, usize, &'static str>::new(same_parity);
        s.fresh_or_queue(&1, 0, || "one");
        let (g, k, job) = s.next_job().unwrap();
        s.finish(&g, k, job());
        // Generation 3 keeps generation 1's value as a stand-in and queues its own.
        assert_eq!(s.fresh_or_queue(&3, 0, || "three"), (None, true));
        assert_eq!(s.previous(&0), Some("one"));
        // A job of 3 that finishes after the switch to 5 is dropped; 5 still has 1's value.
        let (g, k, job) = s.next_job().unwrap();
        s.fresh_or_queue(&5, 1, || "five");
        s.finish(&g, k, job());
        assert_eq!(s.fresh_or_queue(&5, 0, || "five"), (None, true));
        assert_eq!(s.previous(&0), Some("one"));
        assert_eq!(
            s.pending(),
            2,
            "3's queue went with it; 5 queued keys 1 and 0"
        );
        // An even generation may not use odd ones' values.
        s.fresh_or_queue(&2, 0, || "two");
        assert_eq!(s.previous(&0), None);
        assert_eq!(s.pending(), 1);
    }
}
