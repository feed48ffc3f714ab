//! The label tab's service client, its pure part: labels become the service's answers (the
//! key pressed, whatever side b was on), the outbox keeps what is not acknowledged, and each
//! reply is read the way the service means it.
#![allow(missing_docs, clippy::unwrap_used)]

use ddt_learn::dataset::human::HumanLabel;
use ddt_viewer::label::remote::{outgoing, sent, Outbox, Sent};

fn label(pair: usize, label: f32, swapped: bool) -> HumanLabel {
    HumanLabel {
        pair,
        label,
        swapped,
        held_out: false,
        at_ms: 5.0,
    }
}

#[test]
fn a_label_becomes_the_key_that_was_pressed_about_the_pool_pair() {
    let source = [40, 7, 13];
    // b better, b on the right: right; b on the left: left. a better: the other side.
    let cases = [
        (1.0, false, "right"),
        (1.0, true, "left"),
        (0.0, false, "left"),
        (0.0, true, "right"),
        (0.5, true, "equal"),
    ];
    for (l, swapped, key) in cases {
        let o = outgoing(&label(2, l, swapped), &source, "id".into(), 30).unwrap();
        assert_eq!(
            (o.pair, o.answer.as_str(), o.shown_swapped),
            (13, key, swapped),
            "{l} {swapped}"
        );
    }
    assert!(outgoing(&label(3, 1.0, false), &source, "id".into(), 1).is_none());
}

#[test]
fn the_outbox_keeps_what_is_not_acknowledged_and_undo_takes_back_only_unsent_answers() {
    let mut b = Outbox::default();
    for (k, pair) in [(0, 4), (1, 9), (2, 4)] {
        b.push(outgoing(&label(0, 1.0, false), &[pair], format!("c{k}"), 1).unwrap());
    }
    b.acknowledged("c0");
    assert_eq!(b.waiting.len(), 2);
    assert_eq!(b.acknowledged, 1);
    assert!(b.withdraw(4), "c2, unsent, about pair 4");
    assert!(!b.withdraw(4), "c0 was sent already");
    b.dropped("c1");
    assert!(b.waiting.is_empty());
    assert_eq!(b.acknowledged, 1);
}

#[test]
fn replies_mean_stored_refused_or_keep() {
    assert_eq!(sent(Some(201), ""), Sent::Stored);
    assert_eq!(sent(Some(200), "{\"duplicate\":true}"), Sent::Stored);
    assert!(matches!(sent(None, ""), Sent::Keep(_)));
    assert!(
        matches!(sent(Some(503), "{\"error\":\"not stored: full\"}"), Sent::Keep(m) if m.contains("not stored: full"))
    );
    assert!(
        matches!(sent(Some(409), "{\"error\":\"answered already\"}"), Sent::Refused(m) if m.contains("answered already"))
    );
    assert!(matches!(sent(Some(403), "x"), Sent::Refused(_)));
}
