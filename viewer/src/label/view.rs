//! The label tab: the two snippets of a pair side by side, the answer buttons and keys
//! (Left / Right arrow, Down or `=` for equally good, `s` skip, Backspace undo), progress,
//! the tree learning from the answers, and the files in and out. Hooks for tests on the root:
//! `data-pair-index`, `data-source-pair` (the pool pair, for a label service's batch),
//! `data-swapped` (b on the left), `data-left-snippet`, `data-right-snippet`, `data-labelled`,
//! `data-agreement` (percent, once a tree exists: on the held-out answers that pick its epoch),
//! `data-foresight` (percent of the decided answers the tree on screen predicted before
//! training on them, once there are any), `data-update-ms` (last answer to updated
//! tree view), `data-trees-shown` (trees shown so far), `data-longest-slice-ms` and
//! `data-longest-publish-ms` (the longest training slice on the page's thread, 0 while the
//! label worker trains, and the longest tree update).

use ddt_learn::query::QueryStrategy;
use leptos::prelude::*;

use crate::label::actions::{self as actions, Action, BUNDLED_POOLS};
use crate::label::session::{Choice, Progress};
use crate::label::snippet_view::{Side, SnippetView};
use crate::label::state::LabelState;
use crate::label::training::{LeafChoice, TreeChoice, MAX_DEPTH, PENALTY_LAMBDA};
use crate::state::AppState;

/// The action a key stands for.
pub fn key_action(key: &str) -> Option<Action> {
    Some(match key {
        "ArrowLeft" => Action::Answer(Choice::Left),
        "ArrowRight" => Action::Answer(Choice::Right),
        "ArrowDown" | "=" => Action::Answer(Choice::Equal),
        "s" | "S" => Action::Skip,
        "Backspace" => Action::Undo,
        _ => return None,
    })
}

/// Keys act while the label tab is shown, except when typing in a field.
fn listen_to_keys(ls: LabelState, app: AppState) {
    let handle = window_event_listener(leptos::ev::keydown, move |ev| {
        if !ls.active.get_untracked() || ev.ctrl_key() || ev.meta_key() || ev.alt_key() {
            return;
        }
        let typing = ev
            .target()
            .and_then(|t| wasm_bindgen::JsCast::dyn_into::<web_sys::Element>(t).ok())
            .is_some_and(|e| matches!(e.tag_name().as_str(), "INPUT" | "SELECT" | "TEXTAREA"));
        if typing {
            return;
        }
        if let Some(a) = key_action(&ev.key()) {
            ev.prevent_default();
            actions::act(ls, app, a);
        }
    });
    on_cleanup(move || handle.remove());
}

/// Advances the clips at 50 steps per second times the speed.
fn play_clips(ls: LabelState) {
    let handle = set_interval_with_handle(
        move || {
            if ls.active.get_untracked() && ls.playback.playing.get_untracked() {
                ls.playback
                    .frame
                    .update(|f| *f += ls.playback.speed.get_untracked());
            }
        },
        std::time::Duration::from_millis(20),
    );
    if let Ok(h) = handle {
        on_cleanup(move || h.clear());
    }
}

/// Where pools come from: the bundled ones, a file, the labeller's name, the strategy.
#[component]
fn PoolSources() -> impl IntoView {
    let ls = expect_context::<LabelState>();
    let app = expect_context::<AppState>();
    let bundled = BUNDLED_POOLS
        .iter()
        .map(|(name, url)| {
            let url = url.to_string();
            view! { <button on:click=move |_| actions::open_url(ls, app, url.clone())>{*name}</button> }
        })
        .collect_view();
    let strategy = move || {
        ls.session
            .with(|s| s.as_ref().map_or("uncertain", |s| s.strategy.name()))
    };
    view! {
        <div class="label-sources">
            {bundled}
            <label class="button">"open a dataset file…"
                <input type="file" id="pool-file" accept=".safetensors" on:change=move |ev| {
                    let input: web_sys::HtmlInputElement = event_target(&ev);
                    if let Some(f) = input.files().and_then(|f| f.get(0)) { actions::open_file(ls, app, f); }
                    input.set_value("");
                } />
            </label>
            <label>"your name "<input type="text" id="labeller" prop:value=move || ls.labeller.get()
                on:input=move |ev| ls.labeller.set(event_target_value(&ev)) /></label>
            <TreeChoiceControls />
            <label>"next pair "<select id="strategy" prop:value=strategy on:change=move |ev| {
                let s = if event_target_value(&ev) == "random" { QueryStrategy::Random } else { QueryStrategy::Uncertain };
                ls.session.update(|x| if let Some(x) = x.as_mut() { x.strategy = s });
                if let Some(Err(e)) = ls.session.with_untracked(|x| x.as_ref().map(crate::label::storage::save)) { ls.message.set(Some(e)); }
            }>
                <option value="uncertain">"most uncertain (after 10 random)"</option>
                <option value="random">"random"</option>
            </select></label>
        </div>
    }
}

/// The tree that learns: depth, leaves and the routing penalty (each the environment's by
/// default); a change starts it over on the same answers.
#[component]
fn TreeChoiceControls() -> impl IntoView {
    let ls = expect_context::<LabelState>();
    let app = expect_context::<AppState>();
    let change = move |f: &dyn Fn(&mut TreeChoice)| {
        let mut choice = ls.tree_choice.get_untracked();
        f(&mut choice);
        actions::set_tree_choice(ls, app, choice);
    };
    view! {
        <label>"tree depth "<select id="tree-depth" on:change=move |ev| {
            let depth = event_target_value(&ev).parse().ok();
            change(&|c| c.depth = depth);
        }>
            <option value="" selected>"the environment's (CartPole, MNIST 0-3, Atari: 2)"</option>
            {(1..=MAX_DEPTH).map(|d| view! { <option value=d.to_string()>{d.to_string()}</option> }).collect_view()}
        </select></label>
        <label>"leaves "<select id="tree-leaves" on:change=move |ev| {
            let leaves = LeafChoice::from_name(&event_target_value(&ev));
            change(&|c| c.leaves = leaves);
        }>
            <option value="" selected>"the environment's (CartPole: CRL; MNIST, Atari: IL)"</option>
            <option value=LeafChoice::Interpolation.name()>"IL (a reward between the lowest and highest)"</option>
            <option value=LeafChoice::Classes.name()>"CRL (a distribution over reward values)"</option>
        </select></label>
        <label title=format!("Frosst and Hinton's routing penalty, lambda {PENALTY_LAMBDA} (the paper's Atari value)")>
            <input type="checkbox" id="tree-penalty" on:change=move |ev| {
                let on = event_target_checked(&ev);
                change(&|c| c.penalty = on);
            } />" routing penalty"</label>
    }
}

/// Speed, scrubber and play / pause for the clips.
#[component]
fn Playback() -> impl IntoView {
    let ls = expect_context::<LabelState>();
    let longest = move || {
        let pool = ls.pool.get()?;
        let shown = ls.session.with(|s| s.as_ref().and_then(|s| s.current))?;
        let (l, r) = shown.sides(&pool.dataset);
        Some(
            pool.dataset.snippets[l]
                .len
                .max(pool.dataset.snippets[r].len),
        )
    };
    view! {
        <div class="playback">
            <button on:click=move |_| ls.playback.playing.update(|p| *p = !*p)>{move || if ls.playback.playing.get() { "pause" } else { "play" }}</button>
            <select id="speed" on:change=move |ev| ls.playback.speed.set(event_target_value(&ev).parse().unwrap_or(1.0))>
                <option value="0.5">"0.5x"</option>
                <option value="1" selected>"1x (50 steps/s)"</option>
                <option value="2">"2x"</option>
            </select>
            <input type="range" id="scrubber" min="0" max=move || longest().unwrap_or(1).saturating_sub(1)
                prop:value=move || (ls.playback.frame.get() as usize % longest().unwrap_or(1)).to_string()
                on:input=move |ev| { ls.playback.playing.set(false); ls.playback.frame.set(event_target_value(&ev).parse().unwrap_or(0.0)); } />
            <span class="num">{move || longest().map(|n| format!("step {} of {n}", ls.playback.frame.get() as usize % n + 1))}</span>
        </div>
    }
}

/// The answer buttons.
#[component]
fn AnswerButtons() -> impl IntoView {
    let ls = expect_context::<LabelState>();
    let app = expect_context::<AppState>();
    let button = move |text: &'static str, id: &'static str, a: Action| {
        view! { <button id=id on:click=move |_| actions::act(ls, app, a)>{text}</button> }
    };
    view! {
        <div class="answers">
            {button("← left is better", "answer-left", Action::Answer(Choice::Left))}
            {button("equally good (↓ or =)", "answer-equal", Action::Answer(Choice::Equal))}
            {button("right is better →", "answer-right", Action::Answer(Choice::Right))}
            {button("skip (s)", "answer-skip", Action::Skip)}
            {button("undo (⌫)", "answer-undo", Action::Undo)}
        </div>
    }
}

/// The session's progress numbers (tracked: for use in views).
fn progress_now(ls: LabelState) -> Option<Progress> {
    let pool = ls.pool.get()?;
    ls.session
        .with(|s| s.as_ref().map(|s| s.progress(&pool.dataset)))
}

/// Progress and the tree's numbers.
#[component]
fn LabelProgress() -> impl IntoView {
    let ls = expect_context::<LabelState>();
    let progress = move || {
        let p = progress_now(ls)?;
        let rate = p
            .per_minute
            .map_or(String::new(), |r| format!(", {r:.0} per minute"));
        Some(format!(
            "{} labelled ({} held out), {} skipped, {} to go; left chosen {} times, {} ties{rate}",
            p.labelled, p.held_out, p.skipped, p.remaining, p.left, p.ties
        ))
    };
    let tree = move || {
        let Some(s) = ls.training.status.get() else {
            return "The tree trains from the 10th label on (every 5th label is held out to check it).".to_string();
        };
        let agreement = s
            .agreement
            .map_or("-".into(), |a| format!("{:.1}%", 100.0 * a));
        let state = match (s.running, s.live) {
            (true, true) => "training (shown mid-epoch)",
            (true, false) => "training",
            (false, _) => "trained",
        };
        let foresight = progress_now(ls).and_then(|p| {
            let (agreed, n) = p.foresight;
            p.foresight_percent().map(|f| {
                format!(
                    "; predicted {agreed} of your {n} answers before training on them ({f:.1}%)"
                )
            })
        });
        format!("tree {state} on {} labels ({} epochs): agrees with {agreement} of your held-out labels (they also pick its epoch){}", s.labels, s.epochs, foresight.unwrap_or_default())
    };
    let answers = move || {
        ls.playback.show_answers.get().then(|| {
            ls.training.file_agreement.get().map_or(
                "the file has no labels of its own to compare with".into(),
                |a| {
                    format!(
                        "agrees with {:.1}% of the file's own validation labels",
                        100.0 * a
                    )
                },
            )
        })
    };
    view! {
        <p class="progress" id="label-progress">{progress}</p>
        <p class="progress" id="label-tree-status">{tree}</p>
        <label class="answers-switch"><input type="checkbox" id="show-answers"
            on:change=move |ev| {
                let on = event_target_checked(&ev);
                ls.playback.show_answers.set(on);
                if on { actions::update_file_agreement(ls); }
            } />
            " compare with the file's own labels (the answers)"</label>
        <p class="progress">{answers}</p>
    }
}

/// The label tab.
#[component]
pub fn LabelView() -> impl IntoView {
    let ls = expect_context::<LabelState>();
    let app = expect_context::<AppState>();
    listen_to_keys(ls, app);
    play_clips(ls);
    let shown = move || ls.session.with(|s| s.as_ref().and_then(|s| s.current));
    let sides = move || {
        let pool = ls.pool.get()?;
        Some(shown()?.sides(&pool.dataset))
    };
    let labelled = move || {
        ls.session
            .with(|s| s.as_ref().map_or(0, |s| s.labels.len()))
    };
    let agreement = move || {
        ls.training
            .status
            .get()
            .and_then(|s| s.agreement)
            .map(|a| format!("{:.1}", 100.0 * a))
    };
    let foresight = move || {
        progress_now(ls)?
            .foresight_percent()
            .map(|f| format!("{f:.1}"))
    };
    let done = move || {
        let text = if ls.service.joined.with(Option::is_some) {
            "This batch is labelled: the next comes once the service has its answers."
        } else {
            "Every pair is labelled: download the labels below."
        };
        (ls.pool.with(Option::is_some) && shown().is_none() && !ls.service.finished.get())
            .then(|| view! { <p class="done">{text}</p> })
    };
    view! {
        <section id="label-view" class="label-view"
            data-pair-index=move || shown().map(|s| s.pair.to_string())
            data-source-pair=move || shown().and_then(|s| ls.service.source_pairs.with(|p| p.get(s.pair).map(usize::to_string)))
            data-swapped=move || shown().map(|s| s.swapped.to_string())
            data-left-snippet=move || sides().map(|s| s.0.to_string())
            data-right-snippet=move || sides().map(|s| s.1.to_string())
            data-labelled=move || labelled().to_string()
            data-agreement=agreement
            data-foresight=foresight
            data-update-ms=move || ls.timing.update_ms.get().map(|m| format!("{m:.1}"))
            data-trees-shown=move || ls.timing.trees_shown.get().to_string()
            data-longest-slice-ms=move || format!("{:.1}", ls.timing.longest.get().0)
            data-longest-publish-ms=move || format!("{:.1}", ls.timing.longest.get().1)
            on:dragover=move |ev: web_sys::DragEvent| { ev.prevent_default(); ev.stop_propagation(); }
            on:drop=move |ev: web_sys::DragEvent| {
                ev.prevent_default();
                ev.stop_propagation();
                if let Some(f) = ev.data_transfer().and_then(|d| d.files()).and_then(|f| f.get(0)) { actions::open_file(ls, app, f); }
            }>
            <h2>"label pairs"</h2>
            <PoolSources />
            <crate::label::service_view::ServiceStatus />
            {move || ls.message.get().map(|m| view! { <div class="error" id="label-error">{m}</div> })}
            {move || ls.pool.get().map(|p| view! { <p class="pool-name" id="pool-name">{p.name.clone()}</p> })}
            <div class="pair"><SnippetView side=Side::Left /><SnippetView side=Side::Right /></div>
            {done}
            <Playback />
            <AnswerButtons />
            <LabelProgress />
            <div class="label-files">
                <button id="download-labels" on:click=move |_| actions::download_labels(ls)>"download labels"</button>
                <button id="download-tree" on:click=move |_| actions::download_tree(ls)>"download the tree"</button>
                <button id="clear-labels" on:click=move |_| actions::clear(ls, app)>"clear…"</button>
            </div>
        </section>
    }
}
