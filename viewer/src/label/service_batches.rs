//! The label tab as the label service's client (`?invite=TOKEN`, the link the service's admin
//! hands out): join once (the token is kept in this browser), restore the outbox, and open
//! batches of pairs, labelled with the tab's own keys, clips and undo; a batch comes once the
//! one on screen is done and its answers are acknowledged (until then its pairs are still this
//! person's on the service). With nothing left the tab asks again every few seconds: a pool
//! grows by the RLHF loop's rounds. The outbox itself is [`crate::label::service_link`].

use leptos::prelude::*;
use leptos::task::spawn_local;

use crate::label::remote::{sent, Outbox, Sent, BATCH};
use crate::label::service_io;
use crate::label::service_link::{outbox_key, send, RETRY_MS};
use crate::label::state::{Joined, LabelState};
use crate::state::AppState;

/// How often a tab with nothing to label asks the service for new pairs.
const MORE_MS: u64 = 3000;

fn joined_key(invite: &str) -> String {
    format!("ddt-service-join:{invite}")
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
    // Made here, under the page's owner (not inside the task below, which has none).
    watch_batches(ls, app);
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
        send(ls);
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
                ls.service.finished.set(false);
                ls.service.source_pairs.set(pairs);
                crate::label::actions::open_bytes(ls, app, "label service batch", &bytes);
            }
            Ok(None) => {
                // Nothing now; a pool may grow (the RLHF loop's next round): ask again.
                ls.service.online.set(true);
                ls.service.finished.set(true);
                set_timeout(
                    move || next_batch(ls, app),
                    std::time::Duration::from_millis(MORE_MS),
                );
            }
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

/// Opens a batch once joined, and the next whenever the one on screen is done and the outbox
/// is empty.
fn watch_batches(ls: LabelState, app: AppState) {
    Effect::new(move |_| {
        let batch_done = ls.pool.with(Option::is_none)
            || ls
                .session
                .with(|s| s.as_ref().is_none_or(|s| s.current.is_none()));
        let wanted = ls.service.joined.with(Option::is_some)
            && batch_done
            && ls.service.outbox.with(|b| b.waiting.is_empty())
            && !ls.service.finished.get();
        if wanted {
            next_batch(ls, app);
        }
    });
}
