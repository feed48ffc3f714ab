//! Which parts of a deep tree the panel draws, where, and through which window (pure: tested
//! natively).
//!
//! A drawn internal node is *open* (its children are drawn too) when it is on the current
//! state's argmax path, when the user expanded it, or, in the whole-tree mode, when the state
//! reaches it with at least the threshold probability. A drawn node that is not open is a
//! *collapsed* subtree, drawn as one summary box (its reach probability, its leaf count, the
//! range of its leaf rewards). The focus mode (the default beyond depth 4) therefore draws the
//! argmax path at full size with each path node's sibling subtree collapsed. Collapsed boxes and
//! leaves take one column each, so the drawing is as wide as what is shown, not as the tree.
//!
//! The [`Camera`] is the window onto that drawing: zoom (1 = fit) and the centre, as fractions
//! of the drawing, so a shared URL shows the same part whatever the screen size.

use std::collections::BTreeSet;

/// How much of the tree is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Every node (subtrees below the reach threshold collapsed).
    Whole,
    /// The argmax path, each sibling subtree collapsed unless expanded.
    Focus,
}

impl Mode {
    /// The mode a tree of `depth` opens in: the whole tree when it fits the panel at today's
    /// sizes (depth <= 4), the focus mode beyond.
    pub fn default_for(depth: usize) -> Self {
        if depth <= 4 {
            Self::Whole
        } else {
            Self::Focus
        }
    }

    /// The name the URL hash uses.
    pub fn name(self) -> &'static str {
        match self {
            Self::Whole => "whole",
            Self::Focus => "focus",
        }
    }

    /// The mode named `name` in a URL hash.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "whole" => Some(Self::Whole),
            "focus" => Some(Self::Focus),
            _ => None,
        }
    }
}

/// What the user chose to see.
#[derive(Debug, Clone, PartialEq)]
pub struct Navigation {
    /// Whole tree or focus.
    pub mode: Mode,
    /// Nodes the user expanded (heap slots).
    pub expanded: BTreeSet<usize>,
    /// Whole-tree mode: subtrees the state reaches with less probability collapse (0: none).
    pub threshold: f32,
}

impl Navigation {
    /// The default view of a tree of `depth`.
    pub fn for_depth(depth: usize) -> Self {
        Self {
            mode: Mode::default_for(depth),
            expanded: BTreeSet::new(),
            threshold: 0.0,
        }
    }
}

/// What a drawn heap slot is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drawn {
    /// An internal node whose children are drawn.
    Open,
    /// An internal node drawn as the summary of its subtree.
    Collapsed,
    /// A leaf.
    Leaf,
}

/// A drawn heap slot and its place, in columns (x) and levels (y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    /// Heap slot (internal nodes 0..n_nodes, then the leaves).
    pub slot: usize,
    /// What it is.
    pub drawn: Drawn,
    /// Column, from 0 (a leaf or a collapsed box is one column wide).
    pub x: f64,
    /// Level, the root's 0.
    pub level: usize,
}

/// The drawing: every drawn slot, and its size in columns and levels.
#[derive(Debug, Clone, PartialEq)]
pub struct Drawing {
    /// Drawn slots, each after its subtree's (post-order).
    pub placed: Vec<Placed>,
    /// Columns used.
    pub columns: usize,
    /// Levels used (the deepest drawn level + 1).
    pub levels: usize,
}

/// The level of heap slot `slot` (the root's 0).
pub fn level_of(slot: usize) -> usize {
    (usize::BITS - 1 - (slot + 1).leading_zeros()) as usize
}

/// The leaves under heap slot `slot` of a depth-`depth` tree, as a range of leaf indices.
pub fn leaves_under(depth: usize, slot: usize) -> std::ops::Range<usize> {
    let level = level_of(slot);
    let span = 1usize << (depth - level.min(depth));
    let first = (slot + 1 - (1usize << level)) * span;
    first..first + span
}

/// What the panel draws of a depth-`depth` tree for a state that reaches each heap slot with
/// probability `reach` ([2^(D+1) - 1]) and whose argmax path is `on_path` (heap slots).
pub fn drawing(depth: usize, reach: &[f32], on_path: &[usize], nav: &Navigation) -> Drawing {
    let n_nodes = (1usize << depth) - 1;
    let open = |slot: usize| {
        on_path.contains(&slot)
            || nav.expanded.contains(&slot)
            || (nav.mode == Mode::Whole && reach.get(slot).is_none_or(|&r| r >= nav.threshold))
    };
    let mut placed = Vec::new();
    let mut next = 0.0;
    // Recursion as deep as the tree.
    place(0, n_nodes, &open, &mut next, &mut placed);
    let levels = placed.iter().map(|p| p.level + 1).max().unwrap_or(1);
    Drawing {
        placed,
        columns: next as usize,
        levels,
    }
}

/// Places `slot` and what is drawn under it; returns its column.
fn place(
    slot: usize,
    n_nodes: usize,
    open: &dyn Fn(usize) -> bool,
    next: &mut f64,
    out: &mut Vec<Placed>,
) -> f64 {
    let level = level_of(slot);
    let (drawn, x) = if slot >= n_nodes || !open(slot) {
        let x = *next;
        *next += 1.0;
        let drawn = if slot >= n_nodes {
            Drawn::Leaf
        } else {
            Drawn::Collapsed
        };
        (drawn, x)
    } else {
        let left = place(2 * slot + 1, n_nodes, open, next, out);
        let right = place(2 * slot + 2, n_nodes, open, next, out);
        (Drawn::Open, (left + right) / 2.0)
    };
    out.push(Placed {
        slot,
        drawn,
        x,
        level,
    });
    x
}

/// A collapsed subtree's summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// The state's probability of reaching it.
    pub reach: f32,
    /// Its leaves.
    pub leaves: usize,
    /// The lowest and highest of their rewards.
    pub rewards: (f32, f32),
}

/// The summary of the subtree at `slot` of a depth-`depth` tree with leaf rewards
/// `leaf_rewards`, reached with probability `reach`.
pub fn summary(depth: usize, slot: usize, reach: f32, leaf_rewards: &[f32]) -> Summary {
    let range = leaves_under(depth, slot);
    let leaves = range.len();
    let rewards = leaf_rewards
        .get(range)
        .unwrap_or_default()
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &r| {
            (lo.min(r), hi.max(r))
        });
    Summary {
        reach,
        leaves,
        rewards,
    }
}

/// The window onto the drawing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// 1 shows the whole drawing; 2 half of it in each direction.
    pub zoom: f64,
    /// The centre of the window, as fractions of the drawing's width and height.
    pub centre: (f64, f64),
}

/// The largest zoom (a depth-12 tree's 4096 leaves, one at a time).
pub const MAX_ZOOM: f64 = 4096.0;

impl Default for Camera {
    fn default() -> Self {
        Self::FIT
    }
}

impl Camera {
    /// The whole drawing.
    pub const FIT: Self = Self {
        zoom: 1.0,
        centre: (0.5, 0.5),
    };

    /// The window's (x, y, width, height) on a drawing of `width` x `height` (an SVG viewBox).
    pub fn view_box(&self, width: f64, height: f64) -> (f64, f64, f64, f64) {
        let (w, h) = (width / self.zoom, height / self.zoom);
        (
            self.centre.0 * width - w / 2.0,
            self.centre.1 * height - h / 2.0,
            w,
            h,
        )
    }

    /// Zoomed by `factor` about the point at fractions `at` of the window (the cursor): that
    /// point stays where it is. Zoom stays within 1 ..= [`MAX_ZOOM`].
    pub fn zoomed(self, factor: f64, at: (f64, f64)) -> Self {
        let zoom = (self.zoom * factor).clamp(1.0, MAX_ZOOM);
        // The drawing point under the cursor, before and after.
        let point = |c: f64, z: f64, a: f64| c + (a - 0.5) / z;
        let px = point(self.centre.0, self.zoom, at.0);
        let py = point(self.centre.1, self.zoom, at.1);
        Self {
            zoom,
            centre: (px - (at.0 - 0.5) / zoom, py - (at.1 - 0.5) / zoom),
        }
        .clamped()
    }

    /// Moved by `by` fractions of the window (a drag of the whole window width is 1).
    pub fn panned(self, by: (f64, f64)) -> Self {
        Self {
            centre: (
                self.centre.0 - by.0 / self.zoom,
                self.centre.1 - by.1 / self.zoom,
            ),
            ..self
        }
        .clamped()
    }

    /// Centred on the point at fractions `at` of the drawing, keeping the zoom.
    pub fn centred_on(self, at: (f64, f64)) -> Self {
        Self { centre: at, ..self }.clamped()
    }

    /// The centre kept so the window stays on the drawing.
    fn clamped(self) -> Self {
        let half = 0.5 / self.zoom;
        let c = |v: f64| {
            if v.is_finite() {
                v.clamp(half, 1.0 - half)
            } else {
                0.5
            }
        };
        Self {
            zoom: if self.zoom.is_finite() {
                self.zoom
            } else {
                1.0
            },
            centre: (c(self.centre.0), c(self.centre.1)),
        }
    }

    /// Whether the drawing point at fractions `at` is inside the window, with `margin`
    /// (fractions of the window) around it.
    pub fn shows(&self, at: (f64, f64), margin: f64) -> bool {
        let half = (0.5 + margin) / self.zoom;
        (at.0 - self.centre.0).abs() <= half && (at.1 - self.centre.1).abs() <= half
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reach_all(depth: usize) -> Vec<f32> {
        vec![1.0; (2usize << depth) - 1]
    }

    #[test]
    fn the_whole_tree_is_every_slot_one_column_per_leaf() {
        let nav = Navigation::for_depth(2);
        let d = drawing(2, &reach_all(2), &[0, 1, 4], &nav);
        assert_eq!(d.placed.len(), 7);
        assert_eq!((d.columns, d.levels), (4, 3));
        let root = d.placed.iter().find(|p| p.slot == 0).unwrap();
        assert_eq!((root.drawn, root.x), (Drawn::Open, 1.5));
        // Leaves 0..4 are slots 3..7, left to right.
        let xs: Vec<f64> = (3..7)
            .map(|s| d.placed.iter().find(|p| p.slot == s).unwrap().x)
            .collect();
        assert_eq!(xs, vec![0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn focus_draws_the_path_with_each_sibling_collapsed() {
        // Depth 8, path root -> left -> right ...: 8 open nodes, 7 collapsed siblings, and the
        // last path node's two leaves.
        let depth = 8;
        let mut path = vec![0usize];
        for k in 0..depth {
            let s = *path.last().unwrap();
            path.push(2 * s + 1 + k % 2);
        }
        let nav = Navigation::for_depth(depth);
        assert_eq!(nav.mode, Mode::Focus);
        let d = drawing(depth, &reach_all(depth), &path, &nav);
        let count = |k: Drawn| d.placed.iter().filter(|p| p.drawn == k).count();
        assert_eq!(
            (
                count(Drawn::Open),
                count(Drawn::Collapsed),
                count(Drawn::Leaf)
            ),
            (8, 7, 2)
        );
        assert_eq!((d.columns, d.levels), (9, 9));
        // Expanding the root's collapsed sibling (slot 2) draws its two children.
        let mut nav = nav;
        nav.expanded.insert(2);
        let d = drawing(depth, &reach_all(depth), &path, &nav);
        let two = d.placed.iter().find(|p| p.slot == 2).unwrap();
        assert_eq!(two.drawn, Drawn::Open);
        assert!(d
            .placed
            .iter()
            .any(|p| p.slot == 5 && p.drawn == Drawn::Collapsed));
        assert!(d
            .placed
            .iter()
            .any(|p| p.slot == 6 && p.drawn == Drawn::Collapsed));
    }

    #[test]
    fn the_threshold_collapses_what_the_state_hardly_reaches() {
        // Depth 2: the state goes left with 0.9 at the root.
        let reach = [1.0, 0.9, 0.1, 0.5, 0.4, 0.05, 0.05];
        let nav = Navigation {
            mode: Mode::Whole,
            expanded: BTreeSet::new(),
            threshold: 0.2,
        };
        let d = drawing(2, &reach, &[0, 1, 3], &nav);
        let two = d.placed.iter().find(|p| p.slot == 2).unwrap();
        assert_eq!(two.drawn, Drawn::Collapsed);
        assert_eq!(d.columns, 3);
        assert!(!d.placed.iter().any(|p| p.slot == 5));
    }

    #[test]
    fn a_summary_covers_the_subtree_leaves() {
        assert_eq!(leaves_under(3, 0), 0..8);
        assert_eq!(leaves_under(3, 2), 4..8);
        assert_eq!(leaves_under(3, 5), 4..6);
        assert_eq!(leaves_under(3, 13), 6..7);
        let rewards = [0.0, 1.0, 2.0, 3.0, -1.0, 5.0, 0.5, 0.25];
        let s = summary(3, 2, 0.3, &rewards);
        assert_eq!((s.leaves, s.rewards), (4, (-1.0, 5.0)));
    }

    #[test]
    fn zooming_keeps_the_point_under_the_cursor() {
        let c = Camera::FIT.zoomed(4.0, (0.25, 0.75));
        // The drawing point at (0.25, 0.75) of the fitted window is still under the cursor.
        let (x, y, w, h) = c.view_box(1.0, 1.0);
        assert!((x + 0.25 * w - 0.25).abs() < 1e-12 && (y + 0.75 * h - 0.75).abs() < 1e-12);
        assert_eq!(c.zoom, 4.0);
        // Fit never shows outside the drawing; zoom is bounded.
        assert_eq!(Camera::FIT.zoomed(0.5, (0.0, 0.0)), Camera::FIT);
        assert_eq!(Camera::FIT.zoomed(1e9, (0.5, 0.5)).zoom, MAX_ZOOM);
        // A drag of half the window at zoom 4 moves the centre an eighth of the drawing.
        let p = c.panned((0.5, 0.0));
        assert!((p.centre.0 - (c.centre.0 - 0.125)).abs() < 1e-12);
        assert!(c.shows(c.centre, 0.0) && !c.shows((0.99, 0.01), 0.0));
    }
}
