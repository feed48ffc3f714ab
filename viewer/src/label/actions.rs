//! What the label tab does: open a pool (resuming its stored session), answer / skip / undo,
//! train the tree (in the label worker, or where none starts in slices between the page's
//! frames), and write the labels and the tree.

use std::path::Path;
use std::sync::Arc;

use ddt_core::RewardTree;
use ddt_learn::dataset::file::{dataset_bytes, fingerprint, parse_dataset};
use ddt_learn::dataset::human::{human_dataset, LabellingInfo};
use ddt_learn::pairs::StateRewards;
use leptos::prelude::*;
use leptos::task::spawn_local;

use crate::background::now_ms;
use crate::label::schedule::PAGE;
use crate::label::service_link;
use crate::label::session::{predicted_preference, Choice, LabelSession};
use crate::label::state::{LabelState, Pool};
use crate::label::storage;
use crate::label::training::{agreement_with_file, LiveTrainer, TreeChoice};
use crate::state::AppState;

/// Largest pool the page reads (a browser tab's memory, not the format's bound).
pub const MAX_POOL_BYTES: f64 = 256.0 * 1024.0 * 1024.0;

/// The pools bundled with the page (`scripts/bundle-pools.sh`).
pub const BUNDLED_POOLS: [(&str, &str); 2] = [
    ("CartPole pool (300 pairs)", "pools/cartpole.safetensors"),
    ("MNIST 0-3 pool (240 pairs)", "pools/mnist-0-3.safetensors"),
];

/// A person's action in the label tab.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// An answer about the pair on screen.
    Answer(Choice),
    /// Ask again later.
    Skip,
    /// Take back the last answer.
    Undo,
}

/// Fetches a pool from `url` and opens it.
pub fn open_url(ls: LabelState, app: AppState, url: String) {
    spawn_local(async move {
        match crate::load::loading::fetch_bytes(&url, MAX_POOL_BYTES).await {
            Ok(bytes) => open_bytes(ls, app, &url, &bytes),
            Err(e) => ls.message.set(Some(format!("{url}: {e}"))),
        }
    });
}

/// Opens a picked or dropped file.
pub fn open_file(ls: LabelState, app: AppState, file: web_sys::File) {
    spawn_local(async move {
        let name = file.name();
        match crate::load::loading::file_bytes(&file, MAX_POOL_BYTES).await {
            Ok(bytes) => open_bytes(ls, app, &name, &bytes),
            Err(e) => ls.message.set(Some(format!("{name}: {e}"))),
        }
    });
}

/// Opens a dataset file's bytes as the pool, resuming its stored session; a bad file leaves
/// the message and keeps the current pool and session.
pub fn open_bytes(ls: LabelState, app: AppState, name: &str, bytes: &[u8]) {
    let opened = parse_dataset(Path::new(name), bytes).and_then(|d| {
        let trainer = LiveTrainer::for_pool_with(&d, ls.tree_choice.get_untracked())?;
        Ok((d, trainer))
    });
    let (dataset, trainer) = match opened {
        Ok(x) => x,
        Err(e) => return ls.message.set(Some(e.to_string())),
    };
    let pool = Arc::new(Pool::new(name, fingerprint(bytes), dataset));
    let session = storage::load(&pool.fingerprint)
        .and_then(|s| s.checked(&pool.dataset))
        .unwrap_or_else(|| LabelSession::new(&pool.fingerprint, name, js_sys::Date::now() as u64));
    ls.training.trainer.set_value(Some(trainer));
    ls.training.status.set(None);
    ls.training.tree.set(None);
    ls.training.file_agreement.set(None);
    ls.message.set(None);
    ls.pool.set(Some(pool));
    ls.session.set(Some(session));
    #[cfg(target_arch = "wasm32")]
    open_in_worker(ls, app, name, bytes);
    retrain(ls, app);
    show_next(ls, app);
}

/// Hands the pool to the label worker (started on first use; where none starts the page
/// trains in its own time slices).
#[cfg(target_arch = "wasm32")]
fn open_in_worker(ls: LabelState, app: AppState, name: &str, bytes: &[u8]) {
    if ls.training.worker.with_value(Option::is_none) {
        let started = crate::label::worker::LabelWorker::start(move |r| worker_reply(ls, app, r));
        ls.training.worker.set_value(started);
    }
    ls.training.worker.with_value(|w| {
        if let Some(w) = w {
            w.open(name, bytes, ls.tree_choice.get_untracked());
        }
    });
}

/// What the label worker says.
#[cfg(target_arch = "wasm32")]
fn worker_reply(ls: LabelState, app: AppState, reply: crate::label::wire::Reply) {
    use crate::label::wire::Reply;
    match reply {
        Reply::Ready => {}
        Reply::Error { message } => ls.message.set(Some(message)),
        Reply::Status { status } => ls.training.status.set(Some(status.status())),
        Reply::Tree {
            header,
            weights,
            status,
        } => {
            ls.training.status.set(Some(status.status()));
            let t0 = now_ms();
            // A tree of the previous pool, posted before the worker read the new one, is dropped.
            let fits = |t: &RewardTree| {
                ls.pool.with_untracked(|p| {
                    p.as_ref()
                        .is_some_and(|p| p.features.len() == t.input_len())
                })
            };
            match crate::tree_wire::decode(&header, &weights) {
                Ok(t) if fits(&t) => show_tree(ls, app, Arc::new(t)),
                Ok(_) => {}
                Err(e) => ls.message.set(Some(format!("label worker's tree: {e}"))),
            }
            let took = now_ms() - t0;
            if took > ls.timing.longest.get_untracked().1 {
                ls.timing.longest.update(|l| l.1 = took);
            }
        }
    }
}

/// Starts a new session over the current pool, after the person confirms.
pub fn clear(ls: LabelState, app: AppState) {
    let Some(pool) = ls.pool.get_untracked() else {
        return;
    };
    let sure = web_sys::window()
        .and_then(|w| {
            w.confirm_with_message("Forget every label of this pool in this browser?")
                .ok()
        })
        .unwrap_or(false);
    if !sure {
        return;
    }
    storage::clear(&pool.fingerprint);
    ls.session.set(Some(LabelSession::new(
        &pool.fingerprint,
        &pool.name,
        js_sys::Date::now() as u64,
    )));
    if let Err(e) = restart_tree(ls, &pool, ls.tree_choice.get_untracked()) {
        ls.message.set(Some(e));
    }
    show_next(ls, app);
}

/// A new tree as `choice` describes, in the page's trainer and the worker's; nothing shown
/// until it has trained.
fn restart_tree(ls: LabelState, pool: &Pool, choice: TreeChoice) -> Result<(), String> {
    let trainer = LiveTrainer::for_pool_with(&pool.dataset, choice).map_err(|e| e.to_string())?;
    ls.training.trainer.set_value(Some(trainer));
    ls.training.shown.update_value(|s| s.restart());
    #[cfg(target_arch = "wasm32")]
    ls.training.worker.with_value(|w| {
        if let Some(w) = w {
            w.model(choice);
        }
    });
    ls.training.status.set(None);
    ls.training.tree.set(None);
    Ok(())
}

/// Starts the tree over as `choice` describes and trains it on the answers so far.
pub fn set_tree_choice(ls: LabelState, app: AppState, choice: TreeChoice) {
    ls.tree_choice.set(choice);
    let Some(pool) = ls.pool.get_untracked() else {
        return;
    };
    if let Err(e) = restart_tree(ls, &pool, choice) {
        return ls.message.set(Some(e));
    }
    retrain(ls, app);
}

/// Applies `action` to the pair on screen, stores the session, retrains, shows the next pair.
pub fn act(ls: LabelState, app: AppState, action: Action) {
    let mut labels_changed = false;
    let predicted = match action {
        Action::Answer(_) => predicted_now(ls),
        _ => None,
    };
    let (mut given, mut taken_back) = (None, None);
    ls.session.update(|s| {
        let Some(s) = s.as_mut() else {
            return;
        };
        labels_changed = match action {
            Action::Answer(c) => {
                given = s.answer(c, js_sys::Date::now(), predicted);
                given.is_some()
            }
            Action::Skip => {
                s.skip();
                false
            }
            Action::Undo => {
                taken_back = s.undo();
                taken_back.is_some()
            }
        };
    });
    if let Some(label) = given {
        service_link::answered(ls, &label);
    }
    if let Some(label) = taken_back {
        service_link::undone(ls, &label);
    }
    if let Some(s) = ls.session.get_untracked() {
        if let Err(e) = storage::save(&s) {
            ls.message.set(Some(e));
        }
    }
    if labels_changed {
        ls.timing.answered_at.set_value(Some(now_ms()));
        retrain(ls, app);
    }
    show_next(ls, app);
}

/// What the tree on screen predicts for the pair on screen (P(b better)), before the answer
/// reaches its training: the session's foresight.
fn predicted_now(ls: LabelState) -> Option<f32> {
    let tree = ls.training.tree.get_untracked()?;
    let pool = ls.pool.get_untracked()?;
    let pair = ls
        .session
        .with_untracked(|s| s.as_ref().and_then(|s| s.current))?
        .pair;
    predicted_preference(tree.as_ref(), &pool.dataset, &pool.features, pair).ok()
}

/// The labelling metadata of the current session.
pub fn labelling_info(ls: LabelState, session: &LabelSession) -> LabellingInfo {
    LabellingInfo {
        labeller: ls.labeller.get_untracked(),
        written: String::from(js_sys::Date::new_0().to_iso_string()),
        source_name: session.source_name.clone(),
        source_fingerprint: session.fingerprint.clone(),
        strategy: session.strategy.name().into(),
        skipped: session.skipped.clone(),
    }
}

/// Restarts the tree's training on the session's answers.
fn retrain(ls: LabelState, app: AppState) {
    let (Some(pool), Some(session)) = (ls.pool.get_untracked(), ls.session.get_untracked()) else {
        return;
    };
    let info = labelling_info(ls, &session);
    #[cfg(target_arch = "wasm32")]
    if ls
        .training
        .worker
        .with_value(|w| w.as_ref().map(|w| w.labels(&session.labels, &info)))
        .is_some()
    {
        return;
    }
    let result = ls.training.trainer.try_update_value(|t| {
        t.as_mut()
            .map(|t| t.labels_changed(&pool.dataset, &session.labels, &info))
    });
    if let Some(Some(Err(e))) = result {
        ls.message.set(Some(format!("training: {e}")));
    }
    schedule_training(ls, app);
}

/// Draws the next pair (with the current tree for uncertain picks) and puts the left snippet's
/// middle state into the explorer's input; resets the clips.
fn show_next(ls: LabelState, app: AppState) {
    let Some(pool) = ls.pool.get_untracked() else {
        return;
    };
    let tree = ls.training.tree.get_untracked();
    let model = tree.as_deref().map(|t| t as &dyn StateRewards);
    let mut shown = None;
    ls.session.update(|s| {
        if let Some(s) = s.as_mut() {
            match s.next(&pool.dataset, model, &pool.features) {
                Ok(x) => shown = x,
                Err(e) => ls.message.set(Some(format!("choosing a pair: {e}"))),
            }
        }
    });
    ls.playback.frame.set(0.0);
    let Some(shown) = shown else {
        return;
    };
    ls.service.shown_at.set_value(js_sys::Date::now());
    let (left, _) = shown.sides(&pool.dataset);
    let steps = pool.dataset.snippet_steps(left);
    let row = pool.dataset.observations.row(steps[steps.len() / 2]);
    let state: Vec<f32> = pool.features.iter().map(|&j| row[j]).collect();
    let fits = app.tree.with_untracked(|t| {
        t.as_ref()
            .is_some_and(|t| t.tree.input_len() == state.len())
    });
    if fits {
        app.input.set(state);
    }
}

/// Schedules a training slice after the current task, unless one is scheduled.
fn schedule_training(ls: LabelState, app: AppState) {
    if ls.training.scheduled.get_value() {
        return;
    }
    ls.training.scheduled.set_value(true);
    let rest = std::time::Duration::from_millis(PAGE.rest_ms.max(0) as u64);
    set_timeout(move || training_slice(ls, app), rest);
}

/// Trains for [`PAGE`]'s slice, shows what the label tab's one policy says to show
/// ([`crate::label::schedule::Shown`], as the worker does) and schedules the next slice while
/// there is work.
fn training_slice(ls: LabelState, app: AppState) {
    ls.training.scheduled.set_value(false);
    let start = now_ms();
    let deadline = start + PAGE.slice_ms;
    let outcome = ls.training.trainer.try_update_value(|t| {
        let t = t.as_mut()?;
        let changed = t.work(|| now_ms() < deadline);
        let (now, running) = (now_ms(), t.is_running());
        let shown = ls
            .training
            .shown
            .try_update_value(|s| s.next(t, now - start, now));
        Some((changed, running, shown))
    });
    let Some(Some((changed, running, Some((_, tree, status))))) = outcome else {
        return;
    };
    let took = now_ms() - start;
    if took > ls.timing.longest.get_untracked().0 {
        ls.timing.longest.update(|l| l.0 = took);
    }
    if let Err(e) = changed {
        return ls.message.set(Some(format!("training: {e}")));
    }
    if status.is_some() {
        ls.training.status.set(status);
    }
    if let Some(tree) = tree {
        let t0 = now_ms();
        show_tree(ls, app, Arc::new(tree));
        let took = now_ms() - t0;
        if took > ls.timing.longest.get_untracked().1 {
            ls.timing.longest.update(|l| l.1 = took);
        }
    }
    if running {
        schedule_training(ls, app);
    }
}

/// Shows `tree` (trained here or in the worker) under the snippets and in the explorer.
fn show_tree(ls: LabelState, app: AppState, tree: Arc<RewardTree>) {
    ls.training.tree.set(Some(tree.clone()));
    ls.timing.trees_shown.update(|n| *n += 1);
    app.show_trained("tree learnt from your labels", tree);
    if ls.playback.show_answers.get_untracked() {
        update_file_agreement(ls);
    }
    if let Some(t0) = ls.timing.answered_at.get_value() {
        ls.timing.answered_at.set_value(None);
        // After the DOM update this task queues.
        set_timeout(
            move || ls.timing.update_ms.set(Some(now_ms() - t0)),
            std::time::Duration::ZERO,
        );
    }
}

/// Scores the trainer's tree on the pool's own validation labels (only while the switch shows
/// it: on an Atari pool that is hundreds of frame stacks).
pub fn update_file_agreement(ls: LabelState) {
    let agreement = ls.pool.with_untracked(|p| {
        let (p, t) = (p.as_ref()?, ls.training.tree.get_untracked()?);
        agreement_with_file(&t, &p.dataset)
    });
    ls.training.file_agreement.set(agreement);
}

/// Writes the session's answers as a dataset file (a download).
pub fn download_labels(ls: LabelState) {
    let (Some(pool), Some(session)) = (ls.pool.get_untracked(), ls.session.get_untracked()) else {
        return;
    };
    let info = labelling_info(ls, &session);
    let stem = Path::new(&pool.name)
        .file_stem()
        .map_or("pool".into(), |s| s.to_string_lossy().into_owned());
    let name = format!("{stem}-labels.safetensors");
    let written = human_dataset(&pool.dataset, &session.labels, &info)
        .and_then(|d| dataset_bytes(Path::new(&name), &d))
        .map_err(|e| e.to_string())
        .and_then(|bytes| storage::download(&name, &bytes, "application/octet-stream"));
    if let Err(e) = written {
        ls.message.set(Some(format!("download: {e}")));
    }
}

/// Writes the trainer's best tree (a download).
pub fn download_tree(ls: LabelState) {
    if let Some(t) = ls.training.tree.get_untracked() {
        if let Err(e) = storage::download(
            "label-tree.json",
            t.to_json().as_bytes(),
            "application/json",
        ) {
            ls.message.set(Some(format!("download: {e}")));
        }
    }
}
