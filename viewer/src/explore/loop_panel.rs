//! Stepping through an RLHF loop's rounds (`?loop=URL`): a slider (its arrow keys too) and the
//! `[` / `]` keys pick a round; its tree replaces the shown one keeping the input, so the same
//! state's routing, rewards and CartPole's preferred lean change round by round beside the
//! agent's returns and the labels that round added ([`crate::loop_rounds`]).

use std::sync::Arc;

use leptos::prelude::*;
use leptos::task::spawn_local;

use crate::load::loading::fetch_text;
use crate::loop_rounds::{parse_rounds, stepped, Round};
use crate::state::AppState;

/// The loop run being shown.
#[derive(Clone, Copy)]
pub struct LoopRounds {
    /// Its rounds, once loaded.
    pub rounds: RwSignal<Option<Arc<Vec<Round>>>>,
    /// The round shown.
    pub current: RwSignal<usize>,
    /// The bundle's URL.
    pub url: RwSignal<Option<String>>,
}

impl LoopRounds {
    /// Nothing loaded.
    pub fn new() -> Self {
        Self {
            rounds: RwSignal::new(None),
            current: RwSignal::new(0),
            url: RwSignal::new(None),
        }
    }

    /// Shows round `k` (its tree replaces the shown one, the input kept).
    pub fn show(&self, state: AppState, k: usize) {
        let Some(rounds) = self.rounds.get_untracked() else {
            return;
        };
        let Some(r) = rounds.get(k) else { return };
        self.current.set(k);
        let name = format!(
            "{} (round {})",
            self.url.get_untracked().unwrap_or_default(),
            r.record.round
        );
        state.show_trained(&name, r.tree.clone());
    }
}

impl Default for LoopRounds {
    fn default() -> Self {
        Self::new()
    }
}

/// Fetches the bundle at `url` and shows its first round.
pub fn open(state: AppState, loops: LoopRounds, url: String) {
    spawn_local(async move {
        let parsed = fetch_text(&url).await.and_then(|t| parse_rounds(&t));
        match parsed {
            Ok(rounds) => {
                let first = rounds[0].tree.clone();
                loops.rounds.set(Some(Arc::new(rounds)));
                loops.url.set(Some(url.clone()));
                state.install(&format!("{url} (round 0)"), None, (*first).clone());
                loops.current.set(0);
            }
            Err(e) => state.error.set(Some(format!("{url}: {e}"))),
        }
    });
    let handle = window_event_listener(leptos::ev::keydown, move |ev| {
        let step = match ev.key().as_str() {
            "[" => -1,
            "]" => 1,
            _ => return,
        };
        let n = loops
            .rounds
            .with_untracked(|r| r.as_ref().map_or(0, |r| r.len()));
        loops.show(state, stepped(loops.current.get_untracked(), step, n));
    });
    std::mem::forget(handle); // for the page's lifetime
}

/// The round picker and the round's numbers; nothing without a loop.
#[component]
pub fn LoopPanel() -> impl IntoView {
    let state = expect_context::<AppState>();
    let loops = expect_context::<LoopRounds>();
    move || {
        let rounds = loops.rounds.get()?;
        let last = rounds.len() - 1;
        let k = loops.current.get().min(last);
        let summary = rounds[k].summary();
        Some(view! {
            <section class="loop-rounds" id="loop-rounds">
                <label>{format!("RLHF loop round {k} of {last} ([ and ] step)")}
                    <input type="range" id="loop-round" min="0" max=last.to_string() step="1" prop:value=k.to_string()
                        on:input=move |ev| {
                            if let Ok(v) = event_target_value(&ev).parse::<usize>() { loops.show(state, v); }
                        } />
                </label>
                <p id="loop-summary">{summary}</p>
            </section>
        })
    }
}
