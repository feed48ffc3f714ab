//! The label tab as the label service's client (`?invite=TOKEN`, the link the service's admin
//! hands out): join once (the token is kept in this browser), ask for a batch of pairs and
//! label them with the tab's own keys, clips and undo; every answer gets an id of its own and
//! waits in the outbox (IndexedDB) until the service acknowledges it. Offline, the tab says so,
//! keeps labelling the batch, and sends the outbox when the service answers again; a retried
//! answer is stored once.

use leptos::prelude::*;
use leptos::task::spawn_local;
use serde::{Deserialize, Serialize};

use ddt_learn::dataset::human::HumanLabel;

use crate::label::remote::{outgoing, sent, Outbox, Sent, BATCH};
use crate::label::service_io;
use crate::label::state::LabelState;
use crate::state::AppState;

/// Retry interval while the service does not answer, ms.
const RETRY_MS: u64 = 1500;

/// What joining gave this browser.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joined {
    /// The annotator's token.
    pub token: String,
    /// Their id.
    pub annotator: i64,
    /// Their name.
    pub name: String,
}

/// The client's signals.
#[derive(Clone, Copy)]
pub struct ServiceLink {
    /// Joined (None: the tab labels a file, not for a service).
    pub joined: RwSignal<Option<Joined>>,
    /// Pool pair of each pair of the batch on screen.
    pub source_pairs: RwSignal<Vec<usize>>,
    /// Answers not yet acknowledged.
    pub outbox: RwSignal<Outbox>,
    /// The service answered the last request.
    pub online: RwSignal<bool>,
    /// The service has nothing more for this person.
    pub finished: RwSignal<bool>,
    sending: StoredValue<bool>,
    saving: StoredValue<(bool, bool)>,
    fetching: StoredValue<bool>,
    /// When the pair on screen was shown (ms since the epoch).
    pub shown_at: StoredValue<f64>,
}

impl ServiceLink {
    /// Not joined.
    pub fn new() -> Self {
        Self {
            joined: RwSignal::new(None),
            source_pairs: RwSignal::new(Vec::new()),
            outbox: RwSignal::new(Outbox::default()),
            online: RwSignal::new(true),
            finished: RwSignal::new(false),
            sending: StoredValue::new(false),
            saving: StoredValue::new((false, false)),
            fetching: StoredValue::new(false),
            shown_at: StoredValue::new(0.0),
        }
    }
}

impl Default for ServiceLink {
    fn default() -> Self {
        Self::new()
    }
}

fn joined_key(invite: &str) -> String {
    format!("ddt-service-join:{invite}")
}

fn outbox_key(j: &Joined) -> String {
    format!("annotator-{}", j.annotator)
}

async fn join(invite: &str) -> Result<Joined, String> {
    let storage = web_sys::window().and_then(|w| w.local_storage().ok().flatten());
    let stored = storage
        .as_ref()
        .and_then(|s| s.get_item(&joined_key(invite)).ok().flatten());
    if let Some(j) = stored.and_then(|t| serde_json::from_str::<Joined>(&t).ok()) {
        return Ok(j);
    }
    let body = serde_json::json!({ "invite": invite }).to_string();
    let (status, bytes) = service_io::request("POST", "/api/join", None, Some(&body)).await?;
    let text = String::from_utf8_lossy(&bytes);
    if status != 201 {
        return Err(match sent(Some(status), &text) {
            Sent::Refused(m) | Sent::Keep(m) => m,
            Sent::Stored => text.into_owned(),
        });
    }
    let j: Joined = serde_json::from_str(&text).map_err(|e| format!("join: {e}"))?;
    if let Some(s) = storage {
        let _ = s.set_item(
            &joined_key(invite),
            &serde_json::to_string(&j).unwrap_or_default(),
        );
    }
    Ok(j)
}

/// Joins with `invite`, restores the outbox, sends it, and opens the first batch.
pub fn start(ls: LabelState, app: AppState, invite: String) {
    spawn_local(async move {
        let j = match join(&invite).await {
            Ok(j) => j,
            Err(e) => {
                return ls
                    .message
                    .set(Some(format!("joining the label service: {e}")))
            }
        };
        ls.labeller.set(j.name.clone());
        match service_io::load(&outbox_key(&j)).await {
            Ok(Some(text)) => {
                if let Ok(b) = serde_json::from_str::<Outbox>(&text) {
                    ls.service.outbox.set(b);
                }
            }
            Ok(None) => {}
            Err(e) => ls
                .message
                .set(Some(format!("the outbox in this browser: {e}"))),
        }
        ls.service.joined.set(Some(j));
        send(ls, app);
        next_batch(ls, app);
    });
}

/// Asks the service for the next batch and opens it (retried while the service is away).
pub fn next_batch(ls: LabelState, app: AppState) {
    let Some(j) = ls.service.joined.get_untracked() else {
        return;
    };
    if ls.service.fetching.get_value() {
        return;
    }
    ls.service.fetching.set_value(true);
    spawn_local(async move {
        let got = fetch_batch(&j.token).await;
        ls.service.fetching.set_value(false);
        match got {
            Ok(Some((pairs, bytes))) => {
                ls.service.online.set(true);
                ls.service.source_pairs.set(pairs);
                crate::label::actions::open_bytes(ls, app, "label service batch", &bytes);
            }
            Ok(None) => ls.service.finished.set(true),
            Err(e) => {
                ls.service.online.set(false);
                ls.message
                    .set(Some(format!("waiting for the label service: {e}")));
                set_timeout(
                    move || next_batch(ls, app),
                    std::time::Duration::from_millis(RETRY_MS),
                );
            }
        }
    });
}

async fn fetch_batch(token: &str) -> Result<Option<(Vec<usize>, Vec<u8>)>, String> {
    let (status, bytes) = service_io::request(
        "GET",
        &format!("/api/next?count={BATCH}"),
        Some(token),
        None,
    )
    .await?;
    if status != 200 {
        return Err(format!(
            "/api/next: {status} {}",
            String::from_utf8_lossy(&bytes)
        ));
    }
    let next: serde_json::Value = serde_json::from_slice(&bytes).map_err(|e| e.to_string())?;
    let pairs: Vec<usize> = next["pairs"]
        .as_array()
        .map(|v| {
            v.iter()
                .filter_map(|p| p["pair"].as_u64().map(|p| p as usize))
                .collect()
        })
        .unwrap_or_default();
    if pairs.is_empty() {
        return Ok(None);
    }
    let ids: Vec<String> = pairs.iter().map(usize::to_string).collect();
    let (status, file) = service_io::request(
        "GET",
        &format!("/api/pairs?ids={}", ids.join(",")),
        Some(token),
        None,
    )
    .await?;
    if status != 200 {
        return Err(format!(
            "/api/pairs: {status} {}",
            String::from_utf8_lossy(&file)
        ));
    }
    Ok(Some((pairs, file)))
}

fn client_id(annotator: i64) -> String {
    let r = |_| format!("{:08x}", (js_sys::Math::random() * 4_294_967_296.0) as u64);
    let parts: Vec<String> = (0..3).map(r).collect();
    format!(
        "a{annotator}-{}-{}",
        js_sys::Date::now() as u64,
        parts.join("")
    )
}

/// Queues the answer `label` of the batch on screen, keeps it, and sends it.
pub fn answered(ls: LabelState, app: AppState, label: &HumanLabel) {
    let Some(j) = ls.service.joined.get_untracked() else {
        return;
    };
    let took = (label.at_ms - ls.service.shown_at.get_value()) as i64;
    let o = ls
        .service
        .source_pairs
        .with_untracked(|s| outgoing(label, s, client_id(j.annotator), took));
    if let Some(o) = o {
        ls.service.outbox.update(|b| b.push(o));
        keep(ls);
        send(ls, app);
    }
}

/// An undo of `label`: takes it out of the outbox if it was not sent; says so if it was.
pub fn undone(ls: LabelState, label: &HumanLabel) {
    if ls.service.joined.get_untracked().is_none() {
        return;
    }
    let pair = ls
        .service
        .source_pairs
        .with_untracked(|s| s.get(label.pair).copied());
    let Some(pair) = pair else {
        return;
    };
    let mut withdrawn = false;
    ls.service.outbox.update(|b| withdrawn = b.withdraw(pair));
    if withdrawn {
        keep(ls);
    } else {
        ls.message.set(Some(format!(
            "pool pair {pair}'s answer was stored by the service already: it keeps the first answer"
        )));
    }
}

/// Writes the outbox to IndexedDB (one write at a time, the latest state last).
fn keep(ls: LabelState) {
    let Some(j) = ls.service.joined.get_untracked() else {
        return;
    };
    let (busy, _) = ls.service.saving.get_value();
    if busy {
        ls.service.saving.set_value((true, true));
        return;
    }
    ls.service.saving.set_value((true, false));
    spawn_local(async move {
        loop {
            let text = ls
                .service
                .outbox
                .with_untracked(|b| serde_json::to_string(b).unwrap_or_default());
            if let Err(e) = service_io::save(&outbox_key(&j), &text).await {
                ls.message
                    .set(Some(format!("keeping the answers in this browser: {e}")));
            }
            let (_, again) = ls.service.saving.get_value();
            if !again {
                break;
            }
            ls.service.saving.set_value((true, false));
        }
        ls.service.saving.set_value((false, false));
    });
}

/// The batch on screen has no pair left: once the outbox is empty (its pairs are still this
/// person's on the service until then), the next batch.
pub fn batch_done(ls: LabelState, app: AppState) {
    if ls.service.joined.get_untracked().is_some()
        && ls.service.outbox.with_untracked(|b| b.waiting.is_empty())
    {
        next_batch(ls, app);
    }
}

fn batch_open(ls: LabelState) -> bool {
    ls.session
        .with_untracked(|s| s.as_ref().is_some_and(|s| s.current.is_some()))
}

/// Sends the outbox, oldest first, until it is empty or the service does not take an answer
/// (then again in a while); an empty outbox after a finished batch brings the next one.
pub fn send(ls: LabelState, app: AppState) {
    let Some(j) = ls.service.joined.get_untracked() else {
        return;
    };
    if ls.service.sending.get_value() {
        return;
    }
    ls.service.sending.set_value(true);
    spawn_local(async move {
        while let Some(o) = ls
            .service
            .outbox
            .with_untracked(|b| b.waiting.first().cloned())
        {
            let body =
                serde_json::json!({ "client_id": o.client_id, "pair": o.pair, "answer": o.answer,
                "shown_swapped": o.shown_swapped, "took_ms": o.took_ms })
                .to_string();
            let reply =
                service_io::request("POST", "/api/answers", Some(&j.token), Some(&body)).await;
            let verdict = match &reply {
                Ok((status, bytes)) => sent(Some(*status), &String::from_utf8_lossy(bytes)),
                Err(_) => sent(None, ""),
            };
            match verdict {
                Sent::Stored => ls.service.outbox.update(|b| b.acknowledged(&o.client_id)),
                Sent::Refused(m) => {
                    ls.service.outbox.update(|b| b.dropped(&o.client_id));
                    ls.message.set(Some(m));
                }
                Sent::Keep(m) => {
                    ls.service.online.set(reply.is_ok());
                    if reply.is_ok() {
                        ls.message.set(Some(m));
                    }
                    ls.service.sending.set_value(false);
                    set_timeout(
                        move || send(ls, app),
                        std::time::Duration::from_millis(RETRY_MS),
                    );
                    return;
                }
            }
            ls.service.online.set(true);
            keep(ls);
        }
        ls.service.sending.set_value(false);
        if !batch_open(ls) && ls.pool.with_untracked(Option::is_some) {
            next_batch(ls, app);
        }
    });
}
