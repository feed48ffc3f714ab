//! CartPole with gymnasium's CartPole-v1 dynamics (Euler integration) and the paper's
//! fixed-horizon variant: 200 steps, never terminating, true reward 1 per state inside
//! |x| <= 2.4 and |theta| <= 12 degrees, else 0.

use super::Environment;
use ddt_learn::rng::Rng;

/// gymnasium's constants.
pub const GRAVITY: f64 = 9.8;
/// Cart mass.
pub const MASS_CART: f64 = 1.0;
/// Pole mass.
pub const MASS_POLE: f64 = 0.1;
/// Half the pole's length.
pub const HALF_LENGTH: f64 = 0.5;
/// Magnitude of the push.
pub const FORCE: f64 = 10.0;
/// Seconds per step.
pub const TAU: f64 = 0.02;
/// The track's edge for the true reward.
pub const X_THRESHOLD: f64 = 2.4;
/// 12 degrees in radians, the angle limit of the true reward.
pub const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
/// The paper's episode length.
pub const HORIZON: usize = 200;
/// Feature names of the full state.
pub const STATE_NAMES: [&str; 4] = [
    "cart_position",
    "cart_velocity",
    "pole_angle",
    "pole_angular_velocity",
];
/// The features the paper's reward model reads: (cart position, pole angle).
pub const REWARD_FEATURES: [usize; 2] = [0, 2];

/// Where episodes start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum StartDistribution {
    /// Every state variable uniform in [-0.05, 0.05].
    InDistribution,
    /// As above, but the cart starts at x uniform in [2.35, 2.45] (near the track's edge).
    OutOfDistribution,
    /// Each episode one of the two with probability 1/2 (one draw before the state's).
    Both,
}

/// The state (x, x_dot, theta, theta_dot) in f64, as gymnasium keeps it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CartPole {
    /// (x, x_dot, theta, theta_dot).
    pub state: [f64; 4],
    observation: [f32; 4],
    /// The start distribution used by `reset`.
    pub start: StartDistribution,
}

/// The true per-state reward of the paper's variant.
pub fn true_reward(x: f64, theta: f64) -> f32 {
    if x.abs() <= X_THRESHOLD && theta.abs() <= THETA_THRESHOLD {
        1.0
    } else {
        0.0
    }
}

impl CartPole {
    /// A cart at rest in the middle; call `reset` before use.
    pub fn new(start: StartDistribution) -> Self {
        Self {
            state: [0.0; 4],
            observation: [0.0; 4],
            start,
        }
    }

    /// Sets the state directly (tests, the explorer's presets).
    pub fn set_state(&mut self, state: [f64; 4]) {
        self.state = state;
        self.observation = state.map(|v| v as f32);
    }

    /// One Euler step of gymnasium's equations with `action` 1 = push right, 0 = push left.
    pub fn dynamics(state: [f64; 4], action: usize) -> [f64; 4] {
        let [x, x_dot, theta, theta_dot] = state;
        let total_mass = MASS_CART + MASS_POLE;
        let pole_mass_length = MASS_POLE * HALF_LENGTH;
        let force = if action == 1 { FORCE } else { -FORCE };
        let (sin, cos) = theta.sin_cos();
        let temp = (force + pole_mass_length * theta_dot * theta_dot * sin) / total_mass;
        let theta_acc = (GRAVITY * sin - cos * temp)
            / (HALF_LENGTH * (4.0 / 3.0 - MASS_POLE * cos * cos / total_mass));
        let x_acc = temp - pole_mass_length * theta_acc * cos / total_mass;
        [
            x + TAU * x_dot,
            x_dot + TAU * x_acc,
            theta + TAU * theta_dot,
            theta_dot + TAU * theta_acc,
        ]
    }
}

impl Environment for CartPole {
    fn observation_len(&self) -> usize {
        4
    }

    fn n_actions(&self) -> usize {
        2
    }

    fn reset(&mut self, rng: &mut Rng) {
        let out = match self.start {
            StartDistribution::InDistribution => false,
            StartDistribution::OutOfDistribution => true,
            StartDistribution::Both => rng.bernoulli(0.5),
        };
        let mut s = [0.0; 4];
        for v in &mut s {
            *v = rng.range(-0.05, 0.05);
        }
        if out {
            s[0] = rng.range(2.35, 2.45);
        }
        self.set_state(s);
    }

    fn step(&mut self, action: usize, _rng: &mut Rng) {
        self.set_state(Self::dynamics(self.state, action));
    }

    fn observation(&self) -> &[f32] {
        &self.observation
    }

    fn true_reward(&self) -> f32 {
        true_reward(self.state[0], self.state[2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_pushes_right_from_rest_by_hand() {
        // From (0, 0, 0, 0), push right: sin = 0, cos = 1.
        //   temp = 10 / 1.1 = 9.0909091
        //   theta_acc = (0 - 9.0909091) / (0.5 * (4/3 - 0.1 / 1.1)) = -9.0909091 / 0.6212121
        //             = -14.634146
        //   x_acc = 9.0909091 - 0.05 * (-14.634146) / 1.1 = 9.7560976
        //   -> (0, 0.02 * 9.7560976, 0, 0.02 * -14.634146) = (0, 0.19512195, 0, -0.29268293)
        let s1 = CartPole::dynamics([0.0; 4], 1);
        let want1 = [0.0, 0.19512195, 0.0, -0.29268293];
        for (a, b) in s1.iter().zip(want1) {
            assert!((a - b).abs() < 1e-7, "{s1:?}");
        }
        // Second push: theta is still 0, so the accelerations repeat; positions move by
        // tau * velocity: x = 0.02 * 0.19512195 = 0.0039024, theta = 0.02 * -0.29268293.
        let s2 = CartPole::dynamics(s1, 1);
        let want2 = [0.0039024390, 0.39024390, -0.0058536585, -0.58536585];
        for (a, b) in s2.iter().zip(want2) {
            assert!((a - b).abs() < 1e-7, "{s2:?}");
        }
    }

    #[test]
    fn a_tilted_pole_accelerates_its_fall() {
        // theta = 0.1, push left: sin 0.1 = 0.0998334, cos = 0.9950042.
        //   temp = -10 / 1.1 = -9.0909091
        //   theta_acc = (9.8 * 0.0998334 + 0.9950042 * 9.0909091)
        //             / (0.5 * (4/3 - 0.1 * 0.9900333 / 1.1)) = (0.9783673 + 9.0454929) / 0.6216652
        //             = 16.124211
        let s = CartPole::dynamics([0.0, 0.0, 0.1, 0.0], 0);
        assert!((s[3] - 0.02 * 16.124211).abs() < 1e-6, "{s:?}");
    }

    #[test]
    fn true_reward_boundaries() {
        assert_eq!(true_reward(2.4, 0.0), 1.0);
        assert_eq!(true_reward(2.41, 0.0), 0.0);
        assert_eq!(true_reward(0.0, THETA_THRESHOLD), 1.0);
        assert_eq!(true_reward(0.0, -0.21), 0.0);
    }

    #[test]
    fn out_of_distribution_starts_near_the_edge() {
        let mut env = CartPole::new(StartDistribution::OutOfDistribution);
        let mut rng = Rng::new(3);
        for _ in 0..50 {
            env.reset(&mut rng);
            assert!((2.35..2.45).contains(&env.state[0]));
            assert!(env.state[1..].iter().all(|v| v.abs() <= 0.05));
        }
    }
}
