//! MNIST gridworlds (the paper's Section 4.2): an n x n grid whose cells each show an MNIST image;
//! the true reward of a cell is its digit. Four actions; the intended move happens with
//! probability 0.8 and each perpendicular move with 0.1; a move off the grid stays in place; no
//! terminal states. The transition model is exposed for exact value iteration.

use std::sync::Arc;

use super::Environment;
use crate::error::TrainerError;
use crate::sources::mnist::{DigitImages, PIXELS};
use ddt_learn::rng::Rng;

/// Probability of the intended move.
pub const P_INTENDED: f64 = 0.8;
/// Probability of each perpendicular move.
pub const P_PERPENDICULAR: f64 = 0.1;
/// Actions: up, right, down, left.
pub const N_ACTIONS: usize = 4;

/// One grid: the digit and the image shown in every cell (row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Side length n.
    pub size: usize,
    /// [n * n] the digit of each cell (its true reward).
    pub digits: Vec<u8>,
    /// [n * n] index of each cell's image in the [`DigitImages`] it was built from.
    pub images: Vec<usize>,
}

impl Grid {
    /// A random grid: each cell gets a digit drawn uniformly from `digits`, then an image of
    /// that digit drawn uniformly from `pool[digit]` (e.g. the validation images only).
    pub fn random(
        size: usize,
        digits: &[u8],
        pool: &[Vec<usize>],
        rng: &mut Rng,
    ) -> Result<Self, TrainerError> {
        if size == 0 {
            return Err(TrainerError::parameter("grid size", ">= 1", 0));
        }
        if digits.is_empty() {
            return Err(TrainerError::parameter(
                "grid digits",
                "at least one digit",
                "none",
            ));
        }
        for &d in digits {
            if pool.get(usize::from(d)).is_none_or(|p| p.is_empty()) {
                return Err(TrainerError::input(
                    format!("images of digit {d}"),
                    "at least one",
                    0,
                ));
            }
        }
        let mut cell_digits = Vec::with_capacity(size * size);
        let mut images = Vec::with_capacity(size * size);
        for _ in 0..size * size {
            let d = digits[rng.below(digits.len())];
            let p = &pool[usize::from(d)];
            cell_digits.push(d);
            images.push(p[rng.below(p.len())]);
        }
        Ok(Self {
            size,
            digits: cell_digits,
            images,
        })
    }

    /// Number of states n * n.
    pub fn n_states(&self) -> usize {
        self.size * self.size
    }

    /// The cell reached from `state` by moving in `direction` (0 up, 1 right, 2 down, 3 left),
    /// staying in place at the edge.
    pub fn moved(&self, state: usize, direction: usize) -> usize {
        let (r, c) = (state / self.size, state % self.size);
        let (r, c) = match direction {
            0 if r > 0 => (r - 1, c),
            1 if c + 1 < self.size => (r, c + 1),
            2 if r + 1 < self.size => (r + 1, c),
            3 if c > 0 => (r, c - 1),
            _ => (r, c),
        };
        r * self.size + c
    }

    /// The three outcomes of taking `action` in `state`: (next state, probability) for the
    /// intended move and the two perpendicular ones (outcomes may coincide at edges).
    pub fn transitions(&self, state: usize, action: usize) -> [(usize, f64); 3] {
        [
            (self.moved(state, action), P_INTENDED),
            (self.moved(state, (action + 1) % 4), P_PERPENDICULAR),
            (self.moved(state, (action + 3) % 4), P_PERPENDICULAR),
        ]
    }

    /// Samples the next state.
    pub fn sample_next(&self, state: usize, action: usize, rng: &mut Rng) -> usize {
        let u = rng.uniform();
        let t = self.transitions(state, action);
        if u < t[0].1 {
            t[0].0
        } else if u < t[0].1 + t[1].1 {
            t[1].0
        } else {
            t[2].0
        }
    }

    /// A random walk of `len` states from `start` (uniform random actions); returns the cells.
    pub fn random_walk(&self, start: usize, len: usize, rng: &mut Rng) -> Vec<usize> {
        let mut cells = Vec::with_capacity(len);
        let mut s = start;
        for t in 0..len {
            if t > 0 {
                s = self.sample_next(s, rng.below(N_ACTIONS), rng);
            }
            cells.push(s);
        }
        cells
    }
}

/// A grid as an [`Environment`] whose observation is the current cell's image in [0, 1].
#[derive(Debug, Clone)]
pub struct GridworldEnv {
    /// The grid.
    pub grid: Grid,
    /// The images the grid indexes.
    pub images: Arc<DigitImages>,
    /// The current cell.
    pub state: usize,
    observation: Vec<f32>,
}

impl GridworldEnv {
    /// An environment on `grid`, starting in cell 0.
    pub fn new(grid: Grid, images: Arc<DigitImages>) -> Self {
        let mut env = Self {
            grid,
            images,
            state: 0,
            observation: vec![0.0; PIXELS],
        };
        env.set_state(0);
        env
    }

    /// Moves to `state`.
    pub fn set_state(&mut self, state: usize) {
        self.state = state;
        let img = self.images.image(self.grid.images[state]);
        for (o, &p) in self.observation.iter_mut().zip(img) {
            *o = f32::from(p) / 255.0;
        }
    }
}

impl Environment for GridworldEnv {
    fn observation_len(&self) -> usize {
        PIXELS
    }

    fn n_actions(&self) -> usize {
        N_ACTIONS
    }

    fn reset(&mut self, rng: &mut Rng) {
        let s = rng.below(self.grid.n_states());
        self.set_state(s);
    }

    fn step(&mut self, action: usize, rng: &mut Rng) {
        let s = self.grid.sample_next(self.state, action, rng);
        self.set_state(s);
    }

    fn observation(&self) -> &[f32] {
        &self.observation
    }

    fn true_reward(&self) -> f32 {
        f32::from(self.grid.digits[self.state])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_and_transitions_on_a_3x3_grid() {
        // Cells:  0 1 2 / 3 4 5 / 6 7 8.
        let g = Grid {
            size: 3,
            digits: vec![0; 9],
            images: vec![0; 9],
        };
        assert_eq!(
            [g.moved(4, 0), g.moved(4, 1), g.moved(4, 2), g.moved(4, 3)],
            [1, 5, 7, 3]
        );
        assert_eq!(
            [g.moved(0, 0), g.moved(0, 3), g.moved(8, 1), g.moved(8, 2)],
            [0, 0, 8, 8]
        );
        // Up from the top-left corner: 0.8 stays (off the grid), 0.1 right -> 1, 0.1 left stays.
        assert_eq!(g.transitions(0, 0), [(0, 0.8), (1, 0.1), (0, 0.1)]);
    }

    #[test]
    fn sampled_moves_follow_the_probabilities() {
        let g = Grid {
            size: 3,
            digits: vec![0; 9],
            images: vec![0; 9],
        };
        let mut rng = Rng::new(11);
        let mut counts = [0usize; 9];
        for _ in 0..20_000 {
            counts[g.sample_next(4, 1, &mut rng)] += 1;
        }
        // Right from the centre: 5 with 0.8 (16,000 expected), 1 and 7 with 0.1 (2,000 each).
        assert!((counts[5] as i64 - 16_000).abs() < 300, "{counts:?}");
        assert!((counts[1] as i64 - 2_000).abs() < 220 && (counts[7] as i64 - 2_000).abs() < 220);
        assert_eq!(counts[5] + counts[1] + counts[7], 20_000);
    }

    #[test]
    fn random_grids_use_only_the_given_pool() {
        let pool = vec![vec![10, 11], vec![20], vec![], vec![30]];
        let mut rng = Rng::new(2);
        let g = Grid::random(5, &[0, 1, 3], &pool, &mut rng).unwrap();
        for (d, i) in g.digits.iter().zip(&g.images) {
            assert!(pool[usize::from(*d)].contains(i));
        }
        let e = Grid::random(5, &[2], &pool, &mut rng)
            .unwrap_err()
            .to_string();
        assert!(e.contains("images of digit 2"), "{e}");
        let walk = g.random_walk(12, 5, &mut rng);
        assert_eq!((walk.len(), walk[0]), (5, 12));
    }
}
