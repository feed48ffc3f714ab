//! The paper's numbers (Kalra & Brown, RLC 2024) that the report prints beside ours, as named
//! constants: one place to check them against the paper.

use crate::recipes::MnistTask;

/// Table 1, CartPole from the usual start: (mean, std, IQM) of the true return for the CRL
/// tree's soft reward, its argmax reward, the neural network and the ground-truth reward.
pub(super) const CARTPOLE_IN_DISTRIBUTION: [(f64, f64, f64); 4] = [
    (190.9, 28.1, 200.0),
    (200.0, 0.0, 200.0),
    (156.3, 59.0, 179.5),
    (200.0, 0.0, 200.0),
];

/// Table 1, CartPole from the track's edge (out of distribution), same columns.
pub(super) const CARTPOLE_OUT_OF_DISTRIBUTION: [(f64, f64, f64); 4] = [
    (8.8, 3.7, 8.3),
    (7.7, 2.1, 7.9),
    (20.7, 39.2, 8.8),
    (172.0, 45.6, 185.3),
];

/// MNIST gridworld RL, % of the optimal return: CRL soft, CRL argmax, IL soft, IL argmax, CNN,
/// random policy (every entry is reported; `None` would mean the paper gives none). The
/// 0/1 row is the appendix's table (MNIST01-RL-table), random 7.38%.
pub(super) const MNIST_RL: [(MnistTask, [Option<f64>; 6]); 3] = [
    (
        MnistTask::ZeroOne,
        [
            Some(92.37),
            Some(82.27),
            Some(99.98),
            Some(100.0),
            Some(98.2),
            Some(7.38),
        ],
    ),
    (
        MnistTask::ZeroThree,
        [
            Some(71.7),
            Some(71.7),
            Some(98.06),
            Some(95.27),
            Some(99.5),
            Some(7.6),
        ],
    ),
    (
        MnistTask::ZeroNine,
        [
            Some(79.6),
            Some(79.6),
            Some(97.3),
            Some(92.9),
            Some(97.7),
            Some(7.9),
        ],
    ),
];

/// MNIST validation preference accuracy (%): CRL soft, CRL argmax, IL soft, IL argmax, CNN
/// (0/1: not reported).
pub(super) const MNIST_ACCURACY: [(MnistTask, [Option<f64>; 5]); 3] = [
    (MnistTask::ZeroOne, [None; 5]),
    (
        MnistTask::ZeroThree,
        [
            Some(77.57),
            Some(77.10),
            Some(96.49),
            Some(94.10),
            Some(99.21),
        ],
    ),
    (
        MnistTask::ZeroNine,
        [
            Some(72.71),
            Some(68.46),
            Some(90.83),
            Some(81.78),
            Some(92.40),
        ],
    ),
];
