//! Fragmenter: pairs of fixed-length snippets cut from trajectories.

use crate::error::TrainerError;
use crate::prefs::trajectory::Trajectory;
use ddt_learn::rng::Rng;

/// A contiguous piece of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Snippet {
    /// Index of the trajectory.
    pub trajectory: usize,
    /// First state.
    pub start: usize,
    /// Number of states.
    pub len: usize,
}

/// Cuts `n_pairs` pairs of snippets of `snippet_len` states, each snippet from a uniformly
/// chosen trajectory at a uniformly chosen start (the two snippets of a pair differ).
pub fn random_snippet_pairs(
    trajectories: &[Trajectory],
    snippet_len: usize,
    n_pairs: usize,
    rng: &mut Rng,
) -> Result<Vec<(Snippet, Snippet)>, TrainerError> {
    let usable: Vec<usize> = (0..trajectories.len())
        .filter(|&t| trajectories[t].len() >= snippet_len)
        .collect();
    if snippet_len == 0 {
        return Err(TrainerError::parameter("snippet length", ">= 1", 0));
    }
    if usable.is_empty() {
        let longest = trajectories.iter().map(Trajectory::len).max().unwrap_or(0);
        return Err(TrainerError::parameter(
            "snippet length",
            format!("<= the longest trajectory ({longest} states)"),
            snippet_len,
        ));
    }
    let draw = |rng: &mut Rng| {
        let t = usable[rng.below(usable.len())];
        Snippet {
            trajectory: t,
            start: rng.below(trajectories[t].len() - snippet_len + 1),
            len: snippet_len,
        }
    };
    let mut pairs = Vec::with_capacity(n_pairs);
    while pairs.len() < n_pairs {
        let (a, b) = (draw(rng), draw(rng));
        if a != b || usable.len() == 1 && trajectories[usable[0]].len() == snippet_len {
            pairs.push((a, b));
        }
    }
    Ok(pairs)
}
