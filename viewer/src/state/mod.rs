//! The explorer's state: signals for the tree and the input, memos for everything derived; the
//! pure logic they hold: what is drawn ([`navigation`]), one state's numbers ([`evaluation`])
//! and the URL hash that shares a view ([`url_state`]).

pub mod evaluation;
pub mod navigation;
pub mod url_state;

use std::sync::Arc;

use ddt_core::RewardTree;
use leptos::prelude::*;

use crate::background::Same;
use crate::state::evaluation::{evaluate, initial_state, Evaluation};
use crate::state::navigation::{Camera, Navigation};
use crate::state::url_state::{decode_input, encode_input, ViewState};
use ddt_core::samples::SampleSet;

/// Which bundled sample a new image tree starts on (the MNIST set's 4th is a 3: a digit every
/// bundled MNIST tree but the 0/1 one knows).
pub const FIRST_SAMPLE: usize = 3;

/// A tree and the name it was loaded under.
#[derive(Debug, Clone)]
pub struct LoadedTree {
    /// File name or URL.
    pub name: String,
    /// The URL it was fetched from (files picked or dropped have none and are not shareable).
    pub url: Option<String>,
    /// The validated tree.
    pub tree: Arc<RewardTree>,
}

impl LoadedTree {
    /// Identifies this load of a tree for what is computed from it in the background.
    pub fn generation(&self) -> TreeGeneration {
        TreeGeneration {
            tree: Same(self.tree.clone()),
            name: self.name.clone(),
        }
    }
}

/// One load of a tree (the same file loaded twice is two loads), with its name: pictures and
/// traces are computed per generation ([`crate::background::Lazy`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TreeGeneration {
    /// The tree, by identity.
    pub tree: Same<RewardTree>,
    /// The name it was loaded under.
    pub name: String,
}

impl TreeGeneration {
    /// Whether `old`'s pictures may stand in for `new`'s until those are made: a tree that
    /// replaces one of the same name and shape (a tree learning from labels, update by
    /// update); a tree loaded from another file never shows its predecessor's pictures.
    pub fn keeps(old: &Self, new: &Self) -> bool {
        let (a, b) = (&old.tree.0, &new.tree.0);
        old.name == new.name && a.depth() == b.depth() && a.input() == b.input()
    }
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
    /// What the tree panel draws: whole tree or focus, expanded nodes, the reach threshold.
    pub navigation: RwSignal<Navigation>,
    /// The tree panel's window onto its drawing.
    pub camera: RwSignal<Camera>,
    /// Bundled sample states (MNIST digits, or the current Atari tree's recorded stacks), for
    /// the draw pad, the Atari panel and the traces.
    pub samples: RwSignal<Option<Arc<SampleSet>>>,
    /// The URL `samples` came from.
    pub samples_url: RwSignal<Option<String>>,
    /// A view from the URL hash, applied when its tree has loaded.
    pub pending: RwSignal<Option<ViewState>>,
    /// What is being loaded, while a large tree is read in the background.
    pub loading: RwSignal<Option<String>>,
}

impl AppState {
    /// Fresh state with no tree.
    pub fn new() -> Self {
        let tree = RwSignal::new(None::<LoadedTree>);
        let input = RwSignal::new(Vec::new());
        let evaluation = Memo::new(move |_| {
            tree.with(|t| t.as_ref().map(|t| input.with(|x| evaluate(&t.tree, x))))
        });
        Self {
            tree,
            input,
            error: RwSignal::new(None),
            selected: RwSignal::new(None),
            evaluation,
            navigation: RwSignal::new(Navigation::for_depth(0)),
            camera: RwSignal::new(Camera::FIT),
            samples: RwSignal::new(None),
            samples_url: RwSignal::new(None),
            pending: RwSignal::new(None),
            loading: RwSignal::new(None),
        }
    }

    /// The current view as the URL hash holds it.
    pub fn view_state(&self) -> ViewState {
        self.tree.with(|t| match t {
            Some(t) => {
                let nav = self.navigation.get();
                ViewState {
                    tree: t.url.clone(),
                    node: self.selected.get(),
                    input: Some(self.input.with(|x| encode_input(t.tree.input(), x))),
                    mode: Some(nav.mode),
                    open: nav.expanded.iter().copied().collect(),
                    threshold: Some(nav.threshold),
                    camera: Some(self.camera.get()),
                }
            }
            None => ViewState::default(),
        })
    }

    /// Puts sample `i` of the bundled samples into the input (image trees of the same shape).
    pub fn load_sample(&self, i: usize) {
        let Some(samples) = self.samples.get_untracked() else {
            return;
        };
        let Some(t) = self.tree.get_untracked() else {
            return;
        };
        if let ddt_core::format::InputSpec::Image { value_range, .. } = t.tree.input() {
            if let Some(v) = samples.state(i, value_range[0], value_range[1]) {
                if v.len() == t.tree.input_len() {
                    self.input.set(v);
                }
            }
        }
    }

    /// The state a newly loaded tree shows first: for an image tree, sample
    /// [`FIRST_SAMPLE`] of the bundled samples when they fit it (a real routing, not a blank
    /// image's); else [`initial_state`].
    pub fn first_state(&self, t: &RewardTree) -> Vec<f32> {
        let sample = self.samples.with_untracked(|s| {
            let s = s.as_ref()?;
            let ddt_core::format::InputSpec::Image { value_range, .. } = t.input() else {
                return None;
            };
            let i = FIRST_SAMPLE.min(s.samples.len().checked_sub(1)?);
            s.state(i, value_range[0], value_range[1])
                .filter(|v| v.len() == t.input_len())
        });
        sample.unwrap_or_else(|| initial_state(t))
    }

    /// Shows the first sample when samples arrive after their tree (Atari trees' stacks) and
    /// the input is still the blank start.
    pub fn samples_arrived(&self) {
        let Some(t) = self.tree.get_untracked() else {
            return;
        };
        if self.input.with_untracked(|x| *x == initial_state(&t.tree)) {
            let first = self.first_state(&t.tree);
            if first != initial_state(&t.tree) {
                self.input.set(first);
            }
        }
    }

    /// Parses `text` as a tree; on success it replaces the current tree and resets the input,
    /// on failure the message names the source and the problem and the current tree stays.
    pub fn load_text(&self, name: &str, url: Option<&str>, text: &str) {
        match RewardTree::from_json(text) {
            Ok(t) => self.install(name, url, t),
            Err(e) => self.error.set(Some(format!("{name}: {e}"))),
        }
    }

    /// Makes `t` the current tree and resets the input and the tree panel. A pending view from
    /// the URL hash whose tree is `url` is applied now (its input only if it fits the tree).
    pub fn install(&self, name: &str, url: Option<&str>, t: RewardTree) {
        let mut input = self.first_state(&t);
        let mut selected = None;
        let mut nav = Navigation::for_depth(t.depth());
        let mut camera = Camera::FIT;
        let pending = self.pending.get_untracked();
        if let Some(view) = pending.filter(|v| url.is_some() && v.tree.as_deref() == url) {
            if let Some(x) = view
                .input
                .as_deref()
                .and_then(|x| decode_input(t.input(), t.input_len(), x))
            {
                input = x;
            }
            selected = view.node.filter(|&n| n < t.n_nodes());
            apply_navigation(&view, t.n_nodes(), &mut nav, &mut camera);
            self.pending.set(None);
        }
        self.input.set(input);
        self.selected.set(selected);
        self.navigation.set(nav);
        self.camera.set(camera);
        self.tree.set(Some(LoadedTree {
            name: name.to_string(),
            url: url.map(str::to_string),
            tree: Arc::new(t),
        }));
        self.error.set(None);
    }
}

impl AppState {
    /// Shows `t` (a tree trained in the page) keeping the input and the tree panel's view
    /// when its input and depth are the current tree's; otherwise as [`Self::install`].
    pub fn show_trained(&self, name: &str, t: Arc<RewardTree>) {
        let same_shape = self.tree.with_untracked(|c| {
            c.as_ref().is_some_and(|c| {
                c.tree.input() == t.input() && c.tree.depth() == t.depth() && c.url.is_none()
            })
        });
        if !same_shape {
            return self.install(name, None, (*t).clone());
        }
        self.tree.set(Some(LoadedTree {
            name: name.to_string(),
            url: None,
            tree: t,
        }));
    }
}

/// The tree panel's part of a hash view, for a tree of `n_nodes` internal nodes (expanded
/// slots that are not internal nodes are dropped).
fn apply_navigation(view: &ViewState, n_nodes: usize, nav: &mut Navigation, camera: &mut Camera) {
    if let Some(m) = view.mode {
        nav.mode = m;
    }
    nav.expanded = view.open.iter().copied().filter(|&s| s < n_nodes).collect();
    if let Some(t) = view.threshold {
        nav.threshold = t;
    }
    if let Some(c) = view.camera {
        *camera = c;
    }
}

impl Default for AppState {
    fn default() -> Self {
        Self::new()
    }
}
