//! The label tab as the label service's client, the part that is pure: the answers waiting to
//! be sent (the outbox, kept in the browser until the service acknowledges each), how a label
//! of the tab's session becomes the service's answer, and what each reply means for the
//! answer it was about. The browser side (fetch, IndexedDB) is [`crate::label::service_io`].

use ddt_learn::dataset::human::HumanLabel;
use serde::{Deserialize, Serialize};

/// Pairs asked for at once: what the tab can label offline before it needs the service again.
pub const BATCH: usize = 24;

/// An answer on its way to the service.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outgoing {
    /// The id this browser gave it (a retry sends the same one: the service stores it once).
    pub client_id: String,
    /// The pool pair.
    pub pair: usize,
    /// `left`, `right` or `equal`: the key pressed.
    pub answer: String,
    /// The pair's `b` was on the left.
    pub shown_swapped: bool,
    /// From showing the pair to the answer, ms.
    pub took_ms: i64,
    /// When it was given (ms since the epoch).
    pub given_ms: f64,
}

/// The answers not yet acknowledged, oldest first.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Outbox {
    /// Waiting answers.
    pub waiting: Vec<Outgoing>,
    /// Answers the service has acknowledged (this browser's count).
    pub acknowledged: usize,
}

impl Outbox {
    /// Adds an answer.
    pub fn push(&mut self, o: Outgoing) {
        self.waiting.push(o);
    }

    /// Removes the answer the service acknowledged.
    pub fn acknowledged(&mut self, client_id: &str) {
        let before = self.waiting.len();
        self.waiting.retain(|o| o.client_id != client_id);
        self.acknowledged += before - self.waiting.len();
    }

    /// Removes the answer the service refused for good (it is not counted as stored).
    pub fn dropped(&mut self, client_id: &str) {
        self.waiting.retain(|o| o.client_id != client_id);
    }

    /// Takes back the newest waiting answer about `pair` (an undo before it was sent); false
    /// when it was sent already.
    pub fn withdraw(&mut self, pair: usize) -> bool {
        match self.waiting.iter().rposition(|o| o.pair == pair) {
            Some(k) => {
                self.waiting.remove(k);
                true
            }
            None => false,
        }
    }
}

/// The service's answer for `label` of the tab's session, whose pair `k` is pool pair
/// `source_pairs[k]`; None for a pair the batch does not have.
pub fn outgoing(
    label: &HumanLabel,
    source_pairs: &[usize],
    client_id: String,
    took_ms: i64,
) -> Option<Outgoing> {
    let pair = *source_pairs.get(label.pair)?;
    // label = P(b better); b is on the left when swapped.
    let answer = if label.label == 0.5 {
        "equal"
    } else if (label.label > 0.5) == label.swapped {
        "left"
    } else {
        "right"
    };
    Some(Outgoing {
        client_id,
        pair,
        answer: answer.into(),
        shown_swapped: label.swapped,
        took_ms: took_ms.clamp(0, 86_400_000),
        given_ms: label.at_ms,
    })
}

/// What to do with a sent answer, from the reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sent {
    /// Stored (now or before): out of the outbox.
    Stored,
    /// Refused for good (the message says why): out of the outbox, and the person is told.
    Refused(String),
    /// Not stored, try again later (no connection, or the service could not store it).
    Keep(String),
}

/// The meaning of a reply: `status` None when no reply came (offline, the service down).
pub fn sent(status: Option<u16>, body: &str) -> Sent {
    let message = || {
        serde_json::from_str::<serde_json::Value>(body)
            .ok()
            .and_then(|v| v["error"].as_str().map(str::to_string))
            .unwrap_or_else(|| body.chars().take(200).collect())
    };
    match status {
        None => Sent::Keep("the service is unreachable".into()),
        Some(200 | 201) => Sent::Stored,
        Some(s) if s >= 500 => Sent::Keep(format!(
            "the service could not store it ({s}): {}",
            message()
        )),
        // 401 / 403: this token may not; 400 / 409: an answer the service will never take.
        Some(s) => Sent::Refused(format!("answer refused ({s}): {}", message())),
    }
}

/// The status line: connection and what is waiting.
pub fn status_line(online: bool, waiting: usize, acknowledged: usize) -> String {
    match (online, waiting) {
        (true, 0) => format!("connected: all {acknowledged} answers stored by the service"),
        (true, n) => format!("connected: sending {n} answers ({acknowledged} stored)"),
        (false, n) => format!(
            "offline: {n} answers kept in this browser, sent when the service is back ({acknowledged} stored)"
        ),
    }
}
