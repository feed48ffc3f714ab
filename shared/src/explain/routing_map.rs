//! 2-D routing maps: p_i over a grid of two chosen features, the others held fixed.
//!
//! CartPole's trees read (cart position, pole angle); the map of every node over that plane is
//! the paper's Figure 2, where the missing boundary on cart position shows the misalignment.

use ndarray::Array2;

use crate::error::InputError;
use crate::math::sigmoid;
use crate::tree::RewardTree;

/// Which plane to map and how finely.
#[derive(Debug, Clone, PartialEq)]
pub struct RoutingMapSpec {
    /// Feature on the horizontal axis.
    pub x_feature: usize,
    /// Feature on the vertical axis.
    pub y_feature: usize,
    /// `[low, high]` of the horizontal axis.
    pub x_range: [f32; 2],
    /// `[low, high]` of the vertical axis.
    pub y_range: [f32; 2],
    /// Grid columns (>= 1).
    pub nx: usize,
    /// Grid rows (>= 1).
    pub ny: usize,
    /// Values of all features; the two mapped ones are overwritten at each grid point.
    pub base: Vec<f32>,
}

/// Largest grid accepted (4 million points).
pub const MAX_GRID_POINTS: usize = 1 << 22;

/// The routing probability of one node over the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct RoutingMap {
    /// The internal node.
    pub node: usize,
    /// [ny, nx]: p(left) at cell centres; row 0 is the LOW end of the y range.
    pub values: Array2<f32>,
}

impl RoutingMapSpec {
    /// The coordinate of grid column `ix` (cell centre).
    pub fn x_at(&self, ix: usize) -> f32 {
        cell_centre(self.x_range, self.nx, ix)
    }

    /// The coordinate of grid row `iy` (cell centre).
    pub fn y_at(&self, iy: usize) -> f32 {
        cell_centre(self.y_range, self.ny, iy)
    }
}

fn cell_centre([lo, hi]: [f32; 2], n: usize, i: usize) -> f32 {
    lo + (i as f32 + 0.5) * (hi - lo) / n as f32
}

impl RewardTree {
    /// The routing map of every internal node over the same grid.
    ///
    /// # Shapes
    /// - `spec.base`: [input_len]; returns one [ny, nx] map per node
    pub fn routing_maps(&self, spec: &RoutingMapSpec) -> Result<Vec<RoutingMap>, InputError> {
        let d = self.input_len();
        if spec.base.len() != d {
            return Err(InputError::Shape {
                what: "routing map base state",
                expected: vec![d],
                found: vec![spec.base.len()],
            });
        }
        for (what, f) in [("x_feature", spec.x_feature), ("y_feature", spec.y_feature)] {
            if f >= d {
                return Err(InputError::OutOfRange {
                    what,
                    expected: format!("a feature index < {d}"),
                    found: f.to_string(),
                });
            }
        }
        let points = spec.nx.saturating_mul(spec.ny);
        if spec.nx == 0 || spec.ny == 0 || points > MAX_GRID_POINTS {
            return Err(InputError::OutOfRange {
                what: "grid size",
                expected: format!("nx, ny >= 1 and nx * ny <= {MAX_GRID_POINTS}"),
                found: format!("{} x {}", spec.nx, spec.ny),
            });
        }
        for (what, [lo, hi]) in [("x_range", spec.x_range), ("y_range", spec.y_range)] {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(InputError::OutOfRange {
                    what,
                    expected: "finite [low, high] with low < high".into(),
                    found: format!("[{lo}, {hi}]"),
                });
            }
        }
        let n = self.n_nodes();
        let mut maps: Vec<Array2<f32>> =
            (0..n).map(|_| Array2::zeros((spec.ny, spec.nx))).collect();
        let mut state = spec.base.clone();
        let mut buffers = self.buffers();
        let mut scratch = vec![0.0; if self.normalization.is_some() { d } else { 0 }];
        for iy in 0..spec.ny {
            state[spec.y_feature] = spec.y_at(iy);
            for ix in 0..spec.nx {
                state[spec.x_feature] = spec.x_at(ix);
                let x = self.normalized(&state, &mut scratch);
                for (i, map) in maps.iter_mut().enumerate() {
                    map[[iy, ix]] = sigmoid(self.node_logit(i, x, buffers.conv_scratch()));
                }
            }
        }
        Ok(maps
            .into_iter()
            .enumerate()
            .map(|(node, values)| RoutingMap { node, values })
            .collect())
    }
}
