//! Where each node and leaf of a tree is drawn: root at the top, leaves evenly spaced below.

/// A point in SVG user units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Horizontal position.
    pub x: f64,
    /// Vertical position (down).
    pub y: f64,
}

/// Positions for every heap slot of a complete tree: internal nodes 0..n_nodes, then leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeLayout {
    /// Depth D.
    pub depth: usize,
    /// One point per heap slot (2^(D+1) - 1 of them).
    pub points: Vec<Point>,
    /// Total width.
    pub width: f64,
    /// Total height.
    pub height: f64,
}

impl TreeLayout {
    /// Lays out a depth-`depth` tree with `leaf_gap` between leaf centres and `level_gap`
    /// between levels; `margin` on every side.
    pub fn new(depth: usize, leaf_gap: f64, level_gap: f64, margin: f64) -> Self {
        let n_leaves = 1usize << depth;
        let total = 2 * n_leaves - 1;
        let width = 2.0 * margin + leaf_gap * (n_leaves as f64 - 1.0);
        let mut points = vec![Point { x: 0.0, y: 0.0 }; total];
        for (heap, p) in points.iter_mut().enumerate() {
            let level = (usize::BITS - 1 - (heap + 1).leading_zeros()) as usize;
            let first = (1usize << level) - 1;
            let pos = heap - first;
            // A node at `level` spans 2^(depth - level) leaves; it sits above their centre.
            let span = 1usize << (depth - level);
            let first_leaf = pos * span;
            let centre = first_leaf as f64 + (span as f64 - 1.0) / 2.0;
            *p = Point {
                x: margin + centre * leaf_gap,
                y: margin + level as f64 * level_gap,
            };
        }
        Self {
            depth,
            points,
            width,
            height: 2.0 * margin + depth as f64 * level_gap,
        }
    }

    /// Heap index of the parent of heap slot `i` (`None` for the root).
    pub fn parent(i: usize) -> Option<usize> {
        (i > 0).then(|| (i - 1) / 2)
    }

    /// Heap slots on the path from the root to `leaf` (root first, the leaf's slot last).
    pub fn path_to_leaf(depth: usize, leaf: usize) -> Vec<usize> {
        let mut slot = (1usize << depth) - 1 + leaf;
        let mut path = vec![slot];
        while let Some(p) = Self::parent(slot) {
            path.push(p);
            slot = p;
        }
        path.reverse();
        path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_two_layout_by_hand() {
        // 4 leaves 100 apart with margin 10: leaves at x = 10, 110, 210, 310;
        // nodes 1 and 2 above leaf pairs at 60 and 260; the root at 160.
        let l = TreeLayout::new(2, 100.0, 50.0, 10.0);
        let xs: Vec<f64> = l.points.iter().map(|p| p.x).collect();
        assert_eq!(xs, vec![160.0, 60.0, 260.0, 10.0, 110.0, 210.0, 310.0]);
        let ys: Vec<f64> = l.points.iter().map(|p| p.y).collect();
        assert_eq!(ys, vec![10.0, 60.0, 60.0, 110.0, 110.0, 110.0, 110.0]);
        assert_eq!((l.width, l.height), (320.0, 120.0));
    }

    #[test]
    fn paths_follow_heap_order() {
        assert_eq!(TreeLayout::path_to_leaf(2, 0), vec![0, 1, 3]);
        assert_eq!(TreeLayout::path_to_leaf(2, 3), vec![0, 2, 6]);
        assert_eq!(TreeLayout::path_to_leaf(1, 1), vec![0, 2]);
        assert_eq!(TreeLayout::parent(0), None);
    }
}
