//! The explorer's state: signals for the tree and the input, memos for everything derived.

use std::sync::Arc;

use ddt_core::RewardTree;
use leptos::prelude::*;

use crate::evaluation::{evaluate, initial_state, Evaluation};
use ddt_core::explain::picture::{thumbnails, Thumbnail};

/// A tree and the name it was loaded under.
#[derive(Debug, Clone)]
pub struct LoadedTree {
    /// File name or URL.
    pub name: String,
    /// The validated tree.
    pub tree: Arc<RewardTree>,
}

impl PartialEq for LoadedTree {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.tree, &other.tree)
    }
}

/// Signals and memos shared by every component (copied freely: they are arena handles).
#[derive(Clone, Copy)]
pub struct AppState {
    /// The current tree.
    pub tree: RwSignal<Option<LoadedTree>>,
    /// The current input, flattened as the tree reads it.
    pub input: RwSignal<Vec<f32>>,
    /// The last load error (the previous tree stays loaded).
    pub error: RwSignal<Option<String>>,
    /// The selected node (its thumbnail is shown large).
    pub selected: RwSignal<Option<usize>>,
    /// ddt-core's outputs for the current tree and input.
    pub evaluation: Memo<Option<Result<Evaluation, String>>>,
    /// Explanation thumbnails: recomputed only when the tree changes.
    pub thumbnails: Memo<Vec<Thumbnail>>,
}

impl AppState {
    /// Fresh state with no tree.
    pub fn new() -> Self {
        let tree = RwSignal::new(None::<LoadedTree>);
        let input = RwSignal::new(Vec::new());
        let evaluation = Memo::new(move |_| {
            tree.with(|t| t.as_ref().map(|t| input.with(|x| evaluate(&t.tree, x))))
        });
        let thumbnails = Memo::new(move |_| {
            tree.with(|t| t.as_ref().map(|t| thumbnails(&t.tree)).unwrap_or_default())
        });
        Self {
            tree,
            input,
            error: RwSignal::new(None),
            selected: RwSignal::new(None),
            evaluation,
            thumbnails,
        }
    }

    /// Parses `text` as a tree; on success it replaces the current tree and resets the input,
    /// on failure the message names the source and the problem and the current tree stays.
    pub fn load_text(&self, name: &str, text: &str) {
        match RewardTree::from_json(text) {
            Ok(t) => {
                self.input.set(initial_state(&t));
                self.selected.set(None);
                self.tree.set(Some(LoadedTree {
                    name: name.to_string(),
                    tree: Arc::new(t),
                }));
                self.error.set(None);
            }
            Err(e) => self.error.set(Some(format!("{name}: {e}"))),
        }
    }
}

impl Default for AppState {
    fn default() -> Self {
        Self::new()
    }
}
