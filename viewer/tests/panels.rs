//! Pure logic of the traces and Atari panels, against numbers worked out by hand.
#![allow(missing_docs, clippy::unwrap_used)]

use ddt_core::samples::SampleSet;
use ddt_core::RewardTree;
use ddt_viewer::explore::atari::{atari_status, parse_stack, samples_url_for};
use ddt_viewer::explore::traces::trace_strips;
use ddt_viewer::images::frames_picture;

const IMAGE_TREE: &str =
    include_str!("../../shared/tests/fixtures/image_depth1_il_normalized.json");

#[test]
fn trace_strip_picks_the_samples_nearest_each_probability() {
    // The golden depth-1 tree on 2x2 images: x' = 2x - 1, z = 2 (x'0 - x'1 + 0.5 x'2 + 0.25).
    // Samples: black -> z = -0.5, p = 0.3775; pixel 0 white -> z = 3.5, p = 0.9707;
    // pixel 1 white -> z = -4.5, p = 0.0110; pixel 2 white -> z = 1.5, p = 0.8176.
    let tree = RewardTree::from_json(IMAGE_TREE).unwrap();
    let images: Vec<[u8; 4]> = vec![[0, 0, 0, 0], [255, 0, 0, 0], [0, 255, 0, 0], [0, 0, 255, 0]];
    let named: Vec<(String, &[u8])> = images
        .iter()
        .enumerate()
        .map(|(i, px)| (i.to_string(), &px[..]))
        .collect();
    let samples = SampleSet::from_images((1, 2, 2), "hand-made", &named);
    let strips = trace_strips(&tree, &samples).unwrap();
    assert_eq!(strips.len(), 1);
    assert_eq!(strips[0].reaching, 4);
    let picked: Vec<usize> = strips[0].picks.iter().map(|p| p.unwrap().0).collect();
    // Nearest 1 -> 0.9707, .75 -> 0.8176, .5 -> 0.3775, .25 -> 0.3775, 0 -> 0.0110.
    assert_eq!(picked, vec![1, 3, 0, 0, 2]);
    let p = |k: usize| strips[0].picks[k].unwrap().1;
    let sigmoid = |z: f32| 1.0 / (1.0 + (-z).exp());
    for (k, z) in [(0, 3.5), (1, 1.5), (2, -0.5), (4, -4.5)] {
        assert!((p(k) - sigmoid(z)).abs() < 1e-6, "{k}: {}", p(k));
    }
    // Samples of another shape do not fit: no strips rather than wrong ones.
    let other = SampleSet::from_images((1, 1, 4), "x", &named);
    assert!(trace_strips(&tree, &other).is_none());
}

#[test]
fn atari_panel_is_disabled_with_a_reason_until_a_stack_tree_is_loaded() {
    let tree = RewardTree::from_json(IMAGE_TREE).unwrap();
    let reason = atari_status(Some(tree.input())).unwrap_err();
    assert!(
        reason.contains("1x2x2") && reason.contains("pick a Breakout or BeamRider tree"),
        "{reason}"
    );
    let stack = ddt_core::format::InputSpec::Image {
        channels: 4,
        height: 84,
        width: 84,
        value_range: [0.0, 1.0],
        normalization: None,
    };
    assert!(atari_status(Some(&stack)).is_ok());
    assert_eq!(atari_status(None).unwrap_err(), "No tree is loaded.");
    let values = vec![0.5f32; 4 * 84 * 84];
    let text = serde_json::to_string(&values).unwrap();
    assert_eq!(parse_stack("s.json", &text).unwrap(), values);
    let err = parse_stack("s.json", "[1, 2]").unwrap_err();
    assert!(
        err.contains("s.json") && err.contains("expected 28224 values") && err.contains("found 2"),
        "{err}"
    );
}

/// A depth-1 sophisticated tree on 4x84x84 stacks with `metadata`.
fn stack_tree(metadata: serde_json::Value) -> RewardTree {
    let json = serde_json::json!({
        "format": "ddt-reward-tree", "version": 1,
        "input": {"kind": "image", "channels": 4, "height": 84, "width": 84, "value_range": [0.0, 1.0]},
        "depth": 1, "beta": 1.0,
        "nodes": [{"kind": "sophisticated",
            "conv": {"out_channels": 1, "kernel": 84, "stride": 1, "padding": 0,
                     "weights": vec![0.0f32; 4 * 84 * 84], "bias": [0.0]},
            "leaky_relu_slope": 0.01, "weights": [1.0], "bias": 0.0}],
        "leaves": {"kind": "interpolation", "r_min": 0.0, "r_max": 1.0, "logits": [[0.0, 1.0], [1.0, 0.0]]},
        "metadata": metadata,
    });
    RewardTree::from_json(&json.to_string()).unwrap()
}

#[test]
fn atari_trees_fetch_their_games_samples_and_others_the_digits() {
    let t = stack_tree(serde_json::json!({"environment": "atari-breakout"}));
    assert_eq!(samples_url_for(&t), "samples/atari-breakout.json");
    // A name that would leave the samples directory is not followed.
    let t = stack_tree(serde_json::json!({"environment": "../x"}));
    assert_eq!(samples_url_for(&t), ddt_viewer::bundled::SAMPLES_URL);
    let t = stack_tree(serde_json::json!({}));
    assert_eq!(samples_url_for(&t), ddt_viewer::bundled::SAMPLES_URL);
    let digits = RewardTree::from_json(IMAGE_TREE).unwrap();
    assert_eq!(samples_url_for(&digits), ddt_viewer::bundled::SAMPLES_URL);
}

#[test]
fn frames_are_drawn_side_by_side_black_to_white() {
    // Two 1x2 frames, values in [-1, 1]: -1 black, 1 white, 0 mid-grey; a 3-pixel gap.
    let p = frames_picture(&[-1.0, 1.0, 0.0, 1.0], (2, 1, 2), [-1.0, 1.0], 3);
    assert_eq!((p.width, p.height), (2 + 3 + 2, 1));
    let grey: Vec<u8> = p.rgba.chunks(4).map(|px| px[0]).collect();
    assert_eq!(grey, vec![0, 255, 255, 255, 255, 128, 255]);
    assert!(p.rgba.chunks(4).all(|px| px[3] == 255));
}

#[test]
fn tree_layouts_keep_nodes_and_leaves_apart_at_every_depth() {
    use ddt_core::explain::layout::TreeLayout;
    use ddt_viewer::explore::tree_view::{leaf_gap, LEAF_R, NODE_W};
    // Depth 4 is packed (72 units between leaves), shallower trees keep 118.
    assert_eq!(leaf_gap(2), 118.0);
    assert_eq!(leaf_gap(4), 72.0);
    for depth in 1..=6 {
        let layout = TreeLayout::new(depth, leaf_gap(depth), 150.0, 64.0);
        for level in 0..=depth {
            let first = (1usize << level) - 1;
            let xs: Vec<f64> = (first..2 * first + 1).map(|i| layout.points[i].x).collect();
            let room = if level == depth { 2.0 * LEAF_R } else { NODE_W };
            for pair in xs.windows(2) {
                assert!(
                    pair[1] - pair[0] > room,
                    "depth {depth}, level {level}: centres {pair:?} closer than {room}"
                );
            }
        }
    }
    // The 16-leaf tree is 1,208 units wide instead of 1,898.
    assert_eq!(TreeLayout::new(4, leaf_gap(4), 150.0, 64.0).width, 1208.0);
}

/// A depth-2 CartPole tree whose soft reward is sigmoid(10 (u + 0.05)) sigmoid(10 (0.05 - u))
/// with u = theta - k x (left-left leaf 1, every other leaf 0): symmetric in u, so the preferred
/// pole angle is theta* = k x exactly.
fn window_tree(k: f32) -> RewardTree {
    let node = |w: [f32; 2], b: f32| {
        format!(
            r#"{{"kind":"simple","weights":[{},{}],"bias":{b}}}"#,
            w[0], w[1]
        )
    };
    RewardTree::from_json(&format!(
        r#"{{"format":"ddt-reward-tree","version":1,"depth":2,"beta":1.0,
        "input":{{"kind":"features","names":["cart_position","pole_angle"]}},
        "nodes":[{},{},{}],
        "leaves":{{"kind":"interpolation","r_min":0.0,"r_max":1.0,
            "logits":[[-30.0,30.0],[30.0,-30.0],[30.0,-30.0],[30.0,-30.0]]}},"metadata":{{}}}}"#,
        node([-10.0 * k, 10.0], 0.5),
        node([10.0 * k, -10.0], 0.5),
        node([0.0, 0.0], 0.0),
    ))
    .unwrap()
}

#[test]
fn the_edge_probe_finds_the_window_centre_and_says_which_way_it_pushes() {
    use ddt_viewer::explore::edge_probe::{cartpole_probes, THETA_LIMIT};
    let step = 2.0 * THETA_LIMIT / 2400.0;
    // theta* = 0.05 x: at x = +-2.4 the pole should lean outwards by 0.12 rad (6.9 degrees).
    let probes = cartpole_probes(&window_tree(0.05), 1.0).unwrap();
    let xs: Vec<f64> = probes.iter().map(|p| p.x).collect();
    assert_eq!(xs, [-2.4, 1.0, 2.4]);
    for p in &probes {
        assert!(
            (p.angle - 0.05 * p.x).abs() <= 3.0 * step,
            "x = {}: {} vs {}",
            p.x,
            p.angle,
            0.05 * p.x
        );
    }
    assert!(
        probes[2].line().starts_with("right edge, x = +2.40: +6.8"),
        "{}",
        probes[2].line()
    );
    assert!(
        probes[1].line().starts_with("now, x = +1.00: +2.8"),
        "{}",
        probes[1].line()
    );
    assert!(probes[2].lean().starts_with("leans outwards"));
    assert!(probes[0].lean().starts_with("leans outwards"));
    // The mirror image (theta* = -0.05 x) pulls the cart back from both edges.
    let mirrored = cartpole_probes(&window_tree(-0.05), 0.0).unwrap();
    assert!(mirrored[2].lean().starts_with("leans towards the centre"));
    assert!(mirrored[0].lean().starts_with("leans towards the centre"));
    assert_eq!(mirrored[1].lean(), "at the centre");
    // Not a CartPole tree: no probe.
    let image = RewardTree::from_json(IMAGE_TREE).unwrap();
    assert!(cartpole_probes(&image, 0.0).is_none());
}
