//! What a learned CartPole reward asks of the pole at a given cart position, read off the model
//! before any RL, and the data's pole angle by cart position (which, across datasets, does not
//! predict it: see the reproduction report).
//!
//! A reward on (x, theta) that is largest at a pole angle theta*(x) != 0 asks PPO to hold the
//! pole tilted, and holding an inverted pendulum tilted means accelerating the cart towards the
//! tilt. So the sign of theta* at the edge of the track (x = 2.4) predicts whether a policy
//! trained from the out-of-distribution start is pulled back onto the track (theta* < 0: lean
//! left, accelerate left) or pushed off it (theta* > 0), whatever the model's validation accuracy.

use ddt_core::explain::probe::probe_values;
use ndarray::{Array2, ArrayView2};

use crate::env::cartpole::{THETA_THRESHOLD, X_THRESHOLD};
use crate::error::TrainerError;
use ddt_learn::pairs::StateRewards;

/// Pole angles probed by [`preferred_pole_angle`]: [-12, 12] degrees in steps of 0.01 degrees.
pub const ANGLES: usize = 2401;

/// `model`'s soft reward at cart position `x` for each pole angle of the probe's grid
/// ([`ANGLES`] angles over the true reward's [-12, 12] degrees, ddt-core's probe grid, so trees
/// get the same answer in the explorer): (angles in radians, rewards).
///
/// `model` reads rows of (cart position, pole angle).
pub fn rewards_by_pole_angle(
    model: &dyn StateRewards,
    x: f64,
) -> Result<(Vec<f64>, Vec<f32>), TrainerError> {
    let angles = probe_values(-THETA_THRESHOLD, THETA_THRESHOLD, ANGLES);
    let states = Array2::from_shape_fn((ANGLES, 2), |(i, j)| {
        if j == 0 {
            x as f32
        } else {
            angles[i] as f32
        }
    });
    let (soft, _) = model.rewards(states.view())?;
    Ok((angles, soft))
}

/// The pole angle (radians, within the true reward's 12 degrees) at which `model`'s soft reward
/// on (x, theta) is largest at cart position `x`, and that reward. Ties go to the smallest angle.
///
/// `model` reads rows of (cart position, pole angle).
pub fn preferred_pole_angle(model: &dyn StateRewards, x: f64) -> Result<(f64, f64), TrainerError> {
    let (angles, soft) = rewards_by_pole_angle(model, x)?;
    let (best, reward) =
        soft.iter()
            .enumerate()
            .fold((0, f32::NEG_INFINITY), |(bi, bv), (i, &v)| {
                if v > bv {
                    (i, v)
                } else {
                    (bi, bv)
                }
            });
    Ok((angles[best], f64::from(reward)))
}

/// [`preferred_pole_angle`] at each cart position of `xs`, one line each, saying whether the
/// angle leans towards the centre (a pull back onto the track) or away from it.
pub fn probe_text(model: &dyn StateRewards, xs: &[f64]) -> Result<String, TrainerError> {
    let mut text =
        String::from("preferred pole angle (argmax of the soft reward over [-12, 12] degrees):\n");
    for &x in xs {
        let (angle, reward) = preferred_pole_angle(model, x)?;
        let pull = if x == 0.0 || angle == 0.0 {
            ""
        } else if angle.signum() == -x.signum() {
            ": leans towards the centre (pulls the cart back)"
        } else {
            ": leans outwards (pushes the cart away from the centre)"
        };
        text.push_str(&format!(
            "  x = {x:+.2}: {:+.2} deg, soft reward {reward:.4}{pull}\n",
            angle.to_degrees()
        ));
    }
    Ok(text)
}

/// One band of cart positions: how many in-bounds states the data has there and their mean pole
/// angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleBand {
    /// Cart positions (lo, hi].
    pub x_range: (f64, f64),
    /// States in the band with the true reward 1 (|x| <= 2.4, |theta| <= 12 degrees).
    pub states: usize,
    /// Their mean pole angle (radians; NaN when there are none).
    pub mean_angle: f64,
}

/// Mean pole angle of the in-bounds states of `observations` ([N, 4]: x, x_dot, theta,
/// theta_dot) in each band of cart positions between consecutive `edges`.
pub fn angle_by_position(observations: ArrayView2<'_, f32>, edges: &[f64]) -> Vec<AngleBand> {
    edges
        .windows(2)
        .map(|w| {
            let (lo, hi) = (w[0], w[1]);
            let (mut n, mut sum) = (0usize, 0.0f64);
            for row in observations.rows() {
                let (x, theta) = (f64::from(row[0]), f64::from(row[2]));
                if x.abs() <= X_THRESHOLD && theta.abs() <= THETA_THRESHOLD && x > lo && x <= hi {
                    n += 1;
                    sum += theta;
                }
            }
            AngleBand {
                x_range: (lo, hi),
                states: n,
                mean_angle: if n == 0 { f64::NAN } else { sum / n as f64 },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// r(x, theta) = -(theta + 0.02 x)^2: the best angle is -0.02 x.
    struct Parabola;

    impl StateRewards for Parabola {
        fn rewards(
            &self,
            states: ArrayView2<'_, f32>,
        ) -> Result<(Vec<f32>, Option<Vec<f32>>), crate::error::LearnError> {
            Ok((
                states
                    .rows()
                    .into_iter()
                    .map(|r| -(r[1] + 0.02 * r[0]).powi(2))
                    .collect(),
                None,
            ))
        }
    }

    #[test]
    fn a_trees_preferred_angle_equals_ddt_cores_probe_the_explorer_shows() {
        let tree =
            ddt_core::RewardTree::from_json(include_str!("../../../www/trees/cartpole.json"))
                .unwrap();
        let angles = probe_values(-THETA_THRESHOLD, THETA_THRESHOLD, ANGLES);
        for x in [-2.4, -1.0, 0.0, 0.7, 2.4] {
            let ours = preferred_pole_angle(&tree, x).unwrap();
            let core =
                ddt_core::explain::probe::preferred_value(&tree, &[x as f32, 0.0], 1, &angles)
                    .unwrap();
            assert_eq!(ours, (core.0, f64::from(core.1)), "x = {x}");
        }
    }

    #[test]
    fn preferred_angle_of_a_parabola() {
        // Grid step 24 / 2400 degrees = 1.745e-4 rad: within half a step of -0.048 at x = 2.4.
        let step = 2.0 * THETA_THRESHOLD / 2400.0;
        let (a, r) = preferred_pole_angle(&Parabola, 2.4).unwrap();
        assert!((a + 0.048).abs() <= step / 2.0, "{a}");
        assert!(r > -1e-7);
        let (a0, _) = preferred_pole_angle(&Parabola, 0.0).unwrap();
        assert!(a0.abs() <= step / 2.0, "{a0}");
        // Beyond the probed range the best is its edge: x = -20 wants +0.4 rad, gets 12 degrees.
        let (edge, _) = preferred_pole_angle(&Parabola, -20.0).unwrap();
        assert!((edge - THETA_THRESHOLD).abs() < 1e-9, "{edge}");
    }

    #[test]
    fn bands_count_only_in_bounds_states() {
        // Rows (x, x_dot, theta, theta_dot).
        let obs = ndarray::arr2(&[
            [0.05f32, 0.0, 0.01, 0.0],
            [0.08, 0.0, 0.03, 0.0],
            [0.30, 0.0, -0.10, 0.0],
            [0.30, 0.0, -0.30, 0.0], // pole past 12 degrees: not counted
            [3.00, 0.0, 0.00, 0.0],  // off the track: not counted
        ]);
        let bands = angle_by_position(obs.view(), &[-0.1, 0.1, 0.5, 5.0]);
        assert_eq!(bands[0].states, 2);
        assert!((bands[0].mean_angle - 0.02).abs() < 1e-7);
        assert_eq!(bands[1].states, 1);
        assert!((bands[1].mean_angle + 0.10).abs() < 1e-7);
        assert_eq!(bands[2].states, 0);
        assert!(bands[2].mean_angle.is_nan());
    }
}
