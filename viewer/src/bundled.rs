//! What the page ships with: the example trees, the default one and the sample digits (files
//! under `www/`, served beside the app).

/// The tree bundled with the page and loaded when no `?tree=` is given.
pub const DEFAULT_TREE_URL: &str = "trees/default.json";

/// Sample MNIST digits bundled with the page (`ddt-train data samples`).
pub const SAMPLES_URL: &str = "samples/mnist-digits.json";

/// The example trees bundled under `www/trees/` (trained by `scripts/bundle-trees.sh`, the Atari
/// ones on real emulator recordings by `scripts/bundle-atari.sh`, the T-REX CNN's distilled
/// tree by `scripts/distill-atari.sh`).
pub const BUNDLED_TREES: [(&str, &str); 10] = [
    ("MNIST 0-3 (depth 2, IL)", "trees/mnist-0-3.json"),
    ("MNIST 0-9 (depth 4, IL)", "trees/mnist-0-9.json"),
    ("MNIST 0/1 (depth 1, IL)", "trees/mnist-0-1.json"),
    (
        "CartPole (depth 2, CRL; data seed 0: leans inwards at the edge)",
        "trees/cartpole.json",
    ),
    (
        "CartPole (data seed 1: leans outwards at the edge)",
        "trees/cartpole-data1.json",
    ),
    (
        "Breakout (depth 2, conv nodes, penalty)",
        "trees/atari-breakout.json",
    ),
    (
        "Breakout (no penalty)",
        "trees/atari-breakout-nopenalty.json",
    ),
    (
        "Breakout (distilled from the T-REX CNN)",
        "trees/atari-breakout-trex.json",
    ),
    (
        "BeamRider (depth 2, conv nodes, penalty)",
        "trees/atari-beamrider.json",
    ),
    (
        "BeamRider (no penalty)",
        "trees/atari-beamrider-nopenalty.json",
    ),
];
