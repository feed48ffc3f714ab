//! URL hash state: round trips, exact images, and hashes that do not fit are ignored.
#![allow(missing_docs, clippy::unwrap_used)]

use ddt_core::format::InputSpec;
use ddt_viewer::state::navigation::{Camera, Mode};
use ddt_viewer::state::url_state::{decode_input, encode_input, ViewState};

fn image() -> InputSpec {
    InputSpec::Image {
        channels: 1,
        height: 2,
        width: 2,
        value_range: [0.0, 1.0],
        normalization: None,
    }
}

#[test]
fn view_round_trips_through_the_hash() {
    let v = ViewState {
        tree: Some("trees/mnist-0-3.json?v=1&x=2".into()),
        node: Some(2),
        input: Some("u8:AP8A_w".into()),
        ..ViewState::default()
    };
    let hash = v.to_hash();
    assert_eq!(
        hash,
        "tree=trees/mnist-0-3.json?v%3D1%26x%3D2&node=2&x=u8:AP8A_w"
    );
    assert_eq!(ViewState::from_hash(&format!("#{hash}")), v);
    assert_eq!(ViewState::from_hash(""), ViewState::default());
    // Non-ASCII URLs survive (UTF-8 percent-encoded).
    let u = ViewState {
        tree: Some("trees/größe é.json".into()),
        ..ViewState::default()
    };
    assert_eq!(u.to_hash(), "tree=trees/gr%C3%B6%C3%9Fe%20%C3%A9.json");
    assert_eq!(ViewState::from_hash(&u.to_hash()), u);
    // Unknown keys and a bad node number are dropped, the rest kept.
    let w = ViewState::from_hash("#zoom=3&node=abc&tree=t.json");
    assert_eq!((w.tree.as_deref(), w.node), (Some("t.json"), None));
}

#[test]
fn the_tree_panel_view_round_trips_and_bad_values_are_dropped() {
    let v = ViewState {
        tree: Some("deep.json".into()),
        mode: Some(Mode::Focus),
        open: vec![2, 9, 40],
        threshold: Some(0.05),
        camera: Some(Camera {
            zoom: 3.5,
            centre: (0.25, 0.625),
        }),
        ..ViewState::default()
    };
    let hash = v.to_hash();
    assert_eq!(
        hash,
        "tree=deep.json&mode=focus&open=2,9,40&thr=0.05&zoom=3.5000&at=0.25000,0.62500"
    );
    assert_eq!(ViewState::from_hash(&hash), v);
    // A camera off the drawing is clamped onto it; a threshold outside [0, 1] and an unknown
    // mode are dropped; a zoom without a centre is no camera.
    let w = ViewState::from_hash("mode=sideways&thr=3&zoom=2&at=0.99,0.0&open=1,x,3");
    assert_eq!(
        (w.mode, w.threshold, w.open.clone()),
        (None, None, vec![1, 3])
    );
    assert_eq!(
        w.camera,
        Some(Camera {
            zoom: 2.0,
            centre: (0.75, 0.25)
        })
    );
    assert_eq!(ViewState::from_hash("zoom=2").camera, None);
}

#[test]
fn images_are_exact_in_u8_levels() {
    let px = vec![0.0, 1.0, 128.0 / 255.0, 3.0 / 255.0];
    let text = encode_input(&image(), &px);
    assert_eq!(text, "u8:AP-AAw");
    assert_eq!(decode_input(&image(), 4, &text).unwrap(), px);
    // Wrong length or prefix: ignored.
    assert_eq!(decode_input(&image(), 5, &text), None);
    assert_eq!(decode_input(&image(), 4, "AP-AAw"), None);
}

#[test]
fn features_round_trip_and_must_fit() {
    let spec = InputSpec::Features {
        names: vec!["cart_position".into(), "pole_angle".into()],
        display_ranges: None,
    };
    let x = vec![1.25, -0.10986123];
    let text = encode_input(&spec, &x);
    assert_eq!(text, "1.25,-0.10986123");
    assert_eq!(decode_input(&spec, 2, &text).unwrap(), x);
    assert_eq!(decode_input(&spec, 3, &text), None);
    assert_eq!(decode_input(&spec, 2, "1,NaN"), None);
    assert_eq!(decode_input(&spec, 2, "1,inf"), None);
}
