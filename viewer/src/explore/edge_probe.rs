//! For CartPole trees: the pole angle the reward prefers at the current cart position and at the
//! track's edges, read off the tree with ddt-core's feature probe (the same grid and numbers as
//! `ddt-train rl cartpole-probe`). Holding an inverted pendulum tilted means accelerating the cart
//! towards the tilt, so a preferred lean outwards at the edge pushes a policy trained on the
//! reward off the track, and a lean inwards pulls it back: the misalignment shows before any RL.

use ddt_core::explain::probe::{preferred_value, probe_values};
use ddt_core::format::InputSpec;
use ddt_core::RewardTree;

/// The track's edge |x| (the true reward's bound on the cart position).
pub const X_EDGE: f64 = 2.4;
/// The true reward's bound on the pole angle: 12 degrees, in radians.
pub const THETA_LIMIT: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
/// Pole angles probed: [-12, 12] degrees in steps of 0.01 degrees.
pub const PROBE_STEPS: usize = 2401;

/// The preferred pole angle at one cart position.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeProbe {
    /// Which position: "left edge", "now" (the current cart position) or "right edge".
    pub label: &'static str,
    /// Cart position.
    pub x: f64,
    /// Pole angle (radians) maximising the soft reward over [-12, 12] degrees.
    pub angle: f64,
    /// The soft reward there.
    pub reward: f32,
}

impl EdgeProbe {
    /// What the preferred lean does to a policy at this cart position.
    pub fn lean(&self) -> &'static str {
        if self.x == 0.0 {
            "at the centre"
        } else if self.angle == 0.0 {
            "upright"
        } else if self.angle.signum() == -self.x.signum() {
            "leans towards the centre: pulls the cart back"
        } else {
            "leans outwards: pushes the cart away from the centre"
        }
    }

    /// One display line, e.g.
    /// `right edge, x = +2.40: +9.18°, leans outwards: pushes the cart away from the centre`.
    pub fn line(&self) -> String {
        format!(
            "{}, x = {:+.2}: {:+.2}°, {}",
            self.label,
            self.x,
            self.angle.to_degrees(),
            self.lean()
        )
    }
}

/// Whether `tree` reads CartPole's (cart position, pole angle).
pub fn is_cartpole(tree: &RewardTree) -> bool {
    matches!(tree.input(), InputSpec::Features { names, .. } if names == &["cart_position", "pole_angle"])
}

/// The probes at the track's left edge, at `current_x` and at the right edge (None for trees
/// that do not read CartPole's two features).
pub fn cartpole_probes(tree: &RewardTree, current_x: f64) -> Option<Vec<EdgeProbe>> {
    if !is_cartpole(tree) {
        return None;
    }
    let angles = probe_values(-THETA_LIMIT, THETA_LIMIT, PROBE_STEPS);
    [
        ("left edge", -X_EDGE),
        ("now", current_x),
        ("right edge", X_EDGE),
    ]
    .into_iter()
    .map(|(label, x)| {
        let (angle, reward) = preferred_value(tree, &[x as f32, 0.0], 1, &angles).ok()?;
        Some(EdgeProbe {
            label,
            x,
            angle,
            reward,
        })
    })
    .collect()
}
