//! The label tab's line about the label service (shown with `?invite=`): who labels, whether
//! the service answers, and how many answers wait in this browser. Hooks for tests on
//! `#service-status`: `data-online`, `data-waiting`, `data-acknowledged`, `data-finished`.

use leptos::prelude::*;

use crate::label::remote::status_line;
use crate::label::state::LabelState;

/// The status line, when the tab labels for a service.
#[component]
pub fn ServiceStatus() -> impl IntoView {
    let ls = expect_context::<LabelState>();
    let s = ls.service;
    move || {
        let j = s.joined.get()?;
        let (waiting, acknowledged) = s.outbox.with(|b| (b.waiting.len(), b.acknowledged));
        let online = s.online.get();
        let finished = s.finished.get() && waiting == 0;
        let line = if finished {
            format!("the label service has no more pairs for {} now: thank you ({acknowledged} answers stored); new pairs open here when they come", j.name)
        } else {
            format!(
                "{} for the label service: {}",
                j.name,
                status_line(online, waiting, acknowledged)
            )
        };
        Some(view! {
            <p id="service-status" class:offline=!online
                data-online=online.to_string() data-waiting=waiting.to_string()
                data-acknowledged=acknowledged.to_string() data-finished=finished.to_string()>{line}</p>
        })
    }
}
