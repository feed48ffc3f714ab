//! The explorer mounts in a real browser (headless Chromium through wasm-bindgen-test).
//! Run: `cargo test -p ddt-viewer --target wasm32-unknown-unknown`.
#![cfg(target_arch = "wasm32")]
#![allow(missing_docs, clippy::unwrap_used)]

use wasm_bindgen_test::{wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

fn document() -> web_sys::Document {
    web_sys::window().unwrap().document().unwrap()
}

#[wasm_bindgen_test]
fn app_mounts_with_its_controls() {
    // mount_to_body keeps the app mounted for the rest of the page.
    leptos::mount::mount_to_body(ddt_viewer::App);
    let doc = document();
    assert!(doc.query_selector("#ddt-app").unwrap().is_some());
    assert!(doc.query_selector("#tree-file").unwrap().is_some());
    let name = doc
        .query_selector("#tree-name")
        .unwrap()
        .unwrap()
        .text_content()
        .unwrap();
    assert_eq!(name, "no tree loaded");
}

#[wasm_bindgen_test]
fn loading_a_tree_shows_its_rewards_and_bad_text_shows_the_error() {
    use leptos::prelude::*;
    let owner = Owner::new();
    owner.with(|| {
        let state = ddt_viewer::state::AppState::new();
        state.load_text(
            "cartpole.json",
            None,
            include_str!("../../shared/tests/fixtures/cartpole_depth2_crl.json"),
        );
        let soft = state
            .evaluation
            .get_untracked()
            .unwrap()
            .unwrap()
            .soft_reward;
        assert!((soft - 0.66136485).abs() < 2e-6);
        state.load_text("x.json", None, "{\"format\": \"onnx\"}");
        let err = state.error.get_untracked().unwrap();
        assert_eq!(
            err,
            "x.json: at `format`: expected \"ddt-reward-tree\", found \"onnx\""
        );
        assert!(state.tree.get_untracked().is_some());
    });
}

/// A tree whose feature names are markup (and whose file name is) renders them as text: the
/// markup is escaped in the DOM, never parsed into elements.
#[wasm_bindgen_test]
fn hostile_names_are_shown_as_text_never_as_markup() {
    use leptos::prelude::*;
    use wasm_bindgen::JsCast;
    let doc = document();
    let container: web_sys::HtmlElement = doc.create_element("div").unwrap().unchecked_into();
    doc.body().unwrap().append_child(&container).unwrap();
    let handle = leptos::mount::mount_to(container.clone(), || {
        let state = ddt_viewer::state::AppState::new();
        provide_context(state);
        state.load_text(
            "evil<b>.json",
            None,
            include_str!("../../shared/tests/fixtures/hostile_names.json"),
        );
        view! {
            <span id="hostile-name">{move || state.tree.get().map(|t| t.name.clone())}</span>
            <ddt_viewer::explore::input_panel::InputPanel />
            <ddt_viewer::explore::tree_view::TreeView />
        }
    });
    let html = container.inner_html();
    let text = container.text_content().unwrap();
    assert!(!html.contains("<script") && !html.contains("<b>"), "{html}");
    assert!(
        html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"),
        "{html}"
    );
    assert!(text.contains("<script>alert(1)</script>"), "{text}");
    assert!(text.contains("evil<b>.json"), "{text}");
    drop(handle);
}

#[wasm_bindgen_test]
fn a_stored_session_comes_back_whole_and_old_json_text_still_loads() {
    use ddt_learn::dataset::human::HumanLabel;
    use ddt_viewer::label::session::{LabelSession, Shown};
    use ddt_viewer::label::storage::{clear, load, save, storage_key};
    let mut s = LabelSession::new("sha256:storage-test", "pool.safetensors", 1_765_000_000_123);
    s.draws = 4;
    s.labels = vec![
        HumanLabel {
            pair: 3,
            label: 1.0,
            swapped: true,
            held_out: false,
            at_ms: 1.5e12,
        },
        HumanLabel {
            pair: 0,
            label: 0.5,
            swapped: false,
            held_out: true,
            at_ms: 1.5e12 + 900.25,
        },
    ];
    s.skipped = vec![7];
    s.current = Some(Shown {
        pair: 9,
        swapped: false,
    });
    save(&s).unwrap();
    assert_eq!(load(&s.fingerprint), Some(s.clone()));
    // The stored text is plain JSON, through serde-wasm-bindgen's JSON-compatible form.
    let storage = web_sys::window().unwrap().local_storage().unwrap().unwrap();
    let text = storage
        .get_item(&storage_key(&s.fingerprint))
        .unwrap()
        .unwrap();
    let parsed: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(parsed["labels"][1]["label"], 0.5);
    assert_eq!(parsed["current"]["pair"], 9);
    // Sessions stored as serde_json text (before) load the same.
    s.current = None;
    let old = serde_json::to_string(&s).unwrap();
    storage
        .set_item(&storage_key(&s.fingerprint), &old)
        .unwrap();
    assert_eq!(load(&s.fingerprint), Some(s.clone()));
    clear(&s.fingerprint);
    assert_eq!(load(&s.fingerprint), None);
}
