//! The label service's outbox in the label tab: every answer of a service's batch gets an id of
//! its own and waits (in IndexedDB) until the service acknowledges it; undo takes back one not
//! yet sent. Offline, sending stops and starts again a while later; a retried answer is stored
//! once. Joining and the batches are [`crate::label::service_batches`].

use leptos::prelude::*;
use leptos::task::spawn_local;

use ddt_learn::dataset::human::HumanLabel;

use crate::label::remote::{outgoing, sent, Sent};
use crate::label::service_io;
use crate::label::state::{Joined, LabelState};

/// Retry interval while the service does not answer, ms.
pub const RETRY_MS: u64 = 1500;

/// The IndexedDB key of an annotator's outbox.
pub fn outbox_key(j: &Joined) -> String {
    format!("annotator-{}", j.annotator)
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
pub fn answered(ls: LabelState, label: &HumanLabel) {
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
        send(ls);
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

/// Sends the outbox, oldest first, until it is empty or the service does not take an answer
/// (then again in a while).
pub fn send(ls: LabelState) {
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
                    set_timeout(move || send(ls), std::time::Duration::from_millis(RETRY_MS));
                    return;
                }
            }
            ls.service.online.set(true);
            keep(ls);
        }
        ls.service.sending.set_value(false);
    });
}
