#![allow(clippy::excessive_precision)]
//! The golden fixtures and their outputs, worked out by hand (shared by the native and the
//! wasm32 test suites, so both builds are held to the same numbers).
//!
//! sigma(z) = 1 / (1 + e^-z). ln 3 = 1.0986123, ln 9 = 2.1972246.

/// One input to a fixture and what the tree must output for it.
pub struct Case {
    pub name: &'static str,
    pub tree: &'static str,
    pub input: Vec<f32>,
    pub routing: Vec<f32>,
    pub path: Vec<f32>,
    pub soft_reward: f32,
    pub argmax_leaf: usize,
    pub argmax_reward: f32,
}

pub const CARTPOLE: &str = include_str!("../fixtures/cartpole_depth2_crl.json");
pub const IMAGE_IL: &str = include_str!("../fixtures/image_depth1_il_normalized.json");
pub const SOPHISTICATED: &str = include_str!("../fixtures/image_depth1_sophisticated.json");

pub fn cases() -> Vec<Case> {
    // CartPole CRL, R = (-1, 2). Leaf distributions Q = softmax(logits):
    //   leaf 0: (1/4, 3/4) -> soft -1/4 + 6/4 = 1.25, argmax class 1 -> reward 2
    //   leaf 1: (3/4, 1/4) -> soft -3/4 + 2/4 = -0.25, argmax class 0 -> reward -1
    //   leaf 2: (1/2, 1/2) -> soft 0.5, argmax tie -> lowest class 0 -> reward -1
    //   leaf 3: (1/10, 9/10) -> soft -0.1 + 1.8 = 1.7, argmax class 1 -> reward 2
    // Nodes: z0 = 10 theta, z1 = x, z2 = 1 - 10 theta.
    //
    // State (x, theta) = (0, 0): p0 = 0.5, p1 = 0.5, p2 = sigma(1) = 0.7310586.
    //   P = (0.25, 0.25, 0.5 * 0.7310586, 0.5 * 0.2689414) = (0.25, 0.25, 0.3655293, 0.1344707)
    //   soft = 0.3125 - 0.0625 + 0.18276465 + 0.22860019 = 0.66136485
    //   argmax leaf 2 -> reward -1 (the VALUE of class 0, not the class index).
    //
    // State (1, ln3 / 10): z0 = ln 3 -> p0 = 3/4; p1 = sigma(1) = 0.7310586;
    //   z2 = 1 - ln 3 = -0.0986123 -> p2 = 0.4753669.
    //   P = (0.75 * 0.7310586, 0.75 * 0.2689414, 0.25 * 0.4753669, 0.25 * 0.5246331)
    //     = (0.5482939, 0.2017061, 0.1188417, 0.1311583)
    //   soft = 0.6853674 - 0.0504265 + 0.0594209 + 0.2229691 = 0.9173308; argmax leaf 0 -> 2.
    //
    // Image IL, 1x2x2, normalised x' = (x - 0.5) / 0.5, beta 2, w = (1, -1, 0.5, 0), b = 0.25,
    // R in [0, 3]: leaf 0 Q = (3/4, 1/4) -> 0.75, leaf 1 Q = (1/4, 3/4) -> 2.25.
    //   Black image: x' = -1 everywhere; w . x' = -0.5; z = 2 (-0.5 + 0.25) = -0.5;
    //   p = sigma(-0.5) = 0.3775407; soft = 0.3775407 * 0.75 + 0.6224593 * 2.25 = 1.6836890;
    //   argmax leaf 1 -> 2.25.
    //
    // Sophisticated, 2x3x3 input, conv 2->1 k2 s1 (kernel c0 = [[1,0],[0,1]], c1 = [[0,-1],
    // [0,0]]), bias -0.5, LeakyReLU 0.1, linear (1, 2, -1, 0.5) + 0.1.
    //   Input c0 = [[1,0,0],[0,1,0],[0,0,1]], c1 = [[0,1,0],[0,0,0],[1,0,0]].
    //   conv (0,0) = 1 + 1 - 1 - 0.5 = 0.5; (0,1) = 0 + 0 - 0 - 0.5 = -0.5 -> -0.05;
    //   (1,0) = 0 - 0.5 -> -0.05; (1,1) = 1 + 1 - 0 - 0.5 = 1.5.
    //   linear = 0.5 - 0.1 + 0.05 + 0.75 + 0.1 = 1.3; p = sigma(1.3) = 0.7858350.
    //   soft = 0.7858350 * 0.25 + 0.2141650 * 0.75 = 0.3570825; argmax leaf 0 -> 0.25.
    vec![
        Case {
            name: "cartpole upright",
            tree: CARTPOLE,
            input: vec![0.0, 0.0],
            routing: vec![0.5, 0.5, 0.7310586],
            path: vec![0.25, 0.25, 0.3655293, 0.1344707],
            soft_reward: 0.66136485,
            argmax_leaf: 2,
            argmax_reward: -1.0,
        },
        Case {
            name: "cartpole tilted",
            tree: CARTPOLE,
            input: vec![1.0, 0.10986123],
            routing: vec![0.75, 0.7310586, 0.4753669],
            path: vec![0.5482939, 0.2017061, 0.1188417, 0.1311583],
            soft_reward: 0.9173308,
            argmax_leaf: 0,
            argmax_reward: 2.0,
        },
        Case {
            name: "image IL black",
            tree: IMAGE_IL,
            input: vec![0.0; 4],
            routing: vec![0.3775407],
            path: vec![0.3775407, 0.6224593],
            soft_reward: 1.6836890,
            argmax_leaf: 1,
            argmax_reward: 2.25,
        },
        Case {
            name: "sophisticated",
            tree: SOPHISTICATED,
            input: vec![
                1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, //
                0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
            ],
            routing: vec![0.7858350],
            path: vec![0.7858350, 0.2141650],
            soft_reward: 0.3570825,
            argmax_leaf: 0,
            argmax_reward: 0.25,
        },
    ]
}

/// Pixel heatmap of the image IL fixture. Turning pixel j on moves x'_j from -1 to 1, so
/// z_on = -0.5 + 2 * w_j * 2 = -0.5 + 4 w_j:
///   j0: sigma(3.5) - sigma(-0.5) = 0.9706878 - 0.3775407 = 0.5931471
///   j1: sigma(-4.5) - sigma(-0.5) = 0.0109869 - 0.3775407 = -0.3665537
///   j2: sigma(1.5) - sigma(-0.5) = 0.8175745 - 0.3775407 = 0.4400338
///   j3: 0
pub const IMAGE_IL_HEATMAP: [f32; 4] = [0.5931471, -0.3665537, 0.4400338, 0.0];

/// Checks one case against a tree's output, with a tolerance that covers f32 rounding and the
/// last-digit differences of exp/ln between native libm and wasm.
pub fn check_case(case: &Case) -> Result<(), String> {
    let tree = ddt_core::RewardTree::from_json(case.tree).map_err(|e| e.to_string())?;
    let mut buffers = tree.buffers();
    let out = tree
        .forward_state(&case.input, &mut buffers)
        .map_err(|e| e.to_string())?;
    let close = |a: f32, b: f32| (a - b).abs() <= 2e-6;
    let all_close =
        |a: &[f32], b: &[f32]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close(*x, *y));
    if !all_close(buffers.routing(), &case.routing) {
        return Err(format!(
            "{}: routing {:?} != {:?}",
            case.name,
            buffers.routing(),
            case.routing
        ));
    }
    if !all_close(buffers.path(), &case.path) {
        return Err(format!(
            "{}: path {:?} != {:?}",
            case.name,
            buffers.path(),
            case.path
        ));
    }
    if !close(out.soft_reward, case.soft_reward) {
        return Err(format!(
            "{}: soft {} != {}",
            case.name, out.soft_reward, case.soft_reward
        ));
    }
    if out.argmax_leaf != case.argmax_leaf || !close(out.argmax_reward, case.argmax_reward) {
        return Err(format!(
            "{}: argmax ({}, {}) != ({}, {})",
            case.name, out.argmax_leaf, out.argmax_reward, case.argmax_leaf, case.argmax_reward
        ));
    }
    Ok(())
}

/// [`ddt_core::math::exp_nonpositive`] and [`ddt_core::math::ln_1p_unit`] are plain f32
/// arithmetic: these bits (computed natively) must come out on every target.
pub const PINNED_EXP: [(f32, u32); 6] = [
    (-0.5, 0x3f1b_4598),
    (-1.0, 0x3ebc_5ab2),
    (-3.3, 0x3d17_12ce),
    (-10.0, 0x383e_6bce),
    (-50.25, 0x1b35_981c),
    (-87.0, 0x00b3_3687),
];

/// See [`PINNED_EXP`].
pub const PINNED_LN_1P: [(f32, u32); 3] =
    [(0.25, 0x3e64_7fbe), (1e-6, 0x3586_37b9), (1.0, 0x3f31_7218)];

/// Checks [`PINNED_EXP`] and [`PINNED_LN_1P`].
pub fn check_pinned_transcendentals() -> Result<(), String> {
    for (x, bits) in PINNED_EXP {
        let got = ddt_core::math::exp_nonpositive(x).to_bits();
        if got != bits {
            return Err(format!("exp({x}): bits {got:#010x}, pinned {bits:#010x}"));
        }
    }
    for (e, bits) in PINNED_LN_1P {
        let got = ddt_core::math::ln_1p_unit(e).to_bits();
        if got != bits {
            return Err(format!(
                "ln(1 + {e}): bits {got:#010x}, pinned {bits:#010x}"
            ));
        }
    }
    Ok(())
}
